"""A sweep of lockstep runs on two Dask workers: two graphs at once, the in-process bytes."""

from __future__ import annotations

import io
import json
from pathlib import Path

import pytest

pytest.importorskip('distributed')

from simdat_supervisor.sweep.grid import execute_sweep, load_sweep  # noqa: E402

SWEEP = """name: tiny
scenario: ghost_target
duration_s: 0.4
mode: {mode}
grid:
  seed: [1, 2]
"""


def _hashes(tmp_path: Path, mode: str, workers: int) -> dict:
    path = tmp_path / mode / 'sweep.yaml'
    path.parent.mkdir()
    path.write_text(SWEEP.format(mode=mode))
    report = execute_sweep(load_sweep(path), tmp_path / f'{mode}-{workers}', workers=workers,
                           stream=io.StringIO())
    assert report.done == ('r0000', 'r0001') and not report.failed, report.failed
    hashes = json.loads((report.out_dir / 'hashes.json').read_text())
    # the recording of a run, not where it ran: same bytes whatever the mode
    return {run: h['recording_sha256'] for run, h in hashes.items()}


def test_two_workers_run_two_lockstep_graphs_with_the_inprocess_bytes(tmp_path: Path) -> None:
    lockstep = _hashes(tmp_path, 'lockstep', workers=2)
    assert lockstep == _hashes(tmp_path, 'inprocess', workers=1)
    assert len(set(lockstep.values())) == 2   # the seeds differ
