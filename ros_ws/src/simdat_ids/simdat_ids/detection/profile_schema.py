"""The IDS profile YAML as pydantic v2 models (the schema ``simdat schema`` exports).

Built on the shared schema base (``simdat_vehicle.schema``): unknown keys, wrong types and
out-of-range values are refused with one line ``<file>: <key.path>: <reason>``. Names of
signals are checked against the DBC afterwards, in ``profile.py``, with the same format.
Units are in the key names (``_s``, ``_mps``, ``_rpm``; rpm because spec sheets give it).
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import Field, model_validator

from simdat_vehicle.schema import ConfigModel, Items, KeyedValueError

MAX_STANDARD_ID = 0x7FF
MAX_EXTENDED_ID = 0x1FFFFFFF


class LayoutSignal(ConfigModel):
    """A signal given by its bit layout (DBC conventions) where there is no DBC."""

    name: str = Field(min_length=1)
    id: int = Field(ge=0)
    extended: bool = False
    start_bit: int = Field(ge=0, le=63)
    length: int = Field(ge=1, le=64)
    byte_order: Literal['little_endian', 'big_endian'] = 'little_endian'
    signed: bool = False
    scale: float = 1.0
    offset: float = 0.0
    min: float | None = None
    max: float | None = None
    unit: str = ''

    @model_validator(mode='after')
    def _id_fits(self) -> LayoutSignal:
        limit = MAX_EXTENDED_ID if self.extended else MAX_STANDARD_ID
        if self.id > limit:
            kind = '29-bit extended' if self.extended else '11-bit standard'
            hint = '' if self.extended else '; set extended: true for a 29-bit id'
            raise KeyedValueError('id', f'0x{self.id:X} is not a {kind} CAN id (max '
                                        f'0x{limit:X}{hint})')
        return self


class PackagedFile(ConfigModel):
    """A file shipped inside an importable Python package."""

    package: str = Field(min_length=1)
    path: str = Field(min_length=1)


class Periodicity(ConfigModel):
    """Inter-arrival rule settings."""

    min_frames: int = Field(20, ge=2)
    aperiodic_jitter_fraction: float = Field(0.5, gt=0.0)
    min_tolerance_s: float = Field(0.0, ge=0.0)


class RangeSettings(ConfigModel):
    """Range rule settings."""

    margin_fraction: float = Field(0.1, ge=0.0)
    learn_byte_states: bool = True


class Burst(ConfigModel):
    """Burst rule settings."""

    window_s: float = Field(0.1, gt=0.0)
    count_margin: int = Field(2, ge=0)


class Calibration(ConfigModel):
    """Paper VI-B calibration: tolerance = quantile of benign residuals x scale."""

    quantile: float = Field(0.99, gt=0.0, le=1.0)
    scale: float = Field(1.0, gt=0.0)


class DecoupledState(ConfigModel):
    """A signal whose listed values mean the engine is not coupled to the wheels."""

    signal: str = Field(min_length=1)
    decoupled_values: Items[float] = Field(min_length=1)
    max_age_s: float = Field(2.0, gt=0.0)
    """How long a value of this signal stays valid [s] (state messages are often slow)."""


class LockupRelease(ConfigModel):
    """A signal whose listed values mean the TCM may have released the lock-up clutch."""

    signal: str = Field(min_length=1)
    values: Items[float] = Field(min_length=1)


class Converter(ConfigModel):
    """Torque converter of an automatic: a slip band below lock-up, and where it is released."""

    lockup_min_speed_mps: float = Field(ge=0.0)
    """Below this vehicle speed the converter may be unlocked (slipping) [m/s]."""
    min_speed_ratio: float = Field(gt=0.0, le=1.0)
    """Lowest turbine/engine speed ratio while slipping in motion (coupling range)."""
    stall_speed_rpm: float = Field(gt=0.0)
    """Highest engine speed with the turbine held (full throttle stall) [rpm]."""
    release: Items[LockupRelease] = ()
    """Signal states in which lock-up may be released at any speed (braking, closed
    throttle): the converter may then slip both ways, the engine anywhere from idle up to the
    slip band."""
    release_hold_s: float = Field(1.5, ge=0.0)
    """How long after such a state lock-up may still be open or closing [s]."""


class AutoMode(ConfigModel):
    """A selector signal and its values in which the gearbox shifts by itself (D); in
    others (S / manual, where the driver may downshift at will) no shift cause is needed."""

    signal: str = Field(min_length=1)
    values: Items[float] = Field(min_length=1)
    max_age_s: float = Field(2.0, gt=0.0)
    """How long a value of this signal stays valid [s] (selector messages are often slow)."""


class ShiftCause(ConfigModel):
    """Without a gear signal: what a downshift needs first (rules/shift_cause.py).

    An automatic or DCT in its automatic mode moves down a gear only for a cause: the pedal
    (or torque demand) rose (kick-down, part-throttle downshift), or the engine speed in the
    present gear fell low (coasting down to its lugging limit). The engine leaving its
    gear's line upwards with neither is no shift, so no transit between lines is allowed.
    """

    demand: Items[str] = Field(min_length=1)
    """Demand signals (MESSAGE.SIGNAL): accelerator pedal, engine torque or torque request;
    a rise of any of them explains a downshift (torque covers cruise control)."""
    window_s: float = Field(gt=0.0, le=10.0)
    """How long before the engine leaves a gear's line its pedal rise may have come [s]."""
    coast_downshift_max_rpm: float = Field(0.0, ge=0.0)
    """Prior: a downshift without a pedal rise starts with the engine below this in the
    present gear [rpm]; training raises it to the highest such start seen (x 1.05)."""
    max_age_s: float = Field(0.1, gt=0.0)
    """A demand value older than this is stale: no check then [s]."""
    auto_mode: AutoMode | None = None
    """Without it the box is taken to shift by itself all the time."""


