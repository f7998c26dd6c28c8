"""Gear selection (by cost or by shift schedule) and the shift transient of the gearbox.

Gear choice (paper eq. 2):  g* = argmin_g  w1 P_eff(g) + w2 P_smooth(g)

- P_eff(g): fuel rate in gear g for the current wheel torque demand, relative to the best
  feasible gear (0 for the most economical gear; 0.1 means 10 % more fuel). A gear is feasible
  when its engine speed lies within [lugging limit, max speed] and the demand fits a torque
  reserve below full load; this is where the BSFC map enters.
- P_smooth(g): shift_cost per gear step plus recent_shift_cost exp(-t_since_shift / tau) for
  any change, so quick re-shifts (hunting) are dear.

Shift schedule (planetary automatics, transmission.shift_schedule): up- and downshift lines of
vehicle speed against accelerator pedal, as Toyota's service data state them for the U760E;
the gap between a pair of lines is the hysteresis. See scheduled_gear.

Shift governor (what keeps the cost minimiser from hunting on a real speed trace such as the
WLTC, whose acceleration changes sign every few seconds): an unforced change is commanded
only once the same better gear has won for shift_dwell_s without a break, and never back to
the gear just left within reversal_lockout_s. An upshift must leave the engine
upshift_speed_margin above the lugging limit (up/down hysteresis), and a coasting downshift
forced by the lugging limit goes straight to a gear that will not lug again within
coast_downshift_horizon_s at the present deceleration (skipping gears, as automatics do).
While the car decelerates no unforced upshift is made (the powertrain model applies these
two). A forced change (the current gear over-revs, lugs, or cannot deliver the demand within
its torque reserve: a kick-down) goes at once.

Shift transient (gear g0 -> g1 over shift_duration_s): a torque phase (first 40 %) in which the
clutch handover removes up to torque_interruption_depth of the torque, then an inertia phase
in which the engine speed is synchronised to the new gear while the torque recovers. At the
end the driveline's first torsional (shuffle) mode rings: a damped sinusoid in torque and in
engine speed, excited in proportion to the engine-torque step the shift causes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from simdat_vehicle.powertrain import engine_map as em
from simdat_vehicle.vehicle_params import TransmissionParams

TORQUE_PHASE_FRACTION = 0.4
# The engine speed is synchronised by this fraction of the shift; the rest restores torque.
INERTIA_PHASE_END = 0.85


@dataclass(frozen=True, slots=True)
class TransmissionState:
    """Gear, running shift, shuffle clock and shift-governor memory of the gearbox."""

    gear: int
    """Gear whose clutch carries the torque (the old gear until the handover completes)."""
    target_gear: int
    shift_from_gear: int
    shift_elapsed_s: float
    """Time into the running shift; negative when no shift is in progress."""
    time_since_shift_s: float
    shock_elapsed_s: float
    """Time since the last shift completed (the shuffle oscillation's clock)."""
    shock_torque_amplitude_nm: float
    shift_count: int = 0
    previous_gear: int = 0
    """Gear left by the last shift (0 before the first shift)."""
    candidate_gear: int = 0
    """Better gear the governor is timing (0 when none)."""
    candidate_elapsed_s: float = 0.0
    """How long candidate_gear has won without a break."""
    kick_down: bool = False
    """The running or last shift was a forced downshift (demand beyond the reserve)."""

    @property
    def shift_in_progress(self) -> bool:
        """True while a shift is running."""
        return self.shift_elapsed_s >= 0.0


def initial_transmission_state(params: TransmissionParams) -> TransmissionState:
    """At rest in first gear, no shift ever made."""
    return TransmissionState(
        gear=1, target_gear=1, shift_from_gear=1, shift_elapsed_s=-1.0,
        time_since_shift_s=math.inf, shock_elapsed_s=math.inf, shock_torque_amplitude_nm=0.0)


def engine_torque_in_gear_nm(
    params: TransmissionParams, gear: int, wheel_torque_nm: float
) -> float:
    """Engine torque that delivers ``wheel_torque_nm`` in ``gear`` (losses on the driving side)."""
    ratio = params.overall_ratio(gear)
    if wheel_torque_nm >= 0.0:
        return wheel_torque_nm / (ratio * params.efficiency)
    return wheel_torque_nm * params.efficiency / ratio


def gear_costs(
    params: TransmissionParams,
    emap: em.EngineMap,
    wheel_speed_radps: float,
    wheel_torque_nm: float,
    current_gear: int,
    time_since_shift_s: float,
    lugging_wheel_speed_radps: float | None = None,
) -> tuple[float, ...]:
    """w1 P_eff + w2 P_smooth for every gear (index 0 = gear 1); inf where infeasible.

    A gear above ``current_gear`` must clear the lugging limit by upshift_speed_margin (the
    up/down hysteresis). ``lugging_wheel_speed_radps`` [rad/s], when given, is the wheel speed
    at which gears >= 2 must still clear the lugging limit (the predictive coast downshift).
    """
    cost = params.cost_selection
    if cost is None:
        raise ValueError('gear_costs needs transmission.cost_selection')
    fuel: list[float] = []
    best_effort_gear = 1
    best_effort_margin = -math.inf
    lug_wheel_speed = (wheel_speed_radps if lugging_wheel_speed_radps is None
                       else min(wheel_speed_radps, lugging_wheel_speed_radps))
    # Per-call constants read once (properties and model fields; the same values).
    min_speed, upshift_margin = params.min_engine_speed_radps, cost.upshift_speed_margin_radps
    max_speed, idle_speed = emap.max_speed_radps, emap.idle_speed_radps
    efficiency, reserve = params.efficiency, params.torque_reserve_fraction
    for gear in range(1, params.gear_count + 1):
        ratio = params.overall_ratio(gear)
        speed = wheel_speed_radps * ratio
        floor = min_speed + (upshift_margin if gear > current_gear else 0.0)
        if speed > max_speed or (gear > 1 and lug_wheel_speed * ratio < floor):
            fuel.append(math.inf)
            continue
        engine_speed = max(speed, idle_speed)
        # engine_torque_in_gear_nm, inlined
        demand = (wheel_torque_nm / (ratio * efficiency) if wheel_torque_nm >= 0.0
                  else wheel_torque_nm * efficiency / ratio)
        available, rate = em.reserve_operating_point(emap, engine_speed, demand, reserve)
        if rate is None:
            margin = available * ratio - wheel_torque_nm
            if margin > best_effort_margin:
                best_effort_gear, best_effort_margin = gear, margin
            fuel.append(math.inf)
            continue
        fuel.append(rate)
    finite = [f for f in fuel if f != math.inf]
    if not finite:
        # Nothing meets the reserve: the gear with the most wheel torque is the only choice.
        fuel = [0.0 if g == best_effort_gear else math.inf
                for g in range(1, params.gear_count + 1)]
        finite = [0.0]
    fuel_min = min(finite)
    scale = max(fuel_min, emap.idle_fuel_kgps[0])
    recent = cost.recent_shift_cost * math.exp(
        -time_since_shift_s / cost.recent_shift_time_constant_s)
    costs = []
    for index, rate in enumerate(fuel):
        gear = index + 1
        if rate == math.inf:
            costs.append(math.inf)
            continue
        p_eff = (rate - fuel_min) / scale
        p_smooth = 0.0 if gear == current_gear else (
            cost.shift_cost * abs(gear - current_gear) + recent)
        costs.append(cost.efficiency_weight * p_eff + cost.smoothness_weight * p_smooth)
    return tuple(costs)


def gear_feasible(
    params: TransmissionParams, emap: em.EngineMap, wheel_speed_radps: float,
    wheel_torque_nm: float, gear: int,
) -> bool:
    """The engine speed in ``gear`` lies within the limits and the demand fits the reserve."""
    speed = wheel_speed_radps * params.overall_ratio(gear)
    if speed > emap.max_speed_radps or (gear > 1 and speed < params.min_engine_speed_radps):
        return False
    demand = engine_torque_in_gear_nm(params, gear, wheel_torque_nm)
    available = em.full_load_torque_nm(emap, max(speed, emap.idle_speed_radps))
    return demand <= params.torque_reserve_fraction * available


def scheduled_gear(
    params: TransmissionParams,
    emap: em.EngineMap,
    speed_mps: float,
    wheel_speed_radps: float,
    wheel_torque_nm: float,
    pedal: float,
    current_gear: int,
) -> tuple[int, bool]:
    """(gear, forced) from the shift schedule's speed/pedal lines, from ``current_gear``.

    Above the upshift line of the current gear the box moves up, below its downshift line
    down, one line at a time until neither is crossed (the gap between the two lines is the
    hysteresis). A downshift with the pedal beyond kick_down_pedal, or any change away from an
    infeasible gear (over-rev, lugging, demand beyond the reserve), is forced.
    """
    schedule = params.shift_schedule
    if schedule is None:
        raise ValueError('scheduled_gear needs transmission.shift_schedule')
    gear = current_gear
    while gear < params.gear_count and speed_mps > schedule.line_mps(
            schedule.upshift_speed_kmh[gear - 1], pedal):
        gear += 1
    if gear == current_gear:
        while gear > 1 and speed_mps < schedule.line_mps(
                schedule.downshift_speed_kmh[gear - 2], pedal):
            gear -= 1
    # Engine limits override the lines: never over-rev, and never lug when a lower gear is fine.
    while gear > 1 and (
            wheel_speed_radps * params.overall_ratio(gear) < params.min_engine_speed_radps):
        gear -= 1
    while gear < params.gear_count and (
            wheel_speed_radps * params.overall_ratio(gear) > emap.max_speed_radps):
        gear += 1
    current_ok = gear_feasible(params, emap, wheel_speed_radps, wheel_torque_nm, current_gear)
    forced = (not current_ok) or (gear < current_gear and pedal >= schedule.kick_down_pedal)
    if not current_ok and gear >= current_gear and wheel_torque_nm > 0.0:
        # The demand does not fit the current gear: kick down to the highest gear it fits.
        for lower in range(current_gear - 1, 0, -1):
            if gear_feasible(params, emap, wheel_speed_radps, wheel_torque_nm, lower):
                return lower, True
    return gear, forced


def govern(
    params: TransmissionParams,
    state: TransmissionState,
    proposed_gear: int,
    forced: bool,
    dt_s: float,
) -> tuple[int, int, float]:
    """(gear to command, candidate gear, candidate time [s]) for the cost winner ``proposed_gear``.

    ``forced`` means the current gear is infeasible, so the change goes at once.
    """
    current = state.gear
    if state.shift_in_progress or proposed_gear == current:
        return current, 0, 0.0
    if forced:
        return proposed_gear, 0, 0.0
    if (proposed_gear == state.previous_gear
            and state.time_since_shift_s < params.reversal_lockout_s):
        return current, 0, 0.0
    elapsed = state.candidate_elapsed_s + dt_s if proposed_gear == state.candidate_gear else dt_s
    if elapsed >= params.shift_dwell_s:
        return proposed_gear, 0, 0.0
    return current, proposed_gear, elapsed


def select_gear(
    params: TransmissionParams,
    emap: em.EngineMap,
    wheel_speed_radps: float,
    wheel_torque_nm: float,
    current_gear: int,
    time_since_shift_s: float,
    costs: tuple[float, ...] | None = None,
) -> int:
    """Eq. 2; ties go to the current gear, then to the lower gear.

    ``costs`` are those gear_costs gives for the same arguments, when already computed.
    """
    if costs is None:
        costs = gear_costs(params, emap, wheel_speed_radps, wheel_torque_nm, current_gear,
                           time_since_shift_s)
    best = current_gear
    for index, cost in enumerate(costs):
        if cost < costs[best - 1]:
            best = index + 1
    return best


def advance(
    params: TransmissionParams,
    state: TransmissionState,
    desired_gear: int,
    torque_step_nm: float,
    dt_s: float,
    candidate_gear: int = 0,
    candidate_elapsed_s: float = 0.0,
    kick_down: bool = False,
) -> TransmissionState:
    """Move the shift state machine by one tick.

    ``torque_step_nm`` is the engine-torque change the shift to ``desired_gear`` implies; it
    sets the shuffle amplitude when the shift completes. The candidate fields are the
    governor's (see govern); ``kick_down`` marks a shift that starts now as forced down.
    """
    # The constructor with every field rather than dataclasses.replace (4x its cost, per tick).
    time_since = state.time_since_shift_s + dt_s
    shock_elapsed = state.shock_elapsed_s + dt_s
    if state.shift_in_progress:
        elapsed = state.shift_elapsed_s + dt_s
        if elapsed >= params.shift_duration_s:
            return TransmissionState(
                state.target_gear, state.target_gear, state.shift_from_gear, -1.0, 0.0, 0.0,
                state.shock_torque_amplitude_nm, state.shift_count + 1, state.previous_gear,
                state.candidate_gear, state.candidate_elapsed_s, state.kick_down)
        return TransmissionState(
            state.gear, state.target_gear, state.shift_from_gear, elapsed, time_since,
            shock_elapsed, state.shock_torque_amplitude_nm, state.shift_count,
            state.previous_gear, state.candidate_gear, state.candidate_elapsed_s,
            state.kick_down)
    if desired_gear != state.gear:
        return TransmissionState(
            state.gear, desired_gear, state.gear, 0.0, time_since, shock_elapsed,
            params.shock_amplitude_fraction * abs(torque_step_nm), state.shift_count,
            state.gear, 0, 0.0, kick_down)
    return TransmissionState(
        state.gear, state.target_gear, state.shift_from_gear, state.shift_elapsed_s,
        time_since, shock_elapsed, state.shock_torque_amplitude_nm, state.shift_count,
        state.previous_gear, candidate_gear, candidate_elapsed_s, state.kick_down)


def shift_profile(params: TransmissionParams, state: TransmissionState) -> tuple[float, float]:
    """(torque factor, speed blend 0 = old gear .. 1 = new gear) of the running shift."""
    if not state.shift_in_progress:
        return 1.0, 1.0
    x = state.shift_elapsed_s / params.shift_duration_s
    depth = params.torque_interruption_depth
    if x < TORQUE_PHASE_FRACTION:
        return 1.0 - depth * x / TORQUE_PHASE_FRACTION, 0.0
    y = min((x - TORQUE_PHASE_FRACTION) / (INERTIA_PHASE_END - TORQUE_PHASE_FRACTION), 1.0)
    return 1.0 - depth * (1.0 - x) / (1.0 - TORQUE_PHASE_FRACTION), y


def shuffle_oscillation(
    params: TransmissionParams, state: TransmissionState, engine_inertia_kgm2: float
) -> tuple[float, float]:
    """(torque [Nm], engine speed [rad/s]) of the decaying shuffle mode after a shift."""
    t = state.shock_elapsed_s
    if state.shift_in_progress or not math.isfinite(t) or state.shock_torque_amplitude_nm == 0.0:
        return 0.0, 0.0
    zeta = params.shock_damping_ratio
    omega_n = 2.0 * math.pi * params.shock_frequency_hz
    envelope = math.exp(-zeta * omega_n * t)
    if envelope < 1e-4:
        return 0.0, 0.0
    omega_d = omega_n * math.sqrt(1.0 - zeta * zeta)
    amplitude = state.shock_torque_amplitude_nm
    torque = amplitude * envelope * math.sin(omega_d * t)
    # Engine side of the twisting shaft swings against the torque, amplitude torque / (J omega);
    # both start at zero so the shift leaves no step in either signal.
    speed = -amplitude / (engine_inertia_kgm2 * omega_n) * envelope * math.sin(omega_d * t)
    return torque, speed
