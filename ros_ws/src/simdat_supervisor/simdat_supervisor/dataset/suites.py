"""Suite definitions and their grid: which runs a benchmark suite holds.

A definition (``standard.yaml`` and ``mini.yaml`` beside this module, or any file of the same
form) names the presets, attacks, weather levels and seeds; every combination is one run::

    name: standard
    duration_s: 20.0              # simulated length of every run
    seeds: [1, 2, ...]
    weather: {dry: 0.0, ...}      # level name -> rain rate [mm/h]
    presets:                      # preset name -> the drive every run of it uses
      golf: flooding              #   a packaged scenario name or a vehicle config name
      rav4: rav4_scenario
    attacks: [benign, flooding, ...]   # 'benign' or packaged attack scenario names
    attack_window: {start_tick: 100, duration_ticks: 50}   # optional: moves every attack

The scenario of a run is its preset's drive with every attack and fault section (``attacks``,
``bus``, ``ids``) taken out, then the attack scenario's ``attacks`` and ``bus`` sections put
in, ``weather.rain_mm_h`` set and the name set to ``suite_<preset>_<attack>``. The Golf drive
is the one every shipped attack scenario shares, so a Golf run is the shipped scenario at that
weather. A (preset, attack) pair whose scenario the validation of ``simdat run`` refuses (e.g.
a spoof of a message the preset's CAN database does not have) is left out of the suite, with
the refusal as its reason: availability is decided by the same checks a run makes.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml
from pydantic import Field, field_validator

from simdat_ids.attacks.spoofs import unsupported
from simdat_ids.errors import IdsError
from simdat_ids.evaluation.suite import BENIGN, Unavailable
from simdat_supervisor.errors import ConfigError, SimdatError
from simdat_supervisor.run.session import RunConfig, load_run_scenario
from simdat_supervisor.sweep.grid import SweepPoint, packaged_scenarios_dir
from simdat_vehicle.can.database import VehicleNetwork
from simdat_vehicle.errors import VehicleError
from simdat_vehicle.scenario.config import MAX_DURATION_S
from simdat_vehicle.scenario.digest import document_digest
from simdat_vehicle.schema import (
    ConfigModel,
    Items,
    KeyedValueError,
    load_mapping,
    validate_config,
)
from simdat_vehicle.vehicle_params import CONFIG_DIR, load_preset

SUITES_DIR = Path(__file__).with_name('suites')
SUITE_NAMES = ('mini', 'standard')
MAX_SUITE_RUNS = 10_000
"""Most runs one suite may plan (as a sweep)."""
DEFAULT_VEHICLE = 'golf7_1.4tsi_dsg'
RUN_CLIENTS = ('brake', 'bus', 'powertrain', 'sensor')
"""Clients of every run; attack runs add the attacker. No IDS: detectors run on the frames."""
_ATTACK_SECTIONS = ('attacks', 'bus')
_DROPPED_SECTIONS = ('attacks', 'bus', 'ids')
_NAME = r'^[a-z0-9_]+$'


class AttackWindow(ConfigModel):
    """Where every attack of a suite runs, if not where its scenario puts it [ticks]."""

    start_tick: int = Field(ge=0)
    duration_ticks: int = Field(ge=1)


class SuiteDefinition(ConfigModel):
    """A suite definition file (see the module docstring)."""

    name: str = Field(min_length=1, max_length=40, pattern=_NAME)
    duration_s: float = Field(gt=0.0, le=MAX_DURATION_S)
    seeds: Items[int] = Field(min_length=1)
    weather: dict[str, float] = Field(min_length=1)
    """Level name -> rain rate [mm/h]."""
    presets: dict[str, str] = Field(min_length=1)
    """Preset name -> its drive: a packaged scenario name or a vehicle config scenario name."""
    attacks: Items[str] = Field(min_length=1)
    attack_window: AttackWindow | None = None

    @field_validator('seeds')
    @classmethod
    def _seeds(cls, seeds: tuple[int, ...]) -> tuple[int, ...]:
        if len(set(seeds)) != len(seeds):
            raise ValueError('seeds repeat')
        if not all(0 <= s < 2 ** 63 for s in seeds):
            raise ValueError('seeds are integers in [0, 2^63)')
        return seeds

    @field_validator('weather')
    @classmethod
    def _weather(cls, weather: dict[str, float]) -> dict[str, float]:
        for level, rain in weather.items():
            if not _word(level):
                raise KeyedValueError(level, 'a level name is lower-case letters, digits, _')
            if not (math.isfinite(rain) and 0.0 <= rain <= 300.0):
                raise KeyedValueError(level, f'rain rate {rain} must be in [0, 300] mm/h')
        return weather

    @field_validator('presets')
    @classmethod
    def _presets(cls, presets: dict[str, str]) -> dict[str, str]:
        for name in presets:
            if not _word(name):
                raise KeyedValueError(name, 'a preset name is lower-case letters, digits, _')
        return presets

    @field_validator('attacks')
    @classmethod
    def _attacks(cls, attacks: tuple[str, ...]) -> tuple[str, ...]:
        if len(set(attacks)) != len(attacks):
            raise ValueError('attacks repeat')
        for i, attack in enumerate(attacks):
            if not _word(attack):
                raise KeyedValueError(str(i), f'{attack!r} is not a scenario name')
        return attacks


def _word(text: str) -> bool:
    return bool(text) and all(c.islower() or c.isdigit() or c == '_' for c in text)


@dataclass(frozen=True)
class SuiteSpec:
    """A validated suite definition: its source, the document, its digest and the model."""
    path: Path
    document: dict[str, Any]
    digest: str
    definition: SuiteDefinition


@dataclass(frozen=True)
class SuiteRunPlan:
    """One planned run: its id, grid values, vehicle, scenario document and digest."""
    run_id: str
    preset: str
    vehicle: str
    attack: str  # attack type, or 'benign'
    variant: str  # the attack scenario's name, or 'benign'
    weather: str
    rain_mm_h: float
    seed: int
    scenario: dict[str, Any]
    scenario_text: str
    scenario_sha256: str

    @property
    def clients(self) -> tuple[str, ...]:
        """The run's clients, sorted."""
        return tuple(sorted(RUN_CLIENTS + (() if self.attack == BENIGN else ('attacker',))))

    def point(self, scenarios_dir: Path, runs_dir: Path, duration_s: float,
              index: int) -> SweepPoint:
        """The run as a sweep point (its scenario file under ``scenarios_dir``)."""
        params = (('preset', self.preset), ('attack', self.attack), ('variant', self.variant),
                  ('weather', self.weather), ('seed', self.seed))
        config = RunConfig(scenario_path=scenarios_dir / f'{self.run_id}.yaml',
                           output_dir=runs_dir / self.run_id, seed=self.seed,
                           mode='inprocess', duration_s=duration_s, clients=self.clients)
        return SweepPoint(index, self.run_id, params, config)


