"""The brake ECU core: authenticated AEB requests in, hydraulics (the actuation gap, paper
section IV-A3) and wheel speeds out."""

from __future__ import annotations

from simdat_vehicle.brake import hydraulics as brake_hydraulics
from simdat_vehicle.can.database import VehicleNetwork
from simdat_vehicle.can.secoc import SecOcVerifier
from simdat_vehicle.can.transmitter import CyclicTransmitter
from simdat_vehicle.ecu_states import BrakeState
from simdat_vehicle.protocol.step import StepRequest, StepResult
from simdat_vehicle.scenario.config import ScenarioConfig
from simdat_vehicle.vehicle_params import DEFAULT_PRESET, load_preset, preset_ecu_timing

MPS_TO_KMH = 3.6
AEB_COMMAND_ID = 0xA0
# Toyota BRAKE_MODULE: BRAKE_PRESSED above this deceleration [m/s^2], and BRAKE_PRESSURE in
# units of 0.1 bar (opendbc only says "seems prop to pedal force"; the scale is ours).
BRAKE_PRESSED_MPS2 = 0.1
TOYOTA_BRAKE_PRESSURE_PER_PA = 1e-4


class BrakeEcu:
    """Brake ECU core: SecOC-verified AEB requests in, hydraulic line pressure and BRAKE_STATUS
    out."""
    name = 'brake'
    # Acceptance filter of the ECU's CAN controller: the frames it reads.
    rx_ids: frozenset[int] | None = frozenset({AEB_COMMAND_ID})

    def __init__(self, scenario: ScenarioConfig | None = None,
                 network: VehicleNetwork | None = None,
                 params: brake_hydraulics.BrakeParams | None = None) -> None:
        preset = scenario.vehicle if scenario is not None else DEFAULT_PRESET
        vehicle = load_preset(preset)
        self._network = network or VehicleNetwork.for_vehicle(vehicle.can)
        self._tx = CyclicTransmitter(self._network, 'BRAKE', self.name,
                                     preset_ecu_timing(preset, vehicle))
        self._params = params or brake_hydraulics.params_for_vehicle(vehicle)
        self._state = brake_hydraulics.initial_state(self._params)
        self._verifier = SecOcVerifier(0)
        self._request_mps2 = 0.0
        self._rejected = 0

    def reset(self, seed: int) -> None:
        """Start a run: empty queues, zero pressure, a SecOC verifier keyed to the run seed."""
        self._tx.reset(seed)
        self._state = brake_hydraulics.initial_state(self._params)
        self._verifier = SecOcVerifier(seed)
        self._request_mps2 = 0.0
        self._rejected = 0

    def _accept(self, data: bytes, tick: int) -> bool:
        """E2E first (cheap, catches corruption), then SecOC (forgery and replay)."""
        if not self._network.e2e_valid(AEB_COMMAND_ID, data):
            return False
        return self._network.verify_secoc(AEB_COMMAND_ID, data, self._verifier, tick).ok

    def step(self, request: StepRequest) -> StepResult[BrakeState]:
        """One tick: verify the AEB_COMMAND frames of tick k-1, step the hydraulics, send
        BRAKE_STATUS."""
        for frame in request.rx_frames:
            if frame.arbitration_id != AEB_COMMAND_ID:
                continue
            if self._accept(frame.data, request.tick):
                self._request_mps2 = self._network.decode(
                    AEB_COMMAND_ID, frame.data)['AEB_DecelRequest']
            else:
                self._rejected += 1
        self._state, out = brake_hydraulics.step(self._params, self._state, self._request_mps2,
                                                 request.tick_period_ns * 1e-9)
        state = BrakeState(tick=request.tick, decel_request_mps2=out.decel_request_mps2,
                           line_pressure_pa=out.line_pressure_pa,
                           brake_torque_nm=out.brake_torque_nm, decel_mps2=out.decel_mps2,
                           rejected_requests=self._rejected)
        speed_kmh = request.world.ego_speed_mps * MPS_TO_KMH
        signals = {
            'BRAKE_STATUS': {'BrakeLinePressure': out.line_pressure_pa,
                             'BrakeDecel': out.decel_mps2,
                             'BrakeDecelRequest': out.decel_request_mps2},
            'WHEEL_SPEEDS': {f'WheelSpeed{w}': speed_kmh for w in ('FL', 'FR', 'RL', 'RR')},
            'VEHICLE_SPEED': {'VehicleSpeed': speed_kmh},
        }
        # The same quantities under the Toyota DBC's names (toyota_new_mc_pt); the network
        # encodes only the messages this ECU sends on the vehicle's bus.
        signals['WHEEL_SPEEDS'].update(
            {f'WHEEL_SPEED_{w}': speed_kmh for w in ('FL', 'FR', 'RL', 'RR')})
        signals['SPEED'] = {'SPEED': speed_kmh}
        signals['BRAKE_MODULE'] = {
            'BRAKE_PRESSED': float(out.decel_mps2 > BRAKE_PRESSED_MPS2),
            'BRAKE_PRESSURE': out.line_pressure_pa * TOYOTA_BRAKE_PRESSURE_PER_PA}
        return StepResult(self._tx.frames(request.tick, request.tick_period_ns, signals), state)
