"""Vehicle presets (config/*.yaml): pydantic v2 models on the schema base, and their loader.

Every figure in a preset file carries its source next to it; these models check that the
figures are physically admissible and consistent. Keys are as written in the YAML (rpm where
the key says ``_rpm``, km/h where it says ``_kmh``); the models downstream read SI through the
``*_radps`` / ``*_mps`` properties, so that no model sees an rpm.

A preset has either a dry clutch (``launch:``, the Golf's DSG) or a torque converter
(``torque_converter:``, the RAV4's U760E) as launch device, and its gearbox picks gears either
by cost (``transmission.cost_selection:``, paper eq. 2) or by a shift schedule
(``transmission.shift_schedule:``, speed/pedal lines of a planetary automatic).
"""

from __future__ import annotations

import math
from functools import cached_property
from itertools import pairwise
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Literal

from pydantic import Field, model_validator

from simdat_vehicle.errors import ParameterError
from simdat_vehicle.schema import ConfigModel, Items, KeyedValueError, load_config

if TYPE_CHECKING:
    from simdat_vehicle.can.ecu_timing import EcuTimingParams

RPM_TO_RADPS = 2.0 * math.pi / 60.0
KMH_TO_MPS = 1.0 / 3.6
CONFIG_DIR = Path(__file__).with_name('config')
DEFAULT_VEHICLE_PATH = CONFIG_DIR / 'vehicle.yaml'
PRESETS = {
    'golf7_1.4tsi_dsg': DEFAULT_VEHICLE_PATH,
    'rav4_2018_2.5': CONFIG_DIR / 'rav4_2018.yaml',
}
"""Vehicle presets by the name a scenario's ``vehicle:`` key gives."""

Positive = Annotated[float, Field(gt=0.0)]
NonNegative = Annotated[float, Field(ge=0.0)]
Fraction = Annotated[float, Field(gt=0.0, le=1.0)]
"""A number in (0, 1]."""
ClosedFraction = Annotated[float, Field(ge=0.0, le=1.0)]
"""A number in [0, 1]."""


def _increasing(values: tuple[float, ...], key: str) -> None:
    if any(b <= a for a, b in pairwise(values)):
        raise KeyedValueError(key, 'must be strictly increasing')


class BodyParams(ConfigModel):
    """Mass, aerodynamics, tyres and the air and gravity the road load uses."""

    mass_kg: Positive
    """Test mass [kg]."""
    drag_coefficient: Fraction
    frontal_area_m2: Positive
    rolling_resistance_coefficient: Fraction
    tyre_rolling_radius_m: Positive
    wheel_inertia_kgm2: NonNegative
    """All wheels, discs and half shafts together [kg m^2]."""
    air_density_kgpm3: Positive
    """A stated parameter: 1.225 (ISO 2533) by default; FASTSim's effective value is ~1.17."""
    gravity_mps2: Positive


class EngineParams(ConfigModel):
    """Full-load curve, friction, efficiency and limits of the engine."""

    displacement_m3: Positive
    idle_speed_rpm: Positive
    max_speed_rpm: Positive
    inertia_kgm2: Positive
    full_load_speed_rpm: Items[Positive] = Field(min_length=2)
    full_load_torque_nm: Items[Positive] = Field(min_length=2)
    fmep_coefficients_bar: Items[float] = Field(min_length=3, max_length=3)
    """fmep [bar] = c0 + c1 (N/1000) + c2 (N/1000)^2, N in rpm (Heywood eq. 13.15)."""
    indicated_efficiency: Fraction
    fuel_lower_heating_value_jpkg: Positive
    fuel_cut_min_speed_rpm: Positive
    throttle_progression: Positive

    @model_validator(mode='after')
    def _consistent(self) -> EngineParams:
        speeds = self.full_load_speed_rpm
        if len(speeds) != len(self.full_load_torque_nm):
            raise KeyedValueError('full_load_torque_nm', 'length differs from full_load_speed_rpm')
        _increasing(speeds, 'full_load_speed_rpm')
        if self.idle_speed_rpm >= self.max_speed_rpm:
            raise KeyedValueError('idle_speed_rpm', 'must be below max_speed_rpm')
        if speeds[0] > self.idle_speed_rpm or speeds[-1] < self.max_speed_rpm:
            raise KeyedValueError('full_load_speed_rpm', 'must span idle_speed_rpm..max_speed_rpm')
        return self

    @property
    def idle_speed_radps(self) -> float:
        """Warm idle speed [rad/s]."""
        return self.idle_speed_rpm * RPM_TO_RADPS

    @property
    def max_speed_radps(self) -> float:
        """Highest engine speed (fuel cut-off) [rad/s]."""
        return self.max_speed_rpm * RPM_TO_RADPS

    @property
    def fuel_cut_min_speed_radps(self) -> float:
        """Below this speed the overrun fuel cut-off ends [rad/s]."""
        return self.fuel_cut_min_speed_rpm * RPM_TO_RADPS

    @cached_property
    def full_load_speed_radps(self) -> tuple[float, ...]:
        """Breakpoints of the full-load curve [rad/s]."""
        return tuple(n * RPM_TO_RADPS for n in self.full_load_speed_rpm)


