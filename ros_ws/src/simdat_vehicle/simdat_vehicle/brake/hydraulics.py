"""Hydraulic brake: deceleration request -> line pressure -> brake torque -> deceleration.

The chain enforces the irreducible actuation latency of paper IV-A.3:

1. dead time: ECU, booster/pump actuation and pipe transport before pressure moves;
2. master cylinder: the booster builds pressure toward the commanded value (first order, rate
   limited by the booster);
3. valve and pipe: orifice flow Q = C_q sign(dp) sqrt(|dp|) from master to wheel cylinders;
4. fluid compliance: dV/dp of a nonlinear pressure-volume curve,
   V(p) = V_takeup (1 - exp(-p / p_takeup)) + C_lin p  (pad clearance, then hose and caliper
   stiffness), so dp/dt = Q / (dV/dp): slow while the pads close, fast once they touch;
5. the wheel-pressure gradient never exceeds max_pressure_gradient_pa_ps (valve limit).

Published figures this is calibrated against:
- pressure build-up time ~0.36 s for passenger cars: Bosch, Automotive Brake Systems (1995),
  with the response-time frame of Council Directive 71/320/EEC (EEC 71/320);
- hydraulic application time < 0.1 s and build-up time 0.5..1.0 s for a driver-applied system:
  R. Limpert, Brake Design and Safety, 3rd ed., SAE 2011 (the dead time here stays below the
  former, the full-step rise inside the Bosch figure).
Integration: fixed 1 ms sub-steps inside the tick, explicit Euler, deterministic.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from simdat_vehicle.vehicle_params import VehicleParams


@dataclass(frozen=True, slots=True)
class BrakeParams:
    """Hydraulic brake parameters (SI units; sources next to the fields)."""
    dead_time_s: float = 0.060
    """Request-to-first-pressure latency; < 0.1 s hydraulic application time (Limpert)."""
    booster_time_constant_s: float = 0.060
    booster_max_gradient_pa_ps: float = 60.0e6
    max_line_pressure_pa: float = 16.0e6
    orifice_coefficient_m3ps_per_sqrt_pa: float = 1.3e-8
    takeup_volume_m3: float = 1.5e-6
    """Fluid that closes the pad clearances of all four calipers [m^3] (~1.5 cm^3)."""
    takeup_pressure_pa: float = 0.4e6
    linear_compliance_m3_per_pa: float = 1.6e-13
    """Hose expansion + caliper deflection above take-up (1.6 cm^3 per 10 MPa, four wheels)."""
    max_pressure_gradient_pa_ps: float = 30.0e6
    """Valve flow limit on the wheel-pressure gradient [Pa/s] (300 bar/s)."""
    torque_per_pressure_nm_per_pa: float = 6.0e-4
    mass_kg: float = 1345.0
    tyre_rolling_radius_m: float = 0.308
    road_friction_coefficient: float = 1.0
    gravity_mps2: float = 9.80665
    substep_s: float = 0.001

    @property
    def decel_per_pressure_mps2_per_pa(self) -> float:
        """Vehicle deceleration per unit line pressure [m/s^2 per Pa]."""
        return self.torque_per_pressure_nm_per_pa / (self.tyre_rolling_radius_m * self.mass_kg)

    @property
    def dead_time_substeps(self) -> int:
        """The dead time as a whole number of integration sub-steps."""
        return int(round(self.dead_time_s / self.substep_s))


@dataclass(frozen=True, slots=True)
class BrakeModelState:
    """State of the brake model between ticks: dead-time delay line and the two pressures [Pa]."""
    delay_line: tuple[float, ...]
    """Requested master pressure [Pa] of the last dead_time_substeps sub-steps, oldest first."""
    master_pressure_pa: float
    line_pressure_pa: float


@dataclass(frozen=True, slots=True)
class BrakeOutputs:
    """What the brake model reports each tick: request and deceleration [m/s^2], pressure [Pa],
    torque [N m]."""
    decel_request_mps2: float
    line_pressure_pa: float
    brake_torque_nm: float
    decel_mps2: float


def params_for_vehicle(vehicle: VehicleParams, **overrides: float) -> BrakeParams:
    """Brake params with mass, tyre, caliper geometry and road friction of ``vehicle``."""
    values: dict[str, float] = dict(
        torque_per_pressure_nm_per_pa=vehicle.brake.torque_per_pressure_nm_per_pa,
        mass_kg=vehicle.body.mass_kg,
        tyre_rolling_radius_m=vehicle.body.tyre_rolling_radius_m,
        road_friction_coefficient=vehicle.brake.road_friction_coefficient,
        gravity_mps2=vehicle.body.gravity_mps2,
    )
    values.update(overrides)
    return BrakeParams(**values)


def initial_state(params: BrakeParams) -> BrakeModelState:
    """Released brakes: an empty delay line and zero pressure."""
    return BrakeModelState(
        delay_line=(0.0,) * params.dead_time_substeps, master_pressure_pa=0.0,
        line_pressure_pa=0.0)


def compliance_m3_per_pa(params: BrakeParams, pressure_pa: float) -> float:
    """dV/dp of the pressure-volume curve."""
    return params.takeup_volume_m3 / params.takeup_pressure_pa * math.exp(
        -max(pressure_pa, 0.0) / params.takeup_pressure_pa) + params.linear_compliance_m3_per_pa


def commanded_pressure_pa(params: BrakeParams, decel_request_mps2: float) -> float:
    """Master pressure [Pa] that would give decel_request_mps2, capped at the maximum; 0 for none
    or NaN."""
    if not decel_request_mps2 > 0.0:  # also catches NaN
        return 0.0
    return min(decel_request_mps2 / params.decel_per_pressure_mps2_per_pa,
               params.max_line_pressure_pa)


def _at_rest(p_master: float, p_wheel: float, targets: tuple[float, ...]) -> bool:
    """Both pressures +0.0 and every target zero: a sub-step then computes +0.0 for both
    (0.0 + +-0.0 is +0.0, max(+0.0, 0.0) is +0.0), so the sub-steps can be skipped."""
    return (p_master == 0.0 and p_wheel == 0.0 and math.copysign(1.0, p_master) > 0.0
            and math.copysign(1.0, p_wheel) > 0.0 and not any(targets))


def step(
    params: BrakeParams,
    state: BrakeModelState,
    decel_request_mps2: float,
    dt_s: float,
) -> tuple[BrakeModelState, BrakeOutputs]:
    """Advance the hydraulics by dt_s seconds in fixed sub-steps (dead time, booster, orifice
    flow)."""
    h = params.substep_s
    count = max(int(round(dt_s / h)), 1)
    command = commanded_pressure_pa(params, decel_request_mps2)
    line = state.delay_line + (command,) * count
    delayed, line = line[:count], line[count:]
    booster_alpha = 1.0 - math.exp(-h / params.booster_time_constant_s)
    booster_limit = params.booster_max_gradient_pa_ps * h
    gradient_limit = params.max_pressure_gradient_pa_ps * h
    c_q = params.orifice_coefficient_m3ps_per_sqrt_pa
    p_master = state.master_pressure_pa
    p_wheel = state.line_pressure_pa
    if _at_rest(p_master, p_wheel, delayed):
        delayed = ()   # released and nothing commanded: every sub-step keeps +0.0, +0.0
    # compliance_m3_per_pa inlined, the same operations in the same order.
    takeup_ratio = params.takeup_volume_m3 / params.takeup_pressure_pa
    takeup_pa = params.takeup_pressure_pa
    linear = params.linear_compliance_m3_per_pa
    exp, sqrt, copysign = math.exp, math.sqrt, math.copysign
    for target in delayed:
        dp_master = booster_alpha * (target - p_master)
        p_master += max(-booster_limit, min(booster_limit, dp_master))
        dp = p_master - p_wheel
        flow = c_q * copysign(sqrt(abs(dp)), dp)
        compliance = takeup_ratio * exp(-max(p_wheel, 0.0) / takeup_pa) + linear
        dp_wheel = flow / compliance * h
        # The valve limit, and no overshoot of the master pressure within one sub-step.
        dp_wheel = max(-gradient_limit, min(gradient_limit, dp_wheel))
        if abs(dp_wheel) > abs(dp):
            dp_wheel = dp
        p_wheel = max(p_wheel + dp_wheel, 0.0)
    torque = p_wheel * params.torque_per_pressure_nm_per_pa
    decel = min(torque / (params.tyre_rolling_radius_m * params.mass_kg),
                params.road_friction_coefficient * params.gravity_mps2)
    outputs = BrakeOutputs(
        decel_request_mps2=decel_request_mps2, line_pressure_pa=p_wheel,
        brake_torque_nm=torque, decel_mps2=decel)
    return BrakeModelState(line, p_master, p_wheel), outputs
