"""Scenario configuration: pydantic v2 models of the scenario YAML and its safe loader.

Every bad value raises ScenarioError('<file>: <key.path>: <reason>'), unknown keys included.
The ``attacks`` list and the ``ids`` mapping belong to the IDS package (which this one must
not import): here they are kept raw, only their container types are checked; the run
preparation validates them with simdat_ids' models before any process starts.

Stated limits (the README's scenario table): duration, tick period, planned tick count,
lanes and background vehicles are bounded below, so a typo cannot plan a run that hangs or
fills the disk.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Literal

from pydantic import Field, PrivateAttr, field_validator, model_validator

from simdat_vehicle.errors import ScenarioError
from simdat_vehicle.schema import (
    ConfigModel,
    FloatOrInf,
    Items,
    KeyedValueError,
    load_mapping,
    validate_config,
)

DEFAULT_SCENARIO_PATH = Path(__file__).parents[1] / 'config' / 'default_scenario.yaml'
BACKENDS = ('highway', 'kinematic')
EVENT_TYPES = ('lead_brake', 'cut_in')

MAX_DURATION_S = 86_400.0
"""Longest scenario [s]: one simulated day."""
MIN_TICK_PERIOD_S = 0.001
"""Shortest tick period [s] (1 kHz; the CLI's --tick-period has the same range)."""
MAX_TICK_PERIOD_S = 1.0
"""Longest tick period [s]."""
MAX_TICKS = 1_000_000
"""Most ticks one run may plan (5.6 h at 20 ms); more is refused before anything starts."""
MAX_LANES = 8
"""Most lanes of the road."""
MAX_VEHICLES = 50
"""Most background vehicles (highway backend); highway-env's own default is 50."""
MAX_SPEED_MPS = 60.0
"""Highest speed of any vehicle [m/s] (216 km/h)."""


class EnvironmentConfig(ConfigModel):
    """Road and traffic. ``backend`` is required: a missing one must not switch it silently."""

    backend: Literal['highway', 'kinematic']
    lanes: int = Field(3, ge=1, le=MAX_LANES)
    vehicles_count: int = Field(0, ge=0, le=MAX_VEHICLES)
    """Background traffic besides ego and lead (highway backend only)."""
    vehicles_density: float = Field(1.0, gt=0.0, le=10.0)
    road_length_m: float = Field(10_000.0, ge=100.0, le=1_000_000.0)
    road_grade_rad: float = Field(0.0, ge=-0.3, le=0.3)
    ego_lane: int = Field(1, ge=0, le=MAX_LANES - 1)
    """Lane of the ego (0 = rightmost); default min(1, lanes - 1)."""

    @model_validator(mode='before')
    @classmethod
    def _default_ego_lane(cls, data: Any) -> Any:
        if isinstance(data, dict) and 'ego_lane' not in data:
            lanes = data.get('lanes', 3)
            if isinstance(lanes, int) and not isinstance(lanes, bool):
                return {**data, 'ego_lane': max(0, min(1, lanes - 1))}
        return data

    @model_validator(mode='after')
    def _lane_on_road(self) -> EnvironmentConfig:
        if self.ego_lane >= self.lanes:
            raise KeyedValueError('ego_lane', f'must be < lanes ({self.lanes}), got '
                                  f'{self.ego_lane}')
        return self


class SpeedPoint(ConfigModel):
    """One step of the ego's target speed profile."""

    t_s: float = Field(ge=0.0)
    speed_mps: float = Field(ge=0.0, le=MAX_SPEED_MPS)


class EgoConfig(ConfigModel):
    """The ego vehicle's driver model."""

    initial_speed_mps: float = Field(25.0, ge=0.0, le=MAX_SPEED_MPS)
    speed_profile: Items[SpeedPoint] = ()
    """Target speed, stepwise: each point holds from t_s on. Empty: hold the initial speed."""
    max_accel_mps2: float = Field(2.0, gt=0.0, le=10.0)
    max_decel_mps2: float = Field(3.0, gt=0.0, le=12.0)
    speed_gain_per_s: float = Field(0.5, gt=0.0, le=100.0)
    follow_time_gap_s: float = Field(1.5, ge=0.0, le=10.0)
    """Gap keeping to the lead (0 disables: the ego then ignores the lead)."""
    standstill_gap_m: float = Field(5.0, ge=0.0, le=1000.0)

    @field_validator('speed_profile')
    @classmethod
    def _non_decreasing(cls, points: tuple[SpeedPoint, ...]) -> tuple[SpeedPoint, ...]:
        if any(b.t_s < a.t_s for a, b in zip(points, points[1:], strict=False)):
            raise ValueError('t_s must be non-decreasing')
        return points

    def target_speed_mps(self, t_s: float) -> float:
        """Target speed [m/s] at simulated time t_s [s]."""
        target = self.initial_speed_mps
        for point in self.speed_profile:
            if point.t_s <= t_s:
                target = point.speed_mps
        return target


class LeadConfig(ConfigModel):
    """The vehicle ahead of the ego in its lane."""

    present: bool = True
    initial_gap_m: float = Field(50.0, gt=0.0, le=10_000.0)
    initial_speed_mps: float = Field(25.0, ge=0.0, le=MAX_SPEED_MPS)


class WeatherConfig(ConfigModel):
    """Rain and fog seen by the sensors."""

    rain_mm_h: float = Field(0.0, ge=0.0, le=300.0)
    fog_visibility_m: FloatOrInf = Field(math.inf, gt=0.0)
    """Meteorological visibility [m]; .inf (or null) = no fog."""

    @field_validator('fog_visibility_m', mode='before')
    @classmethod
    def _null_is_no_fog(cls, value: Any) -> Any:
        return math.inf if value is None else value


class BusConfig(ConfigModel):
    """Forensic-bus faults (issue 13): random bit errors, error frames, fault confinement."""

    bit_error_rate: float = Field(0.0, ge=0.0, le=1e-2)
    """Probability that a transmitted bit is corrupted [1 per bit]; 0 = an error-free bus."""


class EventConfig(ConfigModel):
    """A scripted traffic event."""

    type: Literal['lead_brake', 'cut_in']
    t_s: float = Field(ge=0.0)
    decel_mps2: float = Field(0.0, ge=0.0, le=12.0)
    """lead_brake: deceleration held until standstill or for duration_s."""
    duration_s: FloatOrInf = Field(math.inf, gt=0.0)
    gap_m: float = Field(15.0, gt=0.0, le=1000.0)
    """cut_in: gap ahead of the ego when the vehicle enters the ego lane."""
    speed_mps: float = Field(20.0, ge=0.0, le=MAX_SPEED_MPS)

    @model_validator(mode='after')
    def _brake_has_decel(self) -> EventConfig:
        if self.type == 'lead_brake' and 'decel_mps2' not in self.model_fields_set:
            raise KeyedValueError('decel_mps2', 'missing (required by lead_brake)')
        return self


class ScenarioConfig(ConfigModel):
    """A whole scenario file. ``source`` (the file it came from) is not a YAML key."""

    name: str = Field(min_length=1, max_length=200)
    duration_s: float = Field(gt=0.0, le=MAX_DURATION_S)
    tick_period_s: float = Field(0.02, ge=MIN_TICK_PERIOD_S, le=MAX_TICK_PERIOD_S)
    environment: EnvironmentConfig
    ego: EgoConfig = EgoConfig()
    lead: LeadConfig = LeadConfig()
    weather: WeatherConfig = WeatherConfig()
    events: Items[EventConfig] = ()
    vehicle: str = Field('golf7_1.4tsi_dsg', min_length=1, max_length=4096)
    """Vehicle preset whose model and DBC the ECUs use: a name of
    simdat_vehicle.vehicle_params.PRESETS, or the path of a preset YAML (``.yaml``/``.yml``,
    absolute or from the working directory; e.g. one ``simdat identify --preset-out``
    wrote)."""
    bus: BusConfig = BusConfig()
    attacks: Items[dict[str, Any]] = ()
    """Raw attack entries; validated by simdat_ids.attacks.schema at run preparation."""
    ids: dict[str, Any] = {}
    """Raw ``ids:`` mapping; validated by simdat_ids.attacks.schema at run preparation."""
    _source: str = PrivateAttr('<memory>')

    @field_validator('events', 'attacks', mode='before')
    @classmethod
    def _null_is_empty_list(cls, value: Any) -> Any:
        return [] if value is None else value

    @field_validator('vehicle')
    @classmethod
    def _known_vehicle(cls, value: str) -> str:
        from simdat_vehicle.vehicle_params import PRESETS

        if value not in PRESETS and not value.lower().endswith(('.yaml', '.yml')):
            raise ValueError(f'expected one of {", ".join(sorted(PRESETS))} or the path of a '
                             f'preset .yaml, got {value!r}')
        return value

    @field_validator('ids', mode='before')
    @classmethod
    def _null_is_empty_mapping(cls, value: Any) -> Any:
        return {} if value is None else value

    @model_validator(mode='after')
    def _consistent(self) -> ScenarioConfig:
        ticks = self.duration_s / self.tick_period_s
        if abs(ticks - round(ticks)) > 1e-6:
            raise KeyedValueError('duration_s', f'not a whole number of ticks of '
                                  f'{self.tick_period_s:g} s')
        if round(ticks) > MAX_TICKS:
            raise KeyedValueError('duration_s', f'{round(ticks)} ticks of '
                                  f'{self.tick_period_s:g} s, more than the limit of {MAX_TICKS}')
        for index, event in enumerate(self.events):
            if event.t_s > self.duration_s:
                raise KeyedValueError(f'events.{index}.t_s', f'{event.t_s:g} s is after the '
                                      f'end of the scenario ({self.duration_s:g} s)')
            if event.type == 'lead_brake' and not self.lead.present:
                raise KeyedValueError(f'events.{index}.type',
                                      'lead_brake needs lead.present: true')
        cut_ins = sum(e.type == 'cut_in' for e in self.events)
        if cut_ins > 1:
            raise KeyedValueError('events', 'at most one cut_in event')
        if cut_ins and self.environment.lanes < 2:
            raise KeyedValueError('events', 'cut_in needs at least 2 lanes')
        return self

    @property
    def source(self) -> str:
        """The file the scenario was read from ('<memory>' when built in code)."""
        return self._source

    @property
    def tick_count(self) -> int:
        """Number of ticks of the whole scenario."""
        return int(round(self.duration_s / self.tick_period_s))

    def replace(self, **changes: Any) -> ScenarioConfig:
        """A copy with ``changes`` applied and validated again (the source is kept)."""
        doc = self.model_dump()
        doc.update(changes)
        return parse_scenario(doc, self._source)


def parse_scenario(doc: Any, source: str = '<memory>') -> ScenarioConfig:
    """A scenario validated from a parsed YAML document; ScenarioError on any bad value."""
    if doc is None or doc == {}:
        raise ScenarioError(f'{source}: <root>: empty scenario')
    scenario = validate_config(ScenarioConfig, doc, source, error=ScenarioError)
    scenario = scenario.model_copy(update={'events': tuple(
        sorted(scenario.events, key=lambda e: e.t_s))})
    scenario._source = source
    return scenario


def load_scenario(path: Path | str = DEFAULT_SCENARIO_PATH) -> ScenarioConfig:
    """Read a scenario file safely (size, encoding, aliases) and validate it."""
    path = Path(path)
    return parse_scenario(load_mapping(path, error=ScenarioError), str(path))
