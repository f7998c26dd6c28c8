"""The bus node's core: statistics of the frames the interconnect committed last tick."""

from __future__ import annotations

from dataclasses import dataclass

from simdat_supervisor.can_bits import frame_bits
from simdat_vehicle.scenario import ScenarioConfig
from simdat_vehicle.step import StepRequest, StepResult

INTERCONNECT_FORENSIC = 0
INTERCONNECT_LIVE = 1


@dataclass(frozen=True, slots=True)
class BusState:
    tick: int
    interconnect: int
    frames: int
    bits: int
    load: float
    frames_sent: int = 0
    frames_received: int = 0


class BusClient:
    """Forensic Mode bus monitor: frames, bits and load of the previous tick window."""

    name = 'bus'

    def __init__(self, scenario: ScenarioConfig | None = None,
                 bitrate_bps: int = 500_000) -> None:
        del scenario
        self.bitrate_bps = bitrate_bps

    def reset(self, seed: int) -> None:
        del seed  # deterministic statistics only

    def step(self, request: StepRequest) -> StepResult[BusState]:
        bits = sum(frame_bits(frame) for frame in request.rx_frames)
        load = bits / (self.bitrate_bps * request.tick_period_ns * 1e-9)
        state = BusState(request.tick, INTERCONNECT_FORENSIC, len(request.rx_frames), bits,
                         load)
        return StepResult((), state)
