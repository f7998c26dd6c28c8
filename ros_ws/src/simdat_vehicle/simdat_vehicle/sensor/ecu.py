"""The sensor ECU core: 77 GHz radar and LiDAR under rain and fog, and the AEB function.

The AEB function reads the radar objects from the bus (RADAR_OBJECT frames delivered during the
previous tick), as an ADAS function behind a radar on the vehicle CAN does: one tick of
transport latency, and a ghost object injected on the bus reaches it like a real one.
"""

from __future__ import annotations

import numpy as np

from simdat_vehicle.can.database import VehicleNetwork
from simdat_vehicle.can.secoc import SecOcSender
from simdat_vehicle.can.transmitter import CyclicTransmitter
from simdat_vehicle.ecu_states import RadarTarget, SensorState
from simdat_vehicle.protocol.step import StepRequest, StepResult, component_rng
from simdat_vehicle.scenario.config import ScenarioConfig
from simdat_vehicle.sensor import aeb, lidar, radar
from simdat_vehicle.vehicle_params import DEFAULT_PRESET, load_preset, preset_ecu_timing

RADAR_OBJECT_ID = 0x200


class SensorEcu:
    """Sensor ECU core: radar, LiDAR and AEB on the world snapshot; RADAR_OBJECT and AEB_COMMAND
    out."""
    name = 'sensor'
    # Acceptance filter of the ECU's CAN controller: the frames it reads.
    rx_ids: frozenset[int] | None = frozenset({RADAR_OBJECT_ID})

    def __init__(self, scenario: ScenarioConfig | None = None,
                 network: VehicleNetwork | None = None) -> None:
        # The weather arrives with the world snapshot of every tick; the scenario only names
        # the vehicle, whose DBC says which sensor messages exist (none on the Toyota bus).
        preset = scenario.vehicle if scenario is not None else DEFAULT_PRESET
        vehicle = load_preset(preset)
        self._network = network or VehicleNetwork.for_vehicle(vehicle.can)
        self._tx = CyclicTransmitter(self._network, 'SENSOR', self.name,
                                     preset_ecu_timing(preset, vehicle))
        self._radar_params = radar.RadarParams()
        self._lidar_params = lidar.LidarParams()
        self._aeb_params = aeb.AebParams()
        self.reset(0)

    def reset(self, seed: int) -> None:
        """Start a run: radar, LiDAR and transmit-timing streams and SecOC from the run seed."""
        self._tx.reset(seed)
        # Separate streams: changing the LiDAR draws never shifts the radar's.
        self._radar_rng: np.random.Generator = component_rng(seed, 'sensor.radar')
        self._lidar_rng: np.random.Generator = component_rng(seed, 'sensor.lidar')
        self._radar_state = radar.initial_state(self._radar_params)
        self._aeb_state = aeb.initial_state(self._aeb_params)
        self._secoc = SecOcSender(seed)

    def step(self, request: StepRequest) -> StepResult[SensorState]:
        """One tick: perceive the world, decide AEB, send the radar object and the SecOC-protected
        AEB command."""
        world = request.world
        self._radar_state, detections, detection_range_m, clutter_db = radar.step(
            self._radar_params, self._radar_state, radar.truth_from_world(world),
            world.rain_mm_h, self._radar_rng)
        lidar_out = lidar.step(self._lidar_params, world.rain_mm_h, world.fog_visibility_m,
                               self._lidar_rng)
        self._aeb_state, aeb_out = aeb.step(self._aeb_params, self._aeb_state,
                                            self._bus_objects(request), world.ego_speed_mps)
        state = SensorState(
            tick=request.tick, radar_targets=detections,
            radar_detection_range_m=detection_range_m, radar_clutter_db=clutter_db,
            lidar_return_count=lidar_out.return_count, lidar_max_range_m=lidar_out.max_range_m,
            ttc_s=aeb_out.ttc_s, aeb_decel_request_mps2=aeb_out.decel_request_mps2)
        nearest = aeb.in_path_target(self._aeb_params, detections)
        signals = {
            'AEB_COMMAND': {'AEB_DecelRequest': aeb_out.decel_request_mps2,
                            'AEB_Active': float(aeb_out.decel_request_mps2 > 0.0)},
            'RADAR_OBJECT': {
                'ObjRange': nearest.range_m if nearest else 0.0,
                'ObjRangeRate': nearest.range_rate_mps if nearest else 0.0,
                'ObjAzimuth': nearest.azimuth_rad if nearest else 0.0,
                'ObjValid': float(nearest is not None),
                'ObjSnr': nearest.snr_db if nearest else -20.0},
            'SENSOR_STATUS': {'RadarDetectionRange': detection_range_m,
                              'RadarClutterLevel': max(0.0, clutter_db),
                              'LidarReturnCount': lidar_out.return_count,
                              'LidarMaxRange': lidar_out.max_range_m},
        }
        frames = self._tx.frames(request.tick, request.tick_period_ns, signals, self._secoc)
        return StepResult(frames, state)

    def _bus_objects(self, request: StepRequest) -> tuple[RadarTarget, ...]:
        objects = []
        for frame in request.rx_frames:
            if frame.arbitration_id != RADAR_OBJECT_ID or len(frame.data) != 8:
                continue
            signals = self._network.decode(RADAR_OBJECT_ID, frame.data)
            if signals['ObjValid'] >= 1.0:
                objects.append(RadarTarget(signals['ObjRange'], signals['ObjRangeRate'],
                                           signals['ObjAzimuth'], signals['ObjSnr']))
        return tuple(objects)
