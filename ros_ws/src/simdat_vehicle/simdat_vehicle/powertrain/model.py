"""Backward-facing powertrain: engine speed, torque, throttle and fuel from the trajectory.

Causality is inverted (paper IV-A): the scenario dictates speed and acceleration, and the model
derives what the engine must be doing to produce them.

    wheel speed    w_w = v / r
    engine speed   w_e = w_w i_gear i_final            (clutch locked)
                   w_e -> launch speed or idle, slip    (clutch slipping / open at low speed)
    wheel torque   from road_load (aero, rolling, grade, inertia incl. wheels)
    engine torque  T_e = T_w / (i eta) + J_e dw_e/dt, shaped by the shift transient
    throttle       inverse of the engine map at w_e; infeasible demand saturates and is flagged

Launch device, one of two (vehicle preset):
- a dry clutch (the Golf's DQ200). Below the launch speed it slips: the engine runs at launch
  speed (rising with clutch torque) under traction, or idles with the clutch open when
  coasting or braking to a stop; the slip 1 - w_kinematic / w_e is reported as converter_slip.
- a torque converter with lock-up clutch (the RAV4's U760E). Open, the engine runs at the
  pump speed that passes the turbine torque (torque_converter.solve), at least idle, and
  delivers the pump torque T_t / TR; the slip is 1 - SR. Locked (speed and gear above the
  lock-up line, with hysteresis; with lockup_release_off_pedal not while off the
  accelerator or braking), the engine is coupled, slip 0. Lock-up engages as a
  controlled slip (the apply pressure rises over lockup_engagement_s): the slip speed
  w_e - w_kinematic left when it closes falls linearly to 0 over that time, so the engine
  speed changes by (slip speed) / lockup_engagement_s, not all in one tick. Opening, the
  engine settles on the converter's point with slip_time_constant_s (first order).

Gear choice, one of two (transmission section): by cost (eq. 2) or by a shift schedule of
speed/pedal lines; either passes through the shift governor (transmission.govern).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from simdat_vehicle.ecu_states import PowertrainState
from simdat_vehicle.powertrain import engine_map as em
from simdat_vehicle.powertrain import torque_converter
from simdat_vehicle.powertrain import transmission as tx
from simdat_vehicle.powertrain.road_load import required_wheel_torque_nm
from simdat_vehicle.vehicle_params import DEFAULT_VEHICLE_PATH, VehicleParams, load_vehicle_params


@dataclass(frozen=True, slots=True)
class PowertrainParams:
    """Powertrain parameters: the vehicle and its tabulated engine map."""
    vehicle: VehicleParams
    engine_map: em.EngineMap


@dataclass(frozen=True, slots=True)
class PowertrainInputs:
    """Per-tick inputs: speed [m/s], acceleration [m/s^2], road grade [rad], brake pedal."""
    speed_mps: float
    accel_mps2: float
    grade_rad: float = 0.0
    brake_active: bool = False
    tick: int = 0
    """The tick these inputs belong to (stamps the outputs)."""


@dataclass(frozen=True, slots=True)
class PowertrainModelState:
    """State of the powertrain between ticks: gearbox state and the engine-speed integrator
    [rad/s]."""
    transmission: tx.TransmissionState
    base_engine_speed_radps: float
    """Engine speed without the shuffle oscillation (the integrator's state)."""
    lockup_engaged: bool = False
    """The converter's lock-up clutch is closed (converter presets only)."""
    lockup_engagement_left_s: float = 0.0
    """Time left until the closing lock-up clutch stops slipping [s]; 0 once coupled."""
    lockup_slip_bound_radps: float = 0.0
    """Largest slip speed w_e - w_turbine the closing lock-up clutch still allows, signed
    [rad/s]; 0 once coupled."""
    throttle_closed: bool = False
    """The last tick's throttle was closed (what a TCM reads from the idle contacts)."""


def make_params(vehicle: VehicleParams) -> PowertrainParams:
    """Powertrain parameters for vehicle (builds its engine map)."""
    return PowertrainParams(vehicle=vehicle, engine_map=em.build_engine_map(vehicle.engine))


def default_params() -> PowertrainParams:
    """Powertrain parameters of the packaged default vehicle."""
    return make_params(load_vehicle_params(DEFAULT_VEHICLE_PATH))


def _launch_gear_speed_radps(params: PowertrainParams) -> float:
    """Wheel speed below which the car launches in first gear with a slipping clutch.

    A converter car has no such rule (its schedule's lines bring it down to first), so 0.
    """
    launch = params.vehicle.launch
    if launch is None:
        return 0.0
    return launch.launch_speed_radps / params.vehicle.transmission.overall_ratio(1)


def initial_state(params: PowertrainParams, speed_mps: float = 0.0) -> PowertrainModelState:
    """At rest (engine idling in first) or, for speed_mps > 0, cruising in the chosen gear."""
    body = params.vehicle.body
    trans = params.vehicle.transmission
    state = tx.initial_transmission_state(trans)
    wheel_speed = speed_mps / body.tyre_rolling_radius_m
    engine_speed = params.vehicle.engine.idle_speed_radps
    if wheel_speed > _launch_gear_speed_radps(params) and speed_mps > 0.0:
        torque = required_wheel_torque_nm(body, speed_mps, 0.0, 0.0)
        if trans.shift_schedule is not None:
            gear = tx.scheduled_gear(trans, params.engine_map, speed_mps, wheel_speed, torque,
                                     0.0, 1)[0]
        else:
            gear = tx.select_gear(trans, params.engine_map, wheel_speed, torque, 1, math.inf)
        state = tx.TransmissionState(
            gear=gear, target_gear=gear, shift_from_gear=gear, shift_elapsed_s=-1.0,
            time_since_shift_s=math.inf, shock_elapsed_s=math.inf, shock_torque_amplitude_nm=0.0)
        engine_speed = max(wheel_speed * trans.overall_ratio(gear), engine_speed)
    return PowertrainModelState(transmission=state, base_engine_speed_radps=engine_speed)


def _cost_gear(params: PowertrainParams, tstate: tx.TransmissionState, wheel_speed: float,
               traction_torque: float, accel_mps2: float) -> tuple[int, bool]:
    """(proposed gear, forced) by eq. 2, with the governor's coasting rules."""
    vehicle = params.vehicle
    body, trans, emap = vehicle.body, vehicle.transmission, params.engine_map
    cost = trans.cost_selection
    assert cost is not None
    costs = tx.gear_costs(trans, emap, wheel_speed, traction_torque, tstate.gear,
                          tstate.time_since_shift_s)
    forced = costs[tstate.gear - 1] == math.inf
    if forced and traction_torque <= 0.0 and accel_mps2 < 0.0:
        # Coasting down through the lugging limit: skip to the gear that will still be
        # above it after the horizon, but never predict below second gear's limit.
        predicted = wheel_speed + (accel_mps2 / body.tyre_rolling_radius_m
                                   * cost.coast_downshift_horizon_s)
        floor = trans.min_engine_speed_radps / trans.overall_ratio(min(2, trans.gear_count))
        costs = tx.gear_costs(trans, emap, wheel_speed, traction_torque, tstate.gear,
                              tstate.time_since_shift_s, max(predicted, floor))
    elif not forced and accel_mps2 < 0.0:
        # No upshift while the car slows down: the next stop or lugging limit would undo it.
        costs = tuple(c if g <= tstate.gear else math.inf for g, c in enumerate(costs, 1))
    proposed = tx.select_gear(trans, emap, wheel_speed, traction_torque, tstate.gear,
                              tstate.time_since_shift_s, costs)
    return proposed, forced


def pedal_estimate(params: PowertrainParams, state: PowertrainModelState,
                   traction_torque: float, brake_active: bool) -> float:
    """Throttle opening (0..1) the schedule reads, for the demand in the current gear.

    A backward model has no driver's pedal; the throttle the engine map needs for the
    demand at the present engine speed stands in for it (Toyota's shift lines are stated
    against throttle valve opening). 0 when braking or coasting.
    """
    if brake_active or traction_torque <= 0.0:
        return 0.0
    trans, emap = params.vehicle.transmission, params.engine_map
    demand = tx.engine_torque_in_gear_nm(trans, state.transmission.gear, traction_torque)
    tc = params.vehicle.torque_converter
    if tc is not None and not state.lockup_engaged:
        demand /= tc.torque_ratio[0]  # at most the stall multiplication helps
    speed = max(state.base_engine_speed_radps, emap.idle_speed_radps)
    return em.throttle_for_torque(emap, speed, demand).throttle


def _next_lockup(params: PowertrainParams, state: PowertrainModelState, speed_mps: float,
                 gear: int, pedal_off: bool) -> bool:
    tc = params.vehicle.torque_converter
    if tc is None or gear < tc.lockup_min_gear or (pedal_off and tc.lockup_release_off_pedal):
        return False
    if state.lockup_engaged:
        return speed_mps >= tc.lockup_off_speed_kmh / 3.6
    return speed_mps >= tc.lockup_on_speed_kmh / 3.6


def _engaging_speed_radps(engagement_s: float, state: PowertrainModelState,
                          kinematic_speed: float, dt_s: float) -> tuple[float, float, float]:
    """(engine speed [rad/s], engagement time left [s], slip bound [rad/s]), lock-up closed.

    Closing (the tick it is commanded), the slip speed w_e - w_kinematic sets a bound (with
    its sign) that then falls linearly to 0 over ``engagement_s`` (the apply pressure's ramp).
    Each tick the slip speed decays at that same rate, (bound) / (time left), towards 0 and
    never exceeds the bound, so the clutch couples after at most ``engagement_s`` and the
    engine speed moves by at most the turbine's own change plus bound * dt / engagement_s per
    tick, also when a shift moves the turbine meanwhile. The clutch only drags the engine
    towards the turbine: once a shift carries the turbine past the engine (the slip speed
    changes sign), it is coupled. Coupled: w_e = w_kinematic.
    """
    if state.lockup_engaged:
        left, bound = state.lockup_engagement_left_s, state.lockup_slip_bound_radps
    else:
        left = engagement_s
        bound = state.base_engine_speed_radps - kinematic_speed
    slip_speed = state.base_engine_speed_radps - kinematic_speed
    if left <= 0.0 or slip_speed * bound <= 0.0:
        return kinematic_speed, 0.0, 0.0
    left_next = left - dt_s if left - dt_s > 1e-9 else 0.0  # no sliver tick from rounding
    bound_next = bound * left_next / left
    size = min(max(abs(slip_speed) - abs(bound - bound_next), 0.0), abs(bound_next))
    return kinematic_speed + math.copysign(size, slip_speed), left_next, bound_next


def step(
    params: PowertrainParams,
    state: PowertrainModelState,
    inputs: PowertrainInputs,
    dt_s: float,
) -> tuple[PowertrainModelState, PowertrainState]:
    """Advance the powertrain by one tick of ``dt_s`` [s] along the dictated trajectory."""
    vehicle = params.vehicle
    body, trans, launch = vehicle.body, vehicle.transmission, vehicle.launch
    engine = vehicle.engine
    emap = params.engine_map
    speed_mps = max(inputs.speed_mps, 0.0)
    wheel_speed = speed_mps / body.tyre_rolling_radius_m
    wheel_torque = required_wheel_torque_nm(body, speed_mps, inputs.accel_mps2, inputs.grade_rad)
    # Under braking the driver is off the throttle: the engine only overruns.
    traction_torque = min(wheel_torque, 0.0) if inputs.brake_active else wheel_torque

    # Gear choice through the shift governor; first gear for launching a clutch car.
    tstate = state.transmission
    if wheel_speed <= _launch_gear_speed_radps(params):
        proposed, forced = 1, True
    elif trans.shift_schedule is not None:
        pedal = pedal_estimate(params, state, traction_torque, inputs.brake_active)
        proposed, forced = tx.scheduled_gear(trans, emap, speed_mps, wheel_speed,
                                             traction_torque, pedal, tstate.gear)
    else:
        proposed, forced = _cost_gear(params, tstate, wheel_speed, traction_torque,
                                      inputs.accel_mps2)
    desired, candidate, candidate_elapsed = tx.govern(trans, tstate, proposed, forced, dt_s)
    torque_step = (tx.engine_torque_in_gear_nm(trans, desired, traction_torque)
                   - tx.engine_torque_in_gear_nm(trans, tstate.gear, traction_torque))
    kick_down = forced and desired < tstate.gear and traction_torque > 0.0
    tstate = tx.advance(trans, tstate, desired, torque_step, dt_s, candidate, candidate_elapsed,
                        kick_down)
    torque_factor, blend = tx.shift_profile(trans, tstate)
    from_gear = tstate.shift_from_gear if tstate.shift_in_progress else tstate.gear
    to_gear = tstate.target_gear if tstate.shift_in_progress else tstate.gear
    ratio = trans.overall_ratio(from_gear) + blend * (
        trans.overall_ratio(to_gear) - trans.overall_ratio(from_gear))
    if traction_torque >= 0.0:
        clutch_torque = traction_torque / (ratio * trans.efficiency)
    else:
        clutch_torque = traction_torque * trans.efficiency / ratio
    kinematic_speed = wheel_speed * ratio
    previous = state.base_engine_speed_radps
    # Off the accelerator as the TCM sees it: the stop light switch, or the throttle's idle
    # contacts closed at the last tick (the throttle this tick follows from the engine speed).
    lockup = _next_lockup(params, state, speed_mps, tstate.gear,
                          inputs.brake_active or state.throttle_closed)
    engagement_left = slip_bound = 0.0

    tc = vehicle.torque_converter
    if tc is not None:
        # Torque converter: clutch_torque is the turbine torque.
        if lockup:
            target, pump_torque, slip = kinematic_speed, clutch_torque, 0.0
        elif clutch_torque > 0.0:
            point = torque_converter.solve(tc, kinematic_speed, clutch_torque)
            if point.pump_speed_radps < engine.idle_speed_radps:
                point = torque_converter.at_pump_speed(tc, kinematic_speed,
                                                       engine.idle_speed_radps)
            target, pump_torque = point.pump_speed_radps, point.pump_torque_nm
            slip = 1.0 - point.speed_ratio
        else:
            # Coasting, lock-up open: the wheels drag the engine, a little slower than the
            # turbine, never below idle; the converter passes the overrun torque 1:1.
            target = max(kinematic_speed * tc.coast_speed_ratio, engine.idle_speed_radps)
            pump_torque = clutch_torque if target > engine.idle_speed_radps else 0.0
            slip = 1.0 - kinematic_speed / target if target > 0.0 else 0.0
        if lockup:
            engine_speed, engagement_left, slip_bound = _engaging_speed_radps(
                tc.lockup_engagement_s, state, kinematic_speed, dt_s)
            slip = 1.0 - min(kinematic_speed / engine_speed, 1.0) if engine_speed > 0.0 else 0.0
        else:
            alpha = 1.0 - math.exp(-dt_s / tc.slip_time_constant_s)
            engine_speed = previous + alpha * (target - previous)
            if engine_speed > 0.0:
                slip = 1.0 - min(kinematic_speed / engine_speed, 1.0)
        clutch_torque = pump_torque
    else:
        assert launch is not None
        # Launch device: slip below the launch speed (pulling away in first) or below idle
        # (any gear: the clutch opens rather than stall the engine).
        if clutch_torque > 0.0 and tstate.gear == 1 and not tstate.shift_in_progress:
            slip_target = (launch.launch_speed_radps
                           + launch.launch_speed_gain_radps_per_nm * clutch_torque)
        else:
            slip_target = engine.idle_speed_radps
        alpha = 1.0 - math.exp(-dt_s / launch.slip_time_constant_s)
        slipping_speed = previous + alpha * (slip_target - previous)
        if kinematic_speed >= min(slip_target, slipping_speed):
            engine_speed = kinematic_speed
            slip = 0.0
        else:
            engine_speed = slipping_speed
            slip = 1.0 - kinematic_speed / engine_speed
            if clutch_torque <= 0.0:
                clutch_torque = 0.0  # open clutch: the engine idles, decoupled from the wheels
    engine_accel = (engine_speed - previous) / dt_s

    demand = clutch_torque * torque_factor + engine.inertia_kgm2 * engine_accel
    shock_torque, shock_speed = tx.shuffle_oscillation(trans, tstate, engine.inertia_kgm2)
    speed_out = max(engine_speed + shock_speed, 0.0)
    # While shifting, the synchronising clutch, not the engine, absorbs the inertia torque of
    # the speed change, so that part of the demand cannot saturate the engine.
    flagged_demand = clutch_torque * torque_factor if tstate.shift_in_progress else demand
    base = em.throttle_for_torque(emap, speed_out, flagged_demand)
    if inputs.brake_active or clutch_torque <= 0.0 and flagged_demand <= 0.0:
        # Overrun or idle: closed throttle is what the engine does, not a saturated demand.
        saturated = base.saturated and flagged_demand > 0.0
    else:
        saturated = base.saturated
    solution = em.throttle_for_torque(emap, speed_out, demand + shock_torque)
    if inputs.brake_active:
        solution = em.ThrottleSolution(0.0, em.closed_throttle_torque_nm(emap, speed_out), False)
    fuel = em.fuel_rate_kgps(emap, speed_out, solution.throttle)
    outputs = PowertrainState(
        tick=inputs.tick,
        engine_speed_radps=speed_out,
        engine_torque_nm=solution.torque_nm,
        wheel_speed_radps=wheel_speed,
        throttle=solution.throttle,
        converter_slip=slip,
        fuel_rate_kgps=fuel,
        gear=tstate.gear,
        target_gear=tstate.target_gear,
        shift_in_progress=tstate.shift_in_progress,
        demand_saturated=saturated,
    )
    return PowertrainModelState(transmission=tstate, base_engine_speed_radps=engine_speed,
                                lockup_engaged=lockup,
                                lockup_engagement_left_s=engagement_left,
                                lockup_slip_bound_radps=slip_bound,
                                throttle_closed=solution.throttle <= 0.0), outputs