@dataclass(frozen=True)
class SuitePlan:
    """Every run of a suite (sorted by run id) and the pairs it could not include."""
    spec: SuiteSpec
    runs: tuple[SuiteRunPlan, ...]
    unavailable: tuple[Unavailable, ...]


def suite_path(name_or_path: str) -> Path:
    """The definition file of a packaged suite name (standard, mini) or a YAML path."""
    if name_or_path in SUITE_NAMES:
        return SUITES_DIR / f'{name_or_path}.yaml'
    path = Path(name_or_path)
    if path.suffix in ('.yaml', '.yml') and path.is_file():
        return path
    raise ConfigError(f'--suite: {name_or_path!r} is neither a suite name '
                      f'({", ".join(SUITE_NAMES)}) nor a suite YAML file')


def load_suite_definition(name_or_path: str) -> SuiteSpec:
    """Read and validate a suite definition; errors name the file and key."""
    path = suite_path(name_or_path)
    return spec_of(load_mapping(path, error=ConfigError), path)


def spec_of(doc: dict[str, Any], path: Path) -> SuiteSpec:
    """A suite definition document (from a file, or as suite.json embeds it), validated."""
    definition = validate_config(SuiteDefinition, doc, path, error=ConfigError)
    runs = (len(definition.seeds) * len(definition.weather) * len(definition.presets)
            * len(definition.attacks))
    if runs > MAX_SUITE_RUNS:
        raise ConfigError(f'{path}: {runs} runs, more than the limit of {MAX_SUITE_RUNS}')
    return SuiteSpec(path, doc, document_digest(doc, str(path)), definition)


def _scenario_doc(name: str, source: Path, key: str) -> dict[str, Any]:
    for candidate in (packaged_scenarios_dir() / f'{name}.yaml', CONFIG_DIR / f'{name}.yaml'):
        if candidate.is_file():
            return load_mapping(candidate, error=ConfigError)
    raise ConfigError(f'{source}: {key}: {name!r} is not a packaged scenario '
                      f'({packaged_scenarios_dir()}) nor a vehicle config scenario ({CONFIG_DIR})')


