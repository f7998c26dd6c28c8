"""The IDS as a lockstep client: checks the frames the bus delivered during the last tick."""

from __future__ import annotations

from simdat_ids.alerts import RULE_PERIODICITY, SEVERITY_MEDIUM
from simdat_ids.ids_state import IdsAlert, IdsState
from simdat_vehicle.can_database import VehicleNetwork
from simdat_vehicle.scenario import ScenarioConfig
from simdat_vehicle.step import StepRequest, StepResult


class IdsClient:
    name = 'ids'

    _JITTER_NS = 2_000_000

    def __init__(self, scenario: ScenarioConfig | None = None,
                 network: VehicleNetwork | None = None) -> None:
        del scenario
        network = network or VehicleNetwork.load()
        self._period_ns = {m.frame_id: (m.cycle_time or 0) * 1_000_000
                           for m in network.database.messages}
        self._last_ns: dict[int, int] = {}

    def reset(self, seed: int) -> None:
        del seed
        self._last_ns = {}

    def step(self, request: StepRequest) -> StepResult[IdsState]:
        alerts = []
        for frame in request.rx_frames:
            period = self._period_ns.get(frame.arbitration_id, 0)
            last = self._last_ns.get(frame.arbitration_id)
            self._last_ns[frame.arbitration_id] = frame.bus_time_ns
            if last is None or period == 0:
                continue
            gap = frame.bus_time_ns - last
            if abs(gap - period) > self._JITTER_NS:
                alerts.append(IdsAlert(request.tick - 1, frame.bus_time_ns, RULE_PERIODICITY,
                                       frame.arbitration_id, gap * 1e-9, period * 1e-9,
                                       SEVERITY_MEDIUM, 'inter-arrival time [s]'))
        state = IdsState(request.tick, len(request.rx_frames), tuple(alerts))
        return StepResult((), state)
