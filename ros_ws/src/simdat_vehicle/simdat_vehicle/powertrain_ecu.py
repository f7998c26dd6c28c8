"""The powertrain ECU core: backward-facing engine and gear state, ENGINE_DATA/TRANSMISSION."""

from __future__ import annotations

import math

from simdat_vehicle.can_database import VehicleNetwork
from simdat_vehicle.ecu_states import PowertrainState
from simdat_vehicle.ecu_transmitter import CyclicTransmitter
from simdat_vehicle.scenario import ScenarioConfig
from simdat_vehicle.step import StepRequest, StepResult

RADPS_TO_RPM = 60.0 / (2.0 * math.pi)


class PowertrainEcu:
    name = 'powertrain'

    # Skeleton figures (VW Golf VII 1.4 TSI class); the full model replaces them.
    _GEAR_RATIOS = (3.77, 2.09, 1.32, 0.98, 0.98 * 0.78, 0.64)
    _FINAL_DRIVE = 3.65
    _TYRE_RADIUS_M = 0.316
    _IDLE_RADPS = 800.0 / RADPS_TO_RPM

    def __init__(self, scenario: ScenarioConfig | None = None,
                 network: VehicleNetwork | None = None) -> None:
        del scenario  # the weather and the world arrive with every request
        self._tx = CyclicTransmitter(network or VehicleNetwork.load(), 'POWERTRAIN', self.name)
        self._gear = 1

    def reset(self, seed: int) -> None:
        del seed  # the skeleton model has no randomness
        self._tx.reset()
        self._gear = 1

    def step(self, request: StepRequest) -> StepResult[PowertrainState]:
        world = request.world
        wheel_radps = world.ego_speed_mps / self._TYRE_RADIUS_M
        ratio = self._GEAR_RATIOS[self._gear - 1] * self._FINAL_DRIVE
        if wheel_radps * ratio * RADPS_TO_RPM > 2500.0 and self._gear < len(self._GEAR_RATIOS):
            self._gear += 1
        elif wheel_radps * ratio * RADPS_TO_RPM < 1200.0 and self._gear > 1:
            self._gear -= 1
        ratio = self._GEAR_RATIOS[self._gear - 1] * self._FINAL_DRIVE
        engine_radps = max(self._IDLE_RADPS, wheel_radps * ratio)
        force_n = 1300.0 * world.ego_accel_mps2 + 0.5 * 1.2 * 0.65 * world.ego_speed_mps ** 2
        torque_nm = max(-50.0, force_n * self._TYRE_RADIUS_M / ratio)
        state = PowertrainState(
            tick=request.tick, engine_speed_radps=engine_radps, engine_torque_nm=torque_nm,
            wheel_speed_radps=wheel_radps, throttle=min(1.0, max(0.0, torque_nm / 250.0)),
            converter_slip=0.0, fuel_rate_kgps=0.0, gear=self._gear, target_gear=self._gear,
            shift_in_progress=False, demand_saturated=torque_nm > 250.0)
        signals = {
            'ENGINE_DATA': {'EngineSpeed': engine_radps * RADPS_TO_RPM,
                            'EngineTorque': torque_nm, 'ThrottlePosition': 100 * state.throttle,
                            'EngineTorqueLimited': float(state.demand_saturated)},
            'TRANSMISSION': {'GearActual': self._gear, 'GearTarget': self._gear},
        }
        return StepResult(self._tx.frames(request.tick, request.tick_period_ns, signals), state)