class Engine(ConfigModel):
    """Engine-to-wheel coupling (paper eq. 4) tracked as a gear state over time."""

    enabled: bool = True
    engine_speed: str | None = None
    gear: str | None = None
    target_gear: str | None = None
    """Gear being shifted into; equal to ``gear`` when no shift runs (optional)."""
    wheel_speeds: Items[str] = ()
    transmission: Literal['automatic', 'manual', 'dct'] = 'dct'
    gear_ratios: dict[int, float] = Field(default_factory=dict)
    final_drive_ratio: float = Field(1.0, gt=0.0)
    tyre_radius_m: float = Field(0.3, gt=0.0)
    min_speed_mps: float = Field(2.0, ge=0.0)
    max_age_s: float = Field(0.1, gt=0.0)
    idle_speed_rpm: float = Field(0.0, ge=0.0)
    max_speed_rpm: float | None = Field(None, gt=0.0)
    max_engine_accel_rpm_per_s: float | None = Field(None, gt=0.0)
    shift_time_s: float = Field(0.5, gt=0.0)
    min_gear_dwell_s: float = Field(0.1, ge=0.0)
    """Without a gear signal: time on a new gear's line before the tracker adopts it [s]."""
    sample_skew_s: float = Field(0.0, ge=0.0)
    """How far apart in time the engine and wheel samples compared may be [s]."""
    settle_s: float = Field(0.0, ge=0.0)
    """With target_gear: time after the reported gears change in which the engine may still
    be between lines (driveline shuffle) [s]."""
    max_gear_step: int = Field(2, ge=1)
    min_tolerance_rpm: float = Field(0.0, ge=0.0)
    relative_tolerance: float = Field(0.0, ge=0.0, lt=0.5)
    """Each gear's band widened by this fraction of its line (tyre radius uncertainty)."""
    clutch: DecoupledState | None = None
    neutral: DecoupledState | None = None
    converter: Converter | None = None
    shift_cause: ShiftCause | None = None

    @model_validator(mode='after')
    def _complete(self) -> Engine:
        if not self.enabled:
            return self
        if self.engine_speed is None:
            raise KeyedValueError('engine_speed', 'missing (required when enabled)')
        if not self.wheel_speeds:
            raise KeyedValueError('wheel_speeds', 'must list at least one signal')
        if not self.gear_ratios:
            raise KeyedValueError('gear_ratios', 'missing or empty (required when enabled)')
        for gear, ratio in self.gear_ratios.items():
            if gear < 1 or not ratio > 0.0:
                raise KeyedValueError(f'gear_ratios.{gear}', 'gears count from 1 and ratios '
                                      f'must be > 0, got {ratio!r}')
        if self.target_gear is not None and self.gear is None:
            raise KeyedValueError('target_gear', 'needs gear (the actual gear) too')
        if self.transmission == 'manual' and self.clutch is None and self.neutral is None:
            raise KeyedValueError('clutch', 'a manual gearbox needs a clutch or neutral signal')
        if self.converter is not None and self.transmission != 'automatic':
            raise KeyedValueError('converter', 'only an automatic has a torque converter')
        if self.max_speed_rpm is not None and self.max_speed_rpm <= self.idle_speed_rpm:
            raise KeyedValueError('max_speed_rpm', 'must be above idle_speed_rpm')
        return self


