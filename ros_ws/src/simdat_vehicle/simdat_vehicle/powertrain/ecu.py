"""The powertrain ECU core: the backward-facing powertrain model behind ENGINE_DATA and
TRANSMISSION (paper section IV-A)."""

from __future__ import annotations

import math

from simdat_vehicle.can.database import VehicleNetwork
from simdat_vehicle.can.transmitter import CyclicTransmitter
from simdat_vehicle.ecu_states import PowertrainState
from simdat_vehicle.powertrain import model as powertrain
from simdat_vehicle.protocol.step import StepRequest, StepResult
from simdat_vehicle.scenario.config import ScenarioConfig
from simdat_vehicle.vehicle_params import DEFAULT_PRESET, load_preset, preset_ecu_timing

RADPS_TO_RPM = 60.0 / (2.0 * math.pi)
BRAKE_STATUS_ID = 0xC0
TOYOTA_BRAKE_MODULE_ID = 0x224
TOYOTA_GEAR_D = 0.0
"""GEAR_PACKET.GEAR value of the selector in D (opendbc VAL_ table: 0 "D")."""
# Above this deceleration on BRAKE_STATUS the engine is in overrun (no drive torque demanded).
BRAKE_ACTIVE_MPS2 = 0.1


class PowertrainEcu:
    """Powertrain ECU core: the backward-facing model driven by the world, ENGINE_DATA and
    TRANSMISSION out."""
    name = 'powertrain'
    # Acceptance filter of the ECU's CAN controller: the frames it reads.
    rx_ids: frozenset[int] | None = frozenset({BRAKE_STATUS_ID, TOYOTA_BRAKE_MODULE_ID})

    def __init__(self, scenario: ScenarioConfig | None = None,
                 network: VehicleNetwork | None = None,
                 params: powertrain.PowertrainParams | None = None) -> None:
        # The world arrives with every request; the scenario names the vehicle preset.
        preset = scenario.vehicle if scenario is not None else DEFAULT_PRESET
        vehicle = load_preset(preset)
        self._network = network or VehicleNetwork.for_vehicle(vehicle.can)
        self._tx = CyclicTransmitter(self._network, 'POWERTRAIN', self.name,
                                     preset_ecu_timing(preset, vehicle))
        self._params = params or powertrain.make_params(vehicle)
        self._state: powertrain.PowertrainModelState | None = None
        self._brake_active = False

    def reset(self, seed: int) -> None:
        """Start a run: the model is deterministic; the seed drives the ECU's transmit timing."""
        self._tx.reset(seed)
        self._state = None
        self._brake_active = False

    def step(self, request: StepRequest) -> StepResult[PowertrainState]:
        """One tick: brake state from the bus (tick k-1), the model at the world's speed, frames
        out."""
        world = request.world
        if self._state is None:  # start in the gear that suits the scenario's initial speed
            self._state = powertrain.initial_state(self._params, world.ego_speed_mps)
        for frame in request.rx_frames:  # the brake state reaches the engine over the bus
            if not self._network.knows(frame.arbitration_id) or not self._network.e2e_valid(
                    frame.arbitration_id, frame.data):
                continue
            if frame.arbitration_id == BRAKE_STATUS_ID:
                decel = self._network.decode(frame.arbitration_id, frame.data)['BrakeDecel']
                self._brake_active = decel > BRAKE_ACTIVE_MPS2
            elif frame.arbitration_id == TOYOTA_BRAKE_MODULE_ID:
                pressed = self._network.decode(frame.arbitration_id, frame.data)
                self._brake_active = pressed.get('BRAKE_PRESSED', 0.0) > 0.5
        inputs = powertrain.PowertrainInputs(world.ego_speed_mps, world.ego_accel_mps2,
                                             world.road_grade_rad, self._brake_active,
                                             request.tick)
        self._state, out = powertrain.step(self._params, self._state, inputs,
                                           request.tick_period_ns * 1e-9)
        signals = {
            'ENGINE_DATA': {'EngineSpeed': out.engine_speed_radps * RADPS_TO_RPM,
                            'EngineTorque': out.engine_torque_nm,
                            'ThrottlePosition': 100.0 * out.throttle,
                            'EngineTorqueLimited': float(out.demand_saturated)},
            'TRANSMISSION': {'GearActual': out.gear, 'GearTarget': out.target_gear,
                             'ShiftInProgress': float(out.shift_in_progress),
                             'ConverterSlip': out.converter_slip},
            # The same quantities under the Toyota DBC's names (toyota_new_mc_pt); the
            # network encodes only the messages this ECU sends on the vehicle's bus.
            'ENGINE_RPM': {'RPM': out.engine_speed_radps * RADPS_TO_RPM, 'ENGINE_RUNNING': 1.0},
            'GAS_PEDAL': {'GAS_PEDAL': 100.0 * out.throttle, 'ETQREAL': out.engine_torque_nm,
                          'GAS_RELEASED': float(out.throttle <= 0.0)},
            'GEAR_PACKET': {'GEAR': TOYOTA_GEAR_D, 'DRIVE_ENGAGED': 1.0},
        }
        return StepResult(self._tx.frames(request.tick, request.tick_period_ns, signals), out)
