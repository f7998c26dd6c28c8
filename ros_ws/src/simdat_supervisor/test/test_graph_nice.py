"""``simdat run --nice N``: every node process the runner starts runs at niceness N (wall time
only; the recording never depends on it), and a bad value is one line before anything starts."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from simdat_supervisor import cli
from simdat_supervisor.run.graph_runner import LockstepGraph
from simdat_supervisor.run.session import RunConfig

SCENARIO = Path(__file__).resolve().parents[4] / 'tests' / 'scenarios' / 'short_kinematic.yaml'


@pytest.mark.parametrize('nice', [None, 7])
def test_every_node_process_runs_at_the_niceness(tmp_path: Path, nice: int | None) -> None:
    config = RunConfig(scenario_path=SCENARIO, output_dir=tmp_path / 'run')
    inherited = os.getpriority(os.PRIO_PROCESS, 0)
    with LockstepGraph(config, nice=nice) as graph:
        for name in ('brake', 'supervisor'):   # any command: the runner spawns it
            graph._spawn(name, ['sleep', '30'])
            seen = os.getpriority(os.PRIO_PROCESS, graph.pid(name))
            assert seen == (inherited if nice is None else nice)


@pytest.mark.parametrize(('args', 'message'), [
    (['--nice', '-21'], 'error: --nice: -21 is not in [-20, 19]'),
    (['--nice', '5', '--mode', 'inprocess'],
     'error: --nice: lockstep and async graphs only'),
])
def test_bad_nice_is_one_line(tmp_path: Path, args: list[str], message: str,
                              capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(['run', '--scenario', str(SCENARIO), '--out', str(tmp_path / 'run'),
                     '--quiet', *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(message), err
    assert not (tmp_path / 'run').exists()
