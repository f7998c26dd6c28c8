"""Engine performance map: full-load curve, torque(speed, throttle) table, its inversion, fuel.

The table is generated once from a small mean-value model so that it stays physically
consistent (monotonic in throttle, equal to the published full-load curve at wide-open
throttle, engine braking at closed throttle):

    T(w, a) = phi(a, w) * (T_full(w) + T_fric(w)) - T_fric(w) - T_pump(w, phi)

phi is the relative air charge, a progressive function of throttle a (throttle-plate flow:
steep at small openings, saturating earlier at low engine speed). T_fric follows the fmep
correlation of Heywood (eq. 13.15), T_pump the manifold depression at part load. Fuel is
indicated work over (indicated efficiency x LHV), cut on overrun above the re-entry speed.
Lookups are bilinear on a uniform grid, in pure Python: a scalar call costs a few us.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

from simdat_vehicle.vehicle_params import EngineParams

_RPM_PER_RADPS = 60.0 / (2.0 * math.pi)
# Manifold depression at closed throttle relative to ambient [Pa]: pumping mep of ~0.9 bar.
_CLOSED_THROTTLE_PMEP_PA = 0.9e5
_PROGRESSION_REF_SPEED_RADPS = 2000.0 / _RPM_PER_RADPS


@dataclass(frozen=True, slots=True)
class EngineMap:
    """Engine torque and fuel maps on a speed x throttle grid [rad/s, N m, kg/s]."""
    speed_min_radps: float
    speed_step_radps: float
    speed_count: int
    throttle_count: int
    torque_nm: tuple[tuple[float, ...], ...]
    """torque_nm[i][j] at speed i, throttle j / (throttle_count - 1)."""
    fuel_kgps: tuple[tuple[float, ...], ...]
    idle_fuel_kgps: tuple[float, ...]
    """Fuel that keeps the engine turning unloaded (floor below the fuel-cut speed)."""
    full_load_speed_radps: tuple[float, ...]
    full_load_torque_nm: tuple[float, ...]
    idle_speed_radps: float
    max_speed_radps: float
    fuel_cut_min_speed_radps: float


@dataclass(frozen=True, slots=True)
class ThrottleSolution:
    """The throttle that meets a torque demand, the torque delivered [N m] and whether it
    saturated."""
    throttle: float
    torque_nm: float
    """Torque the engine actually delivers (the demand, saturated to the map)."""
    saturated: bool
    """The demand was outside [closed-throttle torque, full-load torque]."""


def friction_torque_nm(engine: EngineParams, speed_radps: float) -> float:
    """Friction torque [N m] at speed_radps from the FMEP polynomial (bar, in krpm)."""
    kilo_rpm = speed_radps * _RPM_PER_RADPS / 1000.0
    c0, c1, c2 = engine.fmep_coefficients_bar
    fmep_pa = 1e5 * (c0 + c1 * kilo_rpm + c2 * kilo_rpm * kilo_rpm)
    return fmep_pa * engine.displacement_m3 / (4.0 * math.pi)


def air_charge(engine: EngineParams, speed_radps: float, throttle: float) -> float:
    """Relative cylinder charge phi in 0..1 for a throttle position in 0..1."""
    exponent = engine.throttle_progression * math.sqrt(
        _PROGRESSION_REF_SPEED_RADPS / max(speed_radps, engine.idle_speed_radps))
    return 1.0 - (1.0 - min(max(throttle, 0.0), 1.0)) ** exponent


def _interp(xs: tuple[float, ...], ys: tuple[float, ...], x: float) -> float:
    if x <= xs[0]:
        return ys[0]
    if x >= xs[-1]:
        return ys[-1]
    i = bisect.bisect_right(xs, x) - 1
    f = (x - xs[i]) / (xs[i + 1] - xs[i])
    return ys[i] + f * (ys[i + 1] - ys[i])


def build_engine_map(
    engine: EngineParams, speed_count: int = 64, throttle_count: int = 21
) -> EngineMap:
    """Tabulate the engine's torque and fuel maps from its full-load curve and friction model."""
    speed_min = engine.idle_speed_radps
    step = (engine.max_speed_radps - speed_min) / (speed_count - 1)
    pump_full_nm = _CLOSED_THROTTLE_PMEP_PA * engine.displacement_m3 / (4.0 * math.pi)
    torque_rows = []
    fuel_rows = []
    idle_fuel = []
    for i in range(speed_count):
        speed = speed_min + i * step
        t_full = _interp(engine.full_load_speed_radps, engine.full_load_torque_nm, speed)
        t_fric = friction_torque_nm(engine, speed)
        t_ind_full = t_full + t_fric
        fuel_per_ind_nm = speed / (
            engine.indicated_efficiency * engine.fuel_lower_heating_value_jpkg)
        torque_row = []
        fuel_row = []
        for j in range(throttle_count):
            phi = air_charge(engine, speed, j / (throttle_count - 1))
            torque_row.append(phi * t_ind_full - t_fric - pump_full_nm * (1.0 - phi))
            fuel_row.append(phi * t_ind_full * fuel_per_ind_nm)
        torque_rows.append(tuple(torque_row))
        fuel_rows.append(tuple(fuel_row))
        # Self-sustaining charge: the phi at which brake torque is zero.
        phi_idle = (t_fric + pump_full_nm) / (t_ind_full + pump_full_nm)
        idle_fuel.append(phi_idle * t_ind_full * fuel_per_ind_nm)
    return EngineMap(
        speed_min_radps=speed_min,
        speed_step_radps=step,
        speed_count=speed_count,
        throttle_count=throttle_count,
        torque_nm=tuple(torque_rows),
        fuel_kgps=tuple(fuel_rows),
        idle_fuel_kgps=tuple(idle_fuel),
        full_load_speed_radps=engine.full_load_speed_radps,
        full_load_torque_nm=engine.full_load_torque_nm,
        idle_speed_radps=engine.idle_speed_radps,
        max_speed_radps=engine.max_speed_radps,
        fuel_cut_min_speed_radps=engine.fuel_cut_min_speed_radps,
    )