class CostSelection(ConfigModel):
    """Weights of the cost-based gear choice (paper eq. 2)."""

    efficiency_weight: Positive
    smoothness_weight: NonNegative
    shift_cost: Positive
    recent_shift_cost: NonNegative
    recent_shift_time_constant_s: Positive
    upshift_speed_margin_rpm: NonNegative
    """An upshift must leave the engine this far above the lugging limit [rpm]."""
    coast_downshift_horizon_s: NonNegative
    """Look-ahead of the lugging check in a forced coasting downshift [s]."""

    @property
    def upshift_speed_margin_radps(self) -> float:
        """upshift_speed_margin_rpm [rad/s]."""
        return self.upshift_speed_margin_rpm * RPM_TO_RADPS


class ShiftSchedule(ConfigModel):
    """Up- and downshift lines of a planetary automatic: vehicle speed against pedal.

    Row i of ``upshift_speed_kmh`` is the line of the shift i+1 -> i+2; row i of
    ``downshift_speed_kmh`` that of i+2 -> i+1. Each row has one speed per ``pedal_points``
    entry and is interpolated linearly in between (held flat outside).
    """

    pedal_points: Items[ClosedFraction] = Field(min_length=1)
    """Accelerator pedal positions of the line breakpoints (0 = released, 1 = floored)."""
    upshift_speed_kmh: Items[Items[Positive]]
    downshift_speed_kmh: Items[Items[Positive]]
    kick_down_pedal: Fraction
    """Pedal beyond which a downshift the lines ask for is forced at once (kick-down)."""

    @model_validator(mode='after')
    def _consistent(self) -> ShiftSchedule:
        _increasing(self.pedal_points, 'pedal_points')
        if len(self.upshift_speed_kmh) != len(self.downshift_speed_kmh):
            raise KeyedValueError('downshift_speed_kmh', 'need one line per upshift line')
        for i, (up, down) in enumerate(zip(self.upshift_speed_kmh, self.downshift_speed_kmh,
                                           strict=True)):
            for key, line in (('upshift_speed_kmh', up), ('downshift_speed_kmh', down)):
                if len(line) != len(self.pedal_points):
                    raise KeyedValueError(f'{key}[{i}]', 'need one speed per pedal point')
            if any(d >= u for u, d in zip(up, down, strict=True)):
                raise KeyedValueError(f'downshift_speed_kmh[{i}]',
                                      'must lie below the upshift line (hysteresis)')
        return self

    def line_mps(self, speeds_kmh: tuple[float, ...], pedal: float) -> float:
        """A shift line's vehicle speed [m/s] at ``pedal`` (0..1)."""
        points = self.pedal_points
        if pedal <= points[0]:
            return speeds_kmh[0] * KMH_TO_MPS
        for (p0, v0), (p1, v1) in pairwise(zip(points, speeds_kmh, strict=True)):
            if pedal <= p1:
                return (v0 + (pedal - p0) / (p1 - p0) * (v1 - v0)) * KMH_TO_MPS
        return speeds_kmh[-1] * KMH_TO_MPS


