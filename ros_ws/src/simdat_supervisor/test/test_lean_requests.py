"""Lean step requests and the per-phase tick cost of the supervisor core (issue 14)."""

from __future__ import annotations

import itertools
from pathlib import Path
from typing import Any, Callable, Mapping

from recording_helpers import write_scenario

from simdat_supervisor.lockstep.engine import Ahead, InProcessTransport
from simdat_supervisor.lockstep.tick_phases import PHASES, TickPhases
from simdat_supervisor.run.clients import CLIENTS, DEFAULT_CLIENTS, client_specs
from simdat_supervisor.run.session import RunConfig, execute_run
from simdat_vehicle.protocol.step import StepRequest, StepResult
from simdat_vehicle.scenario.config import load_scenario


class _Spy(InProcessTransport):
    """The in-process transport, keeping every request it passed on."""

    def __init__(self, clients: Mapping[str, Any]) -> None:
        super().__init__(clients)
        self.requests: list[Mapping[str, StepRequest]] = []

    def step_all(self, requests: Mapping[str, StepRequest],
                 while_waiting: Callable[[], None] = lambda: None
                 ) -> dict[str, StepResult[Any]]:
        self.requests.append(requests)
        return super().step_all(requests, while_waiting)


def _run(tmp_path: Path, name: str, phases: TickPhases | None = None) -> tuple[_Spy, bytes]:
    scenario = write_scenario(tmp_path)
    loaded = load_scenario(scenario)
    transport = _Spy({s.name: s.factory(loaded) for s in client_specs(DEFAULT_CLIENTS)})
    config = RunConfig(scenario_path=scenario, output_dir=tmp_path / name, mode='inprocess',
                       duration_s=0.4)
    outcome = execute_run(config, transport, phases=phases)
    return transport, (outcome.run_dir / 'rosbag2' / 'recording_0.mcap').read_bytes()


def test_only_the_sensor_gets_the_actors(tmp_path: Path) -> None:
    spy, _ = _run(tmp_path, 'run')
    assert [name for name, spec in CLIENTS.items() if spec.actors] == ['sensor']
    assert len(spy.requests) == 20
    for requests in spy.requests:
        full = requests['sensor'].world
        assert len(full.actors) == 2     # ego and lead of the kinematic drive
        for name in ('brake', 'bus', 'ids', 'powertrain'):
            world = requests[name].world
            assert world.actors == ()
            # everything else of the snapshot is the sensor's, field for field
            assert world == full.__class__(**{**{f: getattr(full, f) for f in full.__slots__},
                                              'actors': ()})


def test_phases_account_for_every_tick_without_changing_the_bytes(tmp_path: Path) -> None:
    counter = itertools.count()
    phases = TickPhases(lambda: float(next(counter)))   # one 'second' per clock reading
    _, timed = _run(tmp_path, 'timed', phases)
    _, plain = _run(tmp_path, 'plain')
    assert timed == plain
    assert phases.ticks == 20
    per_tick = phases.per_tick_ms()
    assert tuple(per_tick) == PHASES
    # Six clock readings a tick (start, stepped, sent, written, acked, committed), one
    # 'second' apart: every phase is one second per tick.
    assert per_tick == {name: 1000.0 for name in PHASES}


class _RunsAhead(InProcessTransport):
    """The in-process transport asked to step ahead: it runs the step-ahead right after the
    brake's ack, before the clients after it compute (what RosTransport does when that ack
    comes first)."""

    runs_ahead = True

    def __init__(self, clients: Mapping[str, Any]) -> None:
        super().__init__(clients)
        self.ran: list[int] = []

    def step_all(self, requests: Mapping[str, StepRequest],
                 while_waiting: Callable[[], None] = lambda: None,
                 ahead: Ahead | None = None) -> dict[str, StepResult[Any]]:
        if ahead is not None:
            self.ran.append(requests[ahead.client].tick)
        return super().step_all(requests, while_waiting, ahead)


def test_stepping_the_backend_ahead_on_the_brake_ack_keeps_the_bytes(tmp_path: Path) -> None:
    scenario = write_scenario(tmp_path)
    loaded = load_scenario(scenario)
    transport = _RunsAhead({s.name: s.factory(loaded) for s in client_specs(DEFAULT_CLIENTS)})
    config = RunConfig(scenario_path=scenario, output_dir=tmp_path / 'ahead', mode='inprocess',
                       duration_s=0.4)
    outcome = execute_run(config, transport)
    ahead = (outcome.run_dir / 'rosbag2' / 'recording_0.mcap').read_bytes()
    _, plain = _run(tmp_path, 'plain')
    assert transport.ran == list(range(19))   # every tick but the last steps the next world
    assert ahead == plain