class ConsistencyGroup(ConfigModel):
    """Signals measuring the same speed."""

    name: str = Field(min_length=1)
    signals: Items[str] = Field(min_length=2)
    max_age_s: float = Field(0.05, gt=0.0)
    min_tolerance: float = Field(0.0, ge=0.0)


class RateLimit(ConfigModel):
    """|d signal / dt| bound [SI / s]; null = calibrate from the training set."""

    signal: str = Field(min_length=1)
    max_rate_per_s: float | None = Field(None, gt=0.0)


class Kinematic(ConfigModel):
    """Cross-signal physics rules."""

    engine: Engine | None = None
    consistency_groups: Items[ConsistencyGroup] = ()
    rate_limits: Items[RateLimit] = ()


class SecOc(ConfigModel):
    """SecOC-secured messages (layouts from the DBC)."""

    messages: Items[str] = ()
    window_ticks: int = Field(3, ge=0)


class Integrity(ConfigModel):
    """Checksum and counter check of one message."""

    message: str = Field(min_length=1)
    checksum: Literal['toyota', 'honda', 'autosar_e2e_p1'] | None = None
    checksum_signal: str | None = None
    """Defaults: CHECKSUM (toyota, honda); required for autosar_e2e_p1."""
    counter_signal: str | None = None
    counter_modulo: int | None = Field(None, ge=2)
    """Counter wrap; defaults: 2**length, 15 for autosar_e2e_p1 (profile 1 skips 15)."""
    data_id: int | None = Field(None, ge=0, le=0xFFFF)
    """E2E data ID; default: the DBC's E2EDataId attribute, else the frame id."""

    @model_validator(mode='after')
    def _something(self) -> Integrity:
        if self.checksum is None and self.counter_signal is None:
            raise KeyedValueError('checksum', 'give a checksum kind, a counter_signal or both')
        if self.checksum == 'autosar_e2e_p1' and self.checksum_signal is None:
            raise KeyedValueError('checksum_signal', 'required for autosar_e2e_p1')
        return self


class ProfileModel(ConfigModel):
    """An IDS vehicle profile: which signals to decode and the car's drivetrain figures."""

    name: str = Field(min_length=1)
    dbc: str | PackagedFile | None = None
    signals: Items[str | dict[str, Any]] = ()
    """DBC signal names, or bit layouts (checked as LayoutSignal, see profile.py)."""
    all_dbc_signals: bool = False
    auto_byte_fields: bool = False
    periodicity: Periodicity = Periodicity()
    range: RangeSettings = RangeSettings()
    burst: Burst = Burst()
    calibration: Calibration = Calibration()
    kinematic: Kinematic = Kinematic()
    secoc: SecOc = SecOc()
    integrity: Items[Integrity] = ()
    fit: dict[str, Any] | None = None
    """How tolerances are fitted (rules/ fit settings; checked where it is parsed)."""
    provenance: dict[str, str] = Field(default_factory=dict)
    """Free text: where each figure comes from and what was fitted on what."""