class TransmissionParams(ConfigModel):
    """Ratios, shift transient, shift governor and gear-selection policy of the gearbox."""

    gear_ratios: Items[Positive] = Field(min_length=1)
    final_drive_ratios: Items[Positive] = Field(min_length=1)
    """One final drive per gear (a DCT has one per output shaft)."""
    efficiency: Fraction
    shift_duration_s: Positive
    torque_interruption_depth: ClosedFraction
    shock_frequency_hz: Positive
    shock_damping_ratio: Fraction
    shock_amplitude_fraction: NonNegative
    min_engine_speed_rpm: Positive
    """Lugging limit in gears >= 2 [rpm]."""
    torque_reserve_fraction: Fraction
    shift_dwell_s: NonNegative
    """An unforced shift waits until the same better gear has won this long [s]."""
    reversal_lockout_s: NonNegative
    """No unforced shift back to the gear just left for this long [s]."""
    cost_selection: CostSelection | None = None
    shift_schedule: ShiftSchedule | None = None

    @model_validator(mode='after')
    def _consistent(self) -> TransmissionParams:
        if len(self.final_drive_ratios) != len(self.gear_ratios):
            raise KeyedValueError('final_drive_ratios', 'need one per gear')
        overall = [self.overall_ratio(g) for g in range(1, self.gear_count + 1)]
        if any(b >= a for a, b in pairwise(overall)):
            raise KeyedValueError('gear_ratios', 'overall ratios must decrease with gear')
        if (self.cost_selection is None) == (self.shift_schedule is None):
            raise KeyedValueError('cost_selection',
                                  'give exactly one of cost_selection and shift_schedule')
        schedule = self.shift_schedule
        if schedule is not None and len(schedule.upshift_speed_kmh) != self.gear_count - 1:
            raise KeyedValueError('shift_schedule.upshift_speed_kmh',
                                  f'need gear count - 1 = {self.gear_count - 1} lines')
        return self

    @property
    def gear_count(self) -> int:
        """Number of forward gears."""
        return len(self.gear_ratios)

    @property
    def min_engine_speed_radps(self) -> float:
        """Lugging limit in gears >= 2 [rad/s]."""
        return self.min_engine_speed_rpm * RPM_TO_RADPS

    def overall_ratio(self, gear: int) -> float:
        """Engine speed / wheel speed in ``gear`` (1-based)."""
        return self.gear_ratios[gear - 1] * self.final_drive_ratios[gear - 1]


class LaunchParams(ConfigModel):
    """Dry-clutch launch: slip until the kinematic engine speed reaches the launch speed."""

    launch_speed_rpm: Positive
    launch_speed_gain_rpm_per_nm: NonNegative
    slip_time_constant_s: Positive

    @property
    def launch_speed_radps(self) -> float:
        """Engine speed while the clutch slips at zero torque [rad/s]."""
        return self.launch_speed_rpm * RPM_TO_RADPS

    @property
    def launch_speed_gain_radps_per_nm(self) -> float:
        """Launch speed rise per Nm of clutch torque [rad/s / Nm]."""
        return self.launch_speed_gain_rpm_per_nm * RPM_TO_RADPS


class TorqueConverterParams(ConfigModel):
    """Three-element converter with a lock-up clutch.

    Characteristic against speed ratio SR = turbine / pump speed: the capacity factor
    K(SR) = pump speed [rpm] / sqrt(pump torque [Nm]) and the torque ratio TR(SR) = turbine /
    pump torque, both interpolated linearly between the breakpoints.
    """

    speed_ratio_points: Items[ClosedFraction] = Field(min_length=2)
    capacity_factor_rpm_per_sqrt_nm: Items[Positive] = Field(min_length=2)
    torque_ratio: Items[Positive] = Field(min_length=2)
    coast_speed_ratio: Positive
    """Pump / turbine speed when the wheels drive the engine with the lock-up open."""
    lockup_min_gear: int = Field(ge=1)
    lockup_on_speed_kmh: Positive
    lockup_off_speed_kmh: Positive
    """Lock-up hysteresis: closes above the on speed, opens below the off speed."""
    lockup_engagement_s: Positive
    """Time the closing lock-up clutch slips before it couples [s] (controlled apply)."""
    lockup_release_off_pedal: bool = False
    """Lock-up opens while the driver is off the accelerator or on the brake (Toyota's ECT
    cancels it on the stop light switch and on the throttle's idle contacts)."""
    slip_time_constant_s: Positive

    @model_validator(mode='after')
    def _consistent(self) -> TorqueConverterParams:
        points = self.speed_ratio_points
        _increasing(points, 'speed_ratio_points')
        for key in ('capacity_factor_rpm_per_sqrt_nm', 'torque_ratio'):
            if len(getattr(self, key)) != len(points):
                raise KeyedValueError(key, 'need one value per speed ratio point')
        if any(b < a for a, b in pairwise(self.capacity_factor_rpm_per_sqrt_nm)):
            raise KeyedValueError('capacity_factor_rpm_per_sqrt_nm',
                                  'must not fall with the speed ratio')
        if any(b > a for a, b in pairwise(self.torque_ratio)) or self.torque_ratio[-1] < 1.0:
            raise KeyedValueError('torque_ratio', 'must fall with the speed ratio to >= 1')
        if self.lockup_off_speed_kmh >= self.lockup_on_speed_kmh:
            raise KeyedValueError('lockup_off_speed_kmh', 'must be below lockup_on_speed_kmh')
        return self


