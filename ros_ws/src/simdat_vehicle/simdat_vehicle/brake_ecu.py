"""The brake ECU core: AEB request in, hydraulic state and wheel speeds out."""

from __future__ import annotations

from simdat_vehicle.can_database import VehicleNetwork
from simdat_vehicle.ecu_states import BrakeState
from simdat_vehicle.ecu_transmitter import CyclicTransmitter
from simdat_vehicle.scenario import ScenarioConfig
from simdat_vehicle.step import StepRequest, StepResult

MPS_TO_KMH = 3.6
AEB_COMMAND_ID = 0xA0


class BrakeEcu:
    name = 'brake'

    _TIME_CONSTANT_S = 0.12
    _PA_PER_MPS2 = 1.0e6

    def __init__(self, scenario: ScenarioConfig | None = None,
                 network: VehicleNetwork | None = None) -> None:
        del scenario  # the weather and the world arrive with every request
        self._network = network or VehicleNetwork.load()
        self._tx = CyclicTransmitter(self._network, 'BRAKE', self.name)
        self._request_mps2 = 0.0
        self._pressure_pa = 0.0
        self._rejected = 0

    def reset(self, seed: int) -> None:
        del seed
        self._tx.reset()
        self._request_mps2 = 0.0
        self._pressure_pa = 0.0
        self._rejected = 0

    def step(self, request: StepRequest) -> StepResult[BrakeState]:
        for frame in request.rx_frames:
            if frame.arbitration_id != AEB_COMMAND_ID:
                continue
            if not self._network.e2e_valid(frame.arbitration_id, frame.data):
                self._rejected += 1
                continue
            self._request_mps2 = self._network.decode(frame.arbitration_id,
                                                      frame.data)['AEB_DecelRequest']
        dt_s = request.tick_period_ns * 1e-9
        target_pa = self._request_mps2 * self._PA_PER_MPS2
        self._pressure_pa += (target_pa - self._pressure_pa) * min(1.0, dt_s / self._TIME_CONSTANT_S)
        decel = self._pressure_pa / self._PA_PER_MPS2
        state = BrakeState(tick=request.tick, decel_request_mps2=self._request_mps2,
                           line_pressure_pa=self._pressure_pa, brake_torque_nm=decel * 1300 * 0.316,
                           decel_mps2=decel, rejected_requests=self._rejected)
        speed_kmh = request.world.ego_speed_mps * MPS_TO_KMH
        signals = {
            'BRAKE_STATUS': {'BrakeLinePressure': self._pressure_pa, 'BrakeDecel': decel,
                             'BrakeDecelRequest': self._request_mps2},
            'WHEEL_SPEEDS': {f'WheelSpeed{w}': speed_kmh for w in ('FL', 'FR', 'RL', 'RR')},
            'VEHICLE_SPEED': {'VehicleSpeed': speed_kmh},
        }
        return StepResult(self._tx.frames(request.tick, request.tick_period_ns, signals), state)