def _attack_type(doc: dict[str, Any], source: Path, key: str) -> str:
    attacks = doc.get('attacks') or []
    kinds = sorted({str(a.get('type')) for a in attacks if isinstance(a, dict)})
    if len(kinds) != 1:
        raise ConfigError(f'{source}: {key}: a suite attack scenario has attacks of exactly one '
                          f'type, this one has {kinds or "none"}')
    return kinds[0]


def scenario_of(drive: dict[str, Any], attack_doc: dict[str, Any] | None, preset: str,
                variant: str, rain_mm_h: float, window: AttackWindow | None) -> dict[str, Any]:
    """A run's scenario document: the drive, the attack's sections, the weather, a name."""
    doc = {k: copy.deepcopy(v) for k, v in drive.items() if k not in _DROPPED_SECTIONS}
    doc['name'] = f'suite_{preset}_{variant}'
    weather = dict(doc.get('weather') or {})
    weather['rain_mm_h'] = rain_mm_h
    doc['weather'] = weather
    if attack_doc is not None:
        for section in _ATTACK_SECTIONS:
            if section in attack_doc:
                doc[section] = copy.deepcopy(attack_doc[section])
        if window is not None:
            for attack in doc['attacks']:
                attack['start_tick'] = window.start_tick
                attack['duration_ticks'] = window.duration_ticks
    return doc


def scenario_text(doc: dict[str, Any]) -> str:
    """The YAML text a run's scenario file holds (it enters the recording: deterministic)."""
    return yaml.safe_dump(doc, sort_keys=False)


def missing_victim(attack: str, vehicle: str) -> str | None:
    """Why an attack cannot act on a preset's bus (its DBC lacks the victim message), or None."""
    return unsupported(attack, vehicle_network_of(vehicle))


def vehicle_network_of(vehicle: str) -> VehicleNetwork:
    """The bus of a vehicle preset."""
    return VehicleNetwork.for_vehicle(load_preset(vehicle).can)


def _refusal(doc: dict[str, Any], text: str, clients: tuple[str, ...], duration_s: float,
             scratch: Path) -> str | None:
    """Why ``simdat run`` would refuse the scenario (or the attack cannot act), or None."""
    path = scratch / 'candidate.yaml'
    path.write_text(text, encoding='utf-8')
    try:
        config = RunConfig(scenario_path=path, output_dir=scratch / 'run', seed=0,
                           mode='inprocess', duration_s=duration_s, clients=clients).validated()
        scenario = load_run_scenario(config)
    except (SimdatError, VehicleError, IdsError) as err:
        return ' '.join(str(err).replace(str(path), doc['name']).split())
    for attack in sorted({str(a.get('type')) for a in scenario.attacks}):
        reason = missing_victim(attack, scenario.vehicle)
        if reason is not None:
            return reason
    return None


def plan_suite(spec: SuiteSpec, scratch: Path) -> SuitePlan:
    """Every run of the suite, validated; ``scratch`` is a folder for candidate scenarios."""
    definition = spec.definition
    runs: list[SuiteRunPlan] = []
    unavailable: list[Unavailable] = []
    for preset, drive_name in sorted(definition.presets.items()):
        drive = _scenario_doc(drive_name, spec.path, f'presets.{preset}')
        vehicle = str(drive.get('vehicle', DEFAULT_VEHICLE))
        for variant in sorted(definition.attacks):
            if variant == BENIGN:
                attack_doc, attack = None, BENIGN
            else:
                attack_doc = _scenario_doc(variant, spec.path, f'attacks.{variant}')
                attack = _attack_type(attack_doc, spec.path, f'attacks.{variant}')
            checked = False
            for level, rain in sorted(definition.weather.items()):
                doc = scenario_of(drive, attack_doc, preset, variant, rain,
                                  definition.attack_window)
                text = scenario_text(doc)
                plan = SuiteRunPlan('', preset, vehicle, attack, variant, level, rain, 0, doc,
                                    text, document_digest(doc, doc['name']))
                if not checked:  # the weather never decides availability: check once
                    reason = _refusal(doc, text, plan.clients, definition.duration_s, scratch)
                    if reason is not None:
                        unavailable.append(Unavailable(preset, variant, reason))
                        break
                    checked = True
                for seed in sorted(definition.seeds):
                    run_id = f'{preset}-{variant}-{level}-s{seed:02d}'
                    runs.append(SuiteRunPlan(run_id, preset, vehicle, attack, variant, level,
                                             rain, seed, doc, text, plan.scenario_sha256))
    runs.sort(key=lambda r: r.run_id)
    return SuitePlan(spec, tuple(runs), tuple(unavailable))
