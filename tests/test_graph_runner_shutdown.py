"""The runner's end of a run whose supervisor hangs in shutdown after its summary.

Seen once in CI: the supervisor printed its summary (recording finalised), its clients exited
0 on the run-end notice, and the supervisor process itself did not exit. The run is complete,
so the runner stops the process and reports the summary's outcome instead of a failed run. The
processes here are stand-ins that print what the real nodes print: the hang cannot be produced
on demand with the real supervisor.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest
from graph_helpers import config

from simdat_supervisor.errors import SimdatError
from simdat_supervisor.run.graph_runner import SUMMARY_PREFIX, LockstepGraph

SUMMARY = {'run_dir': 'x', 'ticks': 50, 'ticks_planned': 50, 'interrupted': None}


def _python(code: str) -> list[str]:
    return [sys.executable, '-c', code]


def _graph(tmp_path: Path, supervisor_code: str, lines: list[str]) -> LockstepGraph:
    graph = LockstepGraph(config(tmp_path / 'out'), domain_id=200, log=lines.append,
                          run_end_grace_s=1.0)
    graph._spawn('supervisor', _python(supervisor_code))
    graph._spawn('brake', _python('pass'))   # exits 0, as on the run-end notice
    return graph


def test_a_supervisor_hanging_after_its_summary_is_stopped_not_failed(tmp_path: Path) -> None:
    lines: list[str] = []
    hang = f'import time; print({SUMMARY_PREFIX + json.dumps(SUMMARY)!r}, flush=True); ' \
           'time.sleep(600)'
    with _graph(tmp_path, hang, lines) as graph:
        result = graph.wait_supervisor(60.0)
    assert result.returncode == 0
    assert result.summary == SUMMARY
    assert any('still running 1 s after its summary' in line for line in lines), lines
    assert graph._procs['supervisor'].popen.poll() is not None   # stopped, not left behind


def test_a_supervisor_hanging_without_a_summary_is_a_failed_run(tmp_path: Path) -> None:
    lines: list[str] = []
    with _graph(tmp_path, 'import time; time.sleep(600)', lines) as graph:
        with pytest.raises(SimdatError, match='brake exited with code 0 before the run ended'):
            graph.wait_supervisor(60.0)
