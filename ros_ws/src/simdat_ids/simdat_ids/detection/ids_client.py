"""The IDS as a lockstep client: a plug-in detector on the frames the bus delivered last tick.

The client ``ids`` runs the built-in rules (:class:`~simdat_ids.plugins.rules_detector.
RulesDetector`: the same core as the offline evaluation, plus the SecOC rule, since the IDS is
an in-vehicle ECU holding the SecOC key and the run seed, and a silence monitor for ids that
stop). Every other detector of ``ids.detector`` is a client of its own, ``ids_<x>``, served by
the same executable (``ros2 run simdat_ids ids --ros-args -p detector:=ids_<x>``) on
``/simdat/ids_<x>/step`` with the IdsStep service, its alerts recorded on
``/simdat/ids_<x>/state``: one alert stream per detector. Scenario ``ids:`` keys, paths
relative to the scenario file::

    ids: {model: my_model.json, profile: my_profile.yaml, secoc_key: <32 hex digits>,
          detector: [interval, {name: ids_mine, plugin: mypkg:MyIds, params: {k: 3},
                                train: benign_run/, train_s: 10.0}]}

Defaults: the packaged ``config/sim_model.json`` and ``config/simdat_profile.yaml``; no
``detector`` = the built-in rules only. A ``detector`` entry is a name (built in, an entry
point of group ``simdat.ids``, or ``module:Class``) or a mapping (:class:`DetectorEntry`).
The plug-in contract is :mod:`simdat_ids.plugins.interface`.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Union

from pydantic import Field, field_validator, model_validator

from simdat_ids.detection.alerts import Alert
from simdat_ids.detection.frames import FrameBatch
from simdat_ids.detection.ids_state import IdsAlert, IdsState
from simdat_ids.detection.model import Model
from simdat_ids.detection.profile import Profile, load_profile
from simdat_ids.errors import IdsError, ScenarioConfigError
from simdat_ids.plugins.interface import DetectorAlert, IdsDetector
from simdat_ids.plugins.loading import build_detector, training_frames
from simdat_ids.plugins.rules_detector import (
    DEFAULT_MODEL,
    DEFAULT_PROFILE,
    RulesDetector,
    packaged,
)
from simdat_vehicle.can.secoc import DEFAULT_TEST_KEY, KEY_BYTES
from simdat_vehicle.protocol.step import DEFAULT_TICK_PERIOD_NS, StepRequest, StepResult
from simdat_vehicle.scenario.config import ScenarioConfig
from simdat_vehicle.schema import ConfigModel, validate_config

IDS_KEYS = ('model', 'profile', 'secoc_key', 'detector')
BUILTIN_CLIENT = 'ids'
"""The client that runs the built-in rules (detector name ``rules``)."""
DETECTOR_PREFIX = 'ids_'
"""Every other detector's client name starts with it (no clash with the vehicle's clients)."""
MAX_DETECTORS = 16
NAME_PATTERN = r'^ids_[a-z0-9][a-z0-9_]{0,40}$'

class DetectorEntry(ConfigModel):
    """One plug-in detector of ``ids.detector`` (a client and alert stream of its own)."""

    plugin: str = Field(min_length=1, max_length=200)
    """Built-in name (rules, interval, entropy), entry point of group simdat.ids, or
    module:Class."""
    name: str | None = Field(None, pattern=NAME_PATTERN)
    """Client and stream name, ids_<x> (default: ids_ + the plug-in's name, lower case)."""
    params: dict[str, Any] = {}
    """Keyword arguments of the detector's constructor."""
    train: str | None = Field(None, min_length=1)
    """Benign recording fitted before the run: a run folder or a CAN log (relative to the
    scenario file)."""
    train_s: float | None = Field(None, gt=0.0, le=86_400.0)
    """Fit on this run's own first train_s seconds [s] instead (no alerts before)."""

    @model_validator(mode='after')
    def _one_training(self) -> DetectorEntry:
        if self.train is not None and self.train_s is not None:
            raise ValueError('give train or train_s, not both')
        return self


DetectorItem = Union[str, DetectorEntry]  # noqa: UP007 - pydantic union of a scalar and model


def default_name(plugin: str) -> str:
    """ids_ + the plug-in's name (the class name for module:Class), lower case."""
    base = plugin.rpartition(':')[2].rpartition('.')[2] if ':' in plugin else plugin
    return DETECTOR_PREFIX + (re.sub(r'[^a-z0-9_]+', '_', base.lower()).strip('_') or 'x')


class IdsSection(ConfigModel):
    """The scenario's ``ids:`` mapping (paths relative to the scenario file)."""

    model: str | None = Field(None, min_length=1)
    """Model JSON (default: the packaged sim_model.json)."""
    profile: str | None = Field(None, min_length=1)
    """Profile YAML (default: the packaged simdat_profile.yaml)."""
    secoc_key: str | None = None
    """AES-128 SecOC key, 32 hex digits (default: the test key of simdat_vehicle.can.secoc)."""
    detector: list[DetectorEntry] | None = None
    """Plug-in detectors beside the built-in rules (client ids), each a client ids_<x> with
    its own alert stream /simdat/ids_<x>/state: a name or module:Class, a mapping, or a list."""

    @field_validator('detector', mode='before',
                     json_schema_input_type=DetectorItem | list[DetectorItem] | None)
    @classmethod
    def _as_entries(cls, value: Any) -> Any:
        items = value if isinstance(value, list) else [] if value is None else [value]
        return [{'plugin': v} if isinstance(v, str) else v for v in items]

    @field_validator('secoc_key')
    @classmethod
    def _aes_128_key(cls, value: str | None) -> str | None:
        if value is not None:
            try:
                key = bytes.fromhex(value)
            except ValueError as err:
                raise ValueError(f'not hexadecimal: {value[:40]!r}') from err
            if len(key) != KEY_BYTES:
                raise ValueError(f'{len(key)} bytes, AES-128 needs {KEY_BYTES} '
                                 f'({2 * KEY_BYTES} hex digits)')
        return value

    @field_validator('detector')
    @classmethod
    def _distinct_names(cls, value: list[DetectorEntry] | None) -> list[DetectorEntry] | None:
        items = value or []
        if len(items) > MAX_DETECTORS:
            raise ValueError(f'{len(items)} detectors, at most {MAX_DETECTORS}')
        names = [str(_entry(i).name) for i in items]
        for name in names:
            if name != BUILTIN_CLIENT and not re.match(NAME_PATTERN, str(name)):
                raise ValueError(f'detector name {name!r} is not ids_<a-z0-9_> (give name:)')
        twice = sorted({n for n in names if names.count(n) > 1})
        if twice:
            raise ValueError(f'detector {twice[0]!r} is listed twice (give each a name:)')
        return value


def _entry(item: DetectorEntry) -> DetectorEntry:
    """An entry with its name filled in (rules: the built-in client ids)."""
    if item.name is None:
        name = BUILTIN_CLIENT if item.plugin == 'rules' else default_name(item.plugin)
        item = item.model_copy(update={'name': name})
    return item


@dataclass(frozen=True, slots=True)
class DetectorSpec:
    """A resolved plug-in detector of the scenario: client name, plug-in, params, training."""
    name: str
    plugin: str
    params: dict[str, Any] = field(default_factory=dict)
    train_path: Path | None = None
    train_s: float | None = None


@dataclass(frozen=True, slots=True)
class IdsConfig:
    """The IDS configuration of a scenario: model and profile files, the SecOC key and the
    plug-in detectors that run beside the built-in rules (sorted by client name)."""
    model_path: Path
    profile_path: Path
    secoc_key: bytes
    detectors: tuple[DetectorSpec, ...] = ()

    def detector(self, name: str, source: str = '<memory>') -> DetectorSpec:
        """The plug-in detector served as client ``name`` (ScenarioConfigError if none)."""
        for spec in self.detectors:
            if spec.name == name:
                return spec
        known = ', '.join(s.name for s in self.detectors) or 'none'
        raise ScenarioConfigError(f'{source}: ids.detector: no detector named {name!r} '
                                  f'(the scenario has: {known})')


def ids_config(scenario: ScenarioConfig | None) -> IdsConfig:
    """The scenario's ``ids:`` mapping resolved (raises ScenarioConfigError naming the key)."""
    raw: dict[str, Any] = dict(scenario.ids) if scenario is not None else {}
    source = scenario.source if scenario is not None else '<memory>'
    section = validate_config(IdsSection, raw, source, error=ScenarioConfigError,
                              prefix=('ids',))
    base = Path(source).parent if scenario is not None else Path('.')

    def path(value: str | None, default: str) -> Path:
        return packaged(default) if value is None else (base / value).resolve()

    key = DEFAULT_TEST_KEY if section.secoc_key is None else bytes.fromhex(section.secoc_key)
    detectors = []
    for item in map(_entry, section.detector or []):
        assert item.name is not None  # filled in by _entry
        if item.name == BUILTIN_CLIENT:
            continue  # the built-in rules: the ids client itself
        train = None if item.train is None else (base / item.train).resolve()
        detectors.append(DetectorSpec(item.name, item.plugin, dict(item.params), train,
                                      item.train_s))
    return IdsConfig(path(section.model, DEFAULT_MODEL), path(section.profile, DEFAULT_PROFILE),
                     key, tuple(sorted(detectors, key=lambda d: d.name)))


def detector_clients(scenario: ScenarioConfig) -> tuple[str, ...]:
    """Client names of the scenario's plug-in detectors (beside the built-in ``ids``)."""
    return tuple(spec.name for spec in ids_config(scenario).detectors)


def to_ids_alert(alert: Alert, tick: int) -> IdsAlert:
    """An offline alert as the recorded IdsAlert of tick."""
    return IdsAlert(tick, alert.time_ns, alert.rule, alert.arbitration_id, alert.residual,
                    alert.threshold, alert.severity, alert.detail)


def from_detector_alert(alert: DetectorAlert, tick: int) -> IdsAlert:
    """A plug-in's alert as the recorded IdsAlert of tick (score -> residual)."""
    rule, severity = int(alert.rule), int(alert.severity)
    if not (0 <= rule <= 255 and 0 <= severity <= 255):
        raise IdsError(f'detector alert with rule {rule} / severity {severity}: not 0-255')
    return IdsAlert(tick, int(alert.time_ns), rule, int(alert.arbitration_id),
                    float(alert.score), float(alert.threshold), severity, str(alert.detail))


class IdsClient:
    """An IDS lockstep client: a detector on the frames delivered in tick k-1.

    ``detector`` '' (or ``ids``) is the built-in rules; any other name is the plug-in detector
    of the scenario's ``ids.detector`` with that client name.
    """

    def __init__(self, scenario: ScenarioConfig | None = None,
                 profile: Profile | None = None, model: Model | None = None,
                 detector: str = '') -> None:
        config = ids_config(scenario)
        self.config = config
        self.name = detector or BUILTIN_CLIENT
        self._source = scenario.source if scenario is not None else '<memory>'
        self._plugin: DetectorSpec | None = None
        self._train: list[FrameBatch] = []
        if self.name == BUILTIN_CLIENT:
            self.profile = profile or load_profile(config.profile_path)
            self.model = model or Model.load(config.model_path)
        else:
            self._plugin = config.detector(self.name, self._source)
            if self._plugin.train_path is not None:
                where = f'{self._source}: ids.detector {self.name}: train'
                self._train = [training_frames(self._plugin.train_path, where)]
        self.reset(0)

    def _build(self) -> IdsDetector:
        if self._plugin is None:
            return RulesDetector(self.profile, self.model, self.config.secoc_key)
        where = f'{self._source}: ids.detector {self.name}'
        detector = build_detector(self._plugin.plugin, self._plugin.params, where)
        if self._plugin.train_s is None:
            detector.fit(self._train)
        return detector

    def reset(self, seed: int, tick_period_ns: int = DEFAULT_TICK_PERIOD_NS) -> None:
        """Start a run: the detector built anew (nothing kept from an earlier run), fitted on
        its training recording, reset for the seed and tick period [ns]."""
        self._seed = seed
        self._period_ns = tick_period_ns
        self.detector = self._build()
        self.detector.reset(seed, tick_period_ns)
        self._fitting: list[FrameBatch] | None = \
            [] if self._plugin is not None and self._plugin.train_s is not None else None

    def _feed(self, batch: FrameBatch, delivered: int) -> Sequence[DetectorAlert]:
        if self._fitting is None:
            return self.detector.feed(batch, delivered)
        assert self._plugin is not None and self._plugin.train_s is not None
        self._fitting.append(batch)
        if (delivered + 1) * self._period_ns < round(self._plugin.train_s * 1e9):
            return ()
        self.detector.fit([FrameBatch.concat(self._fitting)])  # the run's own benign start
        self.detector.reset(self._seed, self._period_ns)
        self._fitting = None
        return ()

    def step(self, request: StepRequest) -> StepResult[IdsState]:
        """One tick: check the frames of tick k-1 and report the alerts; on the run's last
        tick also the alerts the detector held back (its ``flush()``, if it has one)."""
        if request.tick_period_ns != self._period_ns:  # the scenario's own tick period
            self.reset(self._seed, request.tick_period_ns)
        delivered = request.tick - 1  # rx_frames crossed the bus during tick k - 1
        batch = FrameBatch.from_frames(request.rx_frames)
        found = list(self._feed(batch, delivered))
        if request.last_tick and self._fitting is None:
            # No request follows: what the detector still holds back (the last clock-offset
            # block) is reported now, not lost (the plug-in contract's optional flush()).
            flush = getattr(self.detector, 'flush', None)
            if flush is not None:
                found.extend(flush())
        alerts = tuple(from_detector_alert(a, delivered) for a in found)
        state = IdsState(request.tick, len(request.rx_frames), alerts)
        return StepResult((), state)