def _speed_cell(emap: EngineMap, speed_radps: float) -> tuple[int, float]:
    x = (speed_radps - emap.speed_min_radps) / emap.speed_step_radps
    if x <= 0.0:
        return 0, 0.0
    if x >= emap.speed_count - 1:
        return emap.speed_count - 2, 1.0
    i = int(x)
    return i, x - i


def _row(table: tuple[tuple[float, ...], ...], i: int, f: float) -> list[float]:
    lo, hi = table[i], table[i + 1]
    return [a + f * (b - a) for a, b in zip(lo, hi, strict=True)]


def _bilinear(emap: EngineMap, table: tuple[tuple[float, ...], ...], speed_radps: float,
              throttle: float) -> float:
    i, f = _speed_cell(emap, speed_radps)
    return _bilinear_in_cell(emap, table, i, f, throttle)


def _bilinear_in_cell(emap: EngineMap, table: tuple[tuple[float, ...], ...], i: int, f: float,
                      throttle: float) -> float:
    y = min(max(throttle, 0.0), 1.0) * (emap.throttle_count - 1)
    j = min(int(y), emap.throttle_count - 2)
    g = y - j
    lo, hi = table[i], table[i + 1]
    a = lo[j] + g * (lo[j + 1] - lo[j])
    b = hi[j] + g * (hi[j + 1] - hi[j])
    return a + f * (b - a)


def full_load_torque_nm(emap: EngineMap, speed_radps: float) -> float:
    """Wide-open-throttle torque from the table (equal to the published curve at the nodes)."""
    i, f = _speed_cell(emap, speed_radps)
    return _full_load_in_cell(emap, i, f)


def _full_load_in_cell(emap: EngineMap, i: int, f: float) -> float:
    return emap.torque_nm[i][-1] + f * (emap.torque_nm[i + 1][-1] - emap.torque_nm[i][-1])


def closed_throttle_torque_nm(emap: EngineMap, speed_radps: float) -> float:
    """Engine-braking torque at closed throttle (negative)."""
    i, f = _speed_cell(emap, speed_radps)
    return emap.torque_nm[i][0] + f * (emap.torque_nm[i + 1][0] - emap.torque_nm[i][0])


def torque_nm(emap: EngineMap, speed_radps: float, throttle: float) -> float:
    """Brake torque [N m] at speed_radps and throttle (0-1), bilinear in the map."""
    return _bilinear(emap, emap.torque_nm, speed_radps, throttle)