class BrakeHardwareParams(ConfigModel):
    """Caliper and disc geometry and the friction coefficients of pads and road."""

    front_piston_diameter_m: Positive
    rear_piston_diameter_m: Positive
    front_effective_radius_m: Positive
    rear_effective_radius_m: Positive
    pad_friction_coefficient: Fraction
    road_friction_coefficient: Positive

    @property
    def torque_per_pressure_nm_per_pa(self) -> float:
        """Total brake torque of the four wheels per line pressure (two pads per caliper)."""
        front = math.pi / 4.0 * self.front_piston_diameter_m ** 2 * self.front_effective_radius_m
        rear = math.pi / 4.0 * self.rear_piston_diameter_m ** 2 * self.rear_effective_radius_m
        return 2.0 * 2.0 * self.pad_friction_coefficient * (front + rear)


class CanMessageParams(ConfigModel):
    """Who sends a DBC message and how often, where the DBC itself does not say."""

    sender: Literal['POWERTRAIN', 'BRAKE', 'SENSOR']
    """The simdat ECU that sends it."""
    cycle_time_ms: Positive
    checksum: Literal['none', 'toyota'] = 'none'


class CanParams(ConfigModel):
    """The CAN database the vehicle's ECUs speak."""

    dbc: Literal['simdat_vehicle.dbc', 'toyota_new_mc_pt.dbc']
    """A DBC file in simdat_vehicle/dbc/."""
    messages: dict[str, CanMessageParams] = {}
    """Per-message sender, cycle time and checksum (real-car DBCs carry none of them)."""
    ecu_timing: str | None = Field(None, min_length=1, max_length=4096)
    """ECU timing file (``ecu_timing:`` document, path relative to the preset file) the ECUs
    transmit by; default the packaged config/ecu_timing.yaml. ``simdat identify
    --preset-out`` writes the one it fitted beside the preset."""


class VehicleParams(ConfigModel):
    """A vehicle preset: body, engine, gearbox, launch device, brakes and CAN database."""

    name: str = Field(min_length=1)
    body: BodyParams
    engine: EngineParams
    transmission: TransmissionParams
    launch: LaunchParams | None = None
    torque_converter: TorqueConverterParams | None = None
    brake: BrakeHardwareParams
    can: CanParams = CanParams(dbc='simdat_vehicle.dbc')

    @model_validator(mode='after')
    def _one_launch_device(self) -> VehicleParams:
        if (self.launch is None) == (self.torque_converter is None):
            raise KeyedValueError('launch', 'give exactly one of launch and torque_converter')
        return self


def load_vehicle_params(path: Path | str = DEFAULT_VEHICLE_PATH) -> VehicleParams:
    """Read and validate a preset; a bad value raises ParameterError naming file and key."""
    return load_config(VehicleParams, path, error=ParameterError)


DEFAULT_PRESET = 'golf7_1.4tsi_dsg'


def load_preset(name: str = DEFAULT_PRESET) -> VehicleParams:
    """The vehicle preset called ``name`` (a scenario's ``vehicle:``), validated."""
    return load_vehicle_params(preset_path(name))


def preset_ecu_timing(name: str, vehicle: VehicleParams | None = None) -> EcuTimingParams:
    """The ECU timing of the preset called ``name`` (its ``can.ecu_timing`` file, relative to
    the preset file), the packaged parameters when it names none. Raises ParameterError."""
    from simdat_vehicle.can.ecu_timing import default_ecu_timing, load_ecu_timing

    vehicle = vehicle or load_preset(name)
    if vehicle.can.ecu_timing is None:
        return default_ecu_timing()
    return load_ecu_timing(preset_path(name).parent / vehicle.can.ecu_timing)


def preset_path(name: str) -> Path:
    """The file of the preset called ``name`` (see PRESETS), or ``name`` itself when it is the
    path of a preset YAML (``.yaml``/``.yml``)."""
    if name not in PRESETS and name.lower().endswith(('.yaml', '.yml')):
        return Path(name)
    try:
        return PRESETS[name]
    except KeyError as err:
        raise ParameterError(f'vehicle: unknown preset {name!r} (known: '
                             f'{", ".join(sorted(PRESETS))})') from err
