"""The sensor ECU core: radar detections of the lead vehicle and the AEB function."""

from __future__ import annotations

import math

import numpy as np

from simdat_vehicle.can_database import VehicleNetwork
from simdat_vehicle.ecu_states import RadarTarget, SensorState
from simdat_vehicle.ecu_transmitter import CyclicTransmitter
from simdat_vehicle.scenario import ScenarioConfig
from simdat_vehicle.step import StepRequest, StepResult, component_rng


class SensorEcu:
    name = 'sensor'

    _RANGE_SIGMA_M = 0.1
    _RATE_SIGMA_MPS = 0.05
    _MAX_RANGE_M = 200.0

    def __init__(self, scenario: ScenarioConfig | None = None,
                 network: VehicleNetwork | None = None) -> None:
        del scenario  # the weather and the world arrive with every request
        self._tx = CyclicTransmitter(network or VehicleNetwork.load(), 'SENSOR', self.name)
        self._rng: np.random.Generator = component_rng(0, self.name)

    def reset(self, seed: int) -> None:
        self._tx.reset()
        self._rng = component_rng(seed, self.name)

    def step(self, request: StepRequest) -> StepResult[SensorState]:
        world = request.world
        targets: tuple[RadarTarget, ...] = ()
        ttc_s = math.inf
        noise = self._rng.standard_normal(2)
        if world.lead_present and world.lead_range_m <= self._MAX_RANGE_M:
            target = RadarTarget(
                range_m=world.lead_range_m + self._RANGE_SIGMA_M * float(noise[0]),
                range_rate_mps=world.lead_range_rate_mps + self._RATE_SIGMA_MPS * float(noise[1]),
                azimuth_rad=0.0, snr_db=20.0)
            targets = (target,)
            if target.range_rate_mps < 0.0:
                ttc_s = target.range_m / -target.range_rate_mps
        decel = 8.0 if ttc_s < 1.0 else 4.0 if ttc_s < 1.8 else 0.0
        state = SensorState(tick=request.tick, radar_targets=targets,
                            radar_detection_range_m=self._MAX_RANGE_M, ttc_s=ttc_s,
                            aeb_decel_request_mps2=decel)
        nearest = targets[0] if targets else None
        signals = {
            'AEB_COMMAND': {'AEB_DecelRequest': decel, 'AEB_Active': float(decel > 0.0)},
            'RADAR_OBJECT': {
                'ObjRange': nearest.range_m if nearest else 0.0,
                'ObjRangeRate': nearest.range_rate_mps if nearest else 0.0,
                'ObjValid': float(nearest is not None),
                'ObjSnr': nearest.snr_db if nearest else -20.0},
            'SENSOR_STATUS': {'RadarDetectionRange': self._MAX_RANGE_M},
        }
        return StepResult(self._tx.frames(request.tick, request.tick_period_ns, signals), state)