def throttle_for_torque(emap: EngineMap, speed_radps: float, demand_nm: float) -> ThrottleSolution:
    """Invert the map at one speed: the throttle that yields ``demand_nm``.

    The map is strictly increasing in throttle, so the inversion is a search in the
    speed-interpolated row. A demand outside the row is saturated and flagged.
    """
    i, f = _speed_cell(emap, speed_radps)
    return _throttle_in_cell(emap, i, f, demand_nm)


def _throttle_in_cell(emap: EngineMap, i: int, f: float, demand_nm: float) -> ThrottleSolution:
    lo, hi = emap.torque_nm[i], emap.torque_nm[i + 1]
    # The entries of _row(emap.torque_nm, i, f), computed only where the search looks.
    top = lo[-1] + f * (hi[-1] - lo[-1])
    if demand_nm >= top:
        return ThrottleSolution(1.0, top, demand_nm > top)
    bottom = lo[0] + f * (hi[0] - lo[0])
    if demand_nm <= bottom:
        return ThrottleSolution(0.0, bottom, demand_nm < bottom)
    first, last = 0, len(lo)   # bisect.bisect_right over the row
    while first < last:
        mid = (first + last) // 2
        if demand_nm < lo[mid] + f * (hi[mid] - lo[mid]):
            last = mid
        else:
            first = mid + 1
    j = first - 1
    row_j = lo[j] + f * (hi[j] - lo[j])
    g = (demand_nm - row_j) / (lo[j + 1] + f * (hi[j + 1] - lo[j + 1]) - row_j)
    return ThrottleSolution((j + g) / (emap.throttle_count - 1), demand_nm, False)


def fuel_rate_kgps(emap: EngineMap, speed_radps: float, throttle: float) -> float:
    """Fuel mass flow; zero on overrun (closed throttle above the re-entry speed)."""
    if speed_radps <= 0.0:
        return 0.0
    if throttle <= 0.0 and speed_radps >= emap.fuel_cut_min_speed_radps:
        return 0.0
    i, f = _speed_cell(emap, speed_radps)
    return _fuel_in_cell(emap, i, f, speed_radps, throttle)


def _fuel_in_cell(emap: EngineMap, i: int, f: float, speed_radps: float,
                  throttle: float) -> float:
    """fuel_rate_kgps past its two zero cases, in the speed cell (i, f) of speed_radps."""
    fuel = _bilinear_in_cell(emap, emap.fuel_kgps, i, f, throttle)
    if speed_radps < emap.fuel_cut_min_speed_radps:
        idle = emap.idle_fuel_kgps[i] + f * (emap.idle_fuel_kgps[i + 1] - emap.idle_fuel_kgps[i])
        fuel = max(fuel, idle)
    return fuel


def reserve_operating_point(emap: EngineMap, speed_radps: float, demand_nm: float,
                            reserve_fraction: float) -> tuple[float, float | None]:
    """(full-load torque [N m], fuel rate [kg/s] at the throttle that meets ``demand_nm``) at
    one speed, or (full-load torque, None) when the demand exceeds ``reserve_fraction`` of the
    full load: what the gear choice reads per gear, with one speed-cell lookup. The values
    are full_load_torque_nm's, throttle_for_torque's and fuel_rate_kgps' at that speed.
    """
    i, f = _speed_cell(emap, speed_radps)
    available = _full_load_in_cell(emap, i, f)
    if demand_nm > reserve_fraction * available:
        return available, None
    throttle = _throttle_in_cell(emap, i, f, demand_nm).throttle
    if speed_radps <= 0.0 or (throttle <= 0.0 and speed_radps >= emap.fuel_cut_min_speed_radps):
        return available, 0.0
    return available, _fuel_in_cell(emap, i, f, speed_radps, throttle)


def bsfc_gpkwh(emap: EngineMap, speed_radps: float, demand_nm: float) -> float:
    """Brake-specific fuel consumption [g/kWh] at a feasible operating point (inf if P <= 0)."""
    solution = throttle_for_torque(emap, speed_radps, demand_nm)
    power_w = solution.torque_nm * speed_radps
    if power_w <= 0.0:
        return math.inf
    return fuel_rate_kgps(emap, speed_radps, solution.throttle) / power_w * 3.6e9
