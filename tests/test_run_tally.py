"""The end-of-run scoring in chunks of frames (evaluation/run_tally.py, issue 14) gives the
figures of the whole-run scoring (``summarize`` over a run read back), on real in-process
runs written to disk: three attacks in one run (suspension, flooding, RPM spoof: per-attack
positives and the suspension's silenced ids) and a run without attacks."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from simdat_ids.evaluation.run_tally import summarize_recorded
from simdat_ids.evaluation.sim_eval import summarize, summarize_run
from simdat_ids.evaluation.sim_run import read_run
from simdat_supervisor.cli import main

SCENARIOS = (Path(__file__).resolve().parents[1] / 'ros_ws/src/simdat_ids/simdat_ids/config'
             / 'scenarios')


def _run(tmp_path: Path, attacks: list[dict[str, object]]) -> Path:
    doc = yaml.safe_load((SCENARIOS / 'suspension.yaml').read_text(encoding='utf-8'))
    doc['duration_s'] = 8.0
    doc['attacks'] = attacks
    scenario = tmp_path / 'scenario.yaml'
    scenario.write_text(yaml.safe_dump(doc), encoding='utf-8')
    out = tmp_path / 'run'
    assert main(['run', '--mode', 'inprocess', '--scenario', str(scenario), '--out',
                 str(out)]) == 0
    return out


def _whole(run_dir: Path) -> str:
    run = read_run(run_dir)
    last_tick = max((t for t, _, _ in run.ids_states), default=0)
    return repr(summarize(run, run.alerts, 'recorded', last_tick * run.tick_period_ns))


@pytest.mark.parametrize('attacks', [
    [{'type': 'suspension', 'start_tick': 100, 'duration_ticks': 60, 'ecu': 'brake'},
     {'type': 'flooding', 'start_tick': 180, 'duration_ticks': 50},
     {'type': 'rpm_spoof', 'start_tick': 260, 'duration_ticks': 60, 'rpm': 6500.0}],
    [],
], ids=['three_attacks', 'benign'])
def test_chunks_give_the_whole_run_figures(tmp_path: Path, attacks: list[dict[str, object]],
                                           capsys: pytest.CaptureFixture[str]) -> None:
    run_dir = _run(tmp_path, attacks)
    capsys.readouterr()
    whole = _whole(run_dir)
    if attacks:
        assert 'suspension' in whole and 'flooding' in whole and 'rpm_spoof' in whole
    # Chunks of 1 frame up to one chunk: every cut falls between two bus times.
    for chunk in (1, 7, 97, 4096, 1 << 30):
        summary = summarize_recorded(run_dir, chunk)
        assert summary is not None
        assert repr(summary) == whole, chunk
    assert repr(summarize_run(run_dir)) == whole
