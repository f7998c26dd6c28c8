"""`simdat ids benchmark` (issue 17 §4): detectors x attack types on runs and on ROAD, with
fitting on the training part only, the project's metrics, and the same bytes every time."""

from __future__ import annotations

import json
import textwrap
from pathlib import Path

import pytest

from simdat_ids.cli.road_table import CONFIG
from simdat_ids.detection.profile import load_profile
from simdat_ids.evaluation.log_eval import evaluate_log
from simdat_ids.evaluation.log_reader import read_log
from simdat_ids.evaluation.scoring import road_attack
from simdat_supervisor import cli

ROOT = Path(__file__).resolve().parents[1]
ROAD = ROOT.parent / 'shared' / 'data' / 'road'
DRIVE = '''\
name: {name}
duration_s: 2.0
tick_period_s: 0.02
environment: {{backend: kinematic}}
ego: {{initial_speed_mps: 25.0}}
lead: {{present: true, initial_gap_m: 40.0, initial_speed_mps: 24.0}}
'''


@pytest.fixture(scope='module')
def runs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Two benign drives (one trains, one is a benign test run) and a flooding drive."""
    base = tmp_path_factory.mktemp('bench')
    folder = base / 'runs'
    for name, seed, attack in (('benign', 1, ''), ('benign', 2, ''), ('flood', 1, textwrap.dedent(
            '''\
            attacks:
              - {type: flooding, start_tick: 50, duration_ticks: 25, frames_per_tick: 5}
            '''))):
        scenario = base / f'{name}.yaml'
        scenario.write_text(DRIVE.format(name=name) + attack)
        assert cli.main(['run', '--scenario', str(scenario), '--seed', str(seed), '--mode',
                         'inprocess', '--out', str(folder / f'{name}-s{seed}'),
                         '--quiet']) == 0
    return folder


def _benchmark(capsys: pytest.CaptureFixture[str], *args: str) -> str:
    capsys.readouterr()
    assert cli.main(['ids', 'benchmark', *args]) == 0
    return capsys.readouterr().out


def test_benchmark_table_on_runs_is_fitted_on_benign_runs_and_reproducible(
        runs: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = _benchmark(capsys, '--suite', str(runs), '--json', '--out', str(tmp_path / 'a.png'))
    doc = json.loads(out)
    assert doc['train_runs'] == ['benign-s1'] and doc['test_runs'] == 2
    rows = {(r['detector'], r['attack']): r for r in doc['rows']}
    assert sorted(rows) == [(d, a) for d in ('entropy', 'interval', 'rules')
                            for a in ('flooding', 'none')]
    flood = rows[('interval', 'flooding')]
    assert flood['positives'] == 125 and flood['tpr'] == 1.0  # id 0x000 never seen in training
    assert flood['roc_auc'] is not None and rows[('interval', 'none')]['roc_auc'] is None
    for detector in ('interval', 'entropy'):  # thresholds at the benign maximum
        none = rows[(detector, 'none')]
        assert none['tpr'] is None and none['negatives'] > 0
    assert _benchmark(capsys, '--suite', str(runs), '--json', '--out',
                      str(tmp_path / 'b.png')) == out
    assert (tmp_path / 'a.png').read_bytes() == (tmp_path / 'b.png').read_bytes()
    table = _benchmark(capsys, '--suite', str(runs), '--detector', 'interval')
    assert table.splitlines()[1].startswith('| detector | attack | runs | TPR | FPR |')
    assert '| interval | flooding | 1 | 1.0000 |' in table


def test_benchmark_refuses_bad_input_in_one_line(
        runs: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    for args, message in (
            (['--suite', str(tmp_path)], 'no suite.json and no run folders'),
            (['--suite', str(runs), '--detector', 'nosuch'], "--detector nosuch: 'nosuch': no "),
            (['--suite', str(runs / 'flood-s1')], 'no benign run to fit the detectors on'),
            (['--suite', str(runs), '--out', str(runs / 'x.png')], '--out'),
    ):
        capsys.readouterr()
        assert cli.main(['ids', 'benchmark', *args]) == 2
        err = capsys.readouterr().err
        assert err.startswith('error: ') and message in err and err.count('\n') == 1, err


@pytest.mark.skipif(not (ROAD / 'metadata.json').is_file(),
                    reason='ROAD captures not present (../shared/data/road)')
def test_rules_on_road_are_the_eval_figures_of_own_start_training(
        runs: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The plug-in path (fit on the benign start, fed 20 ms at a time, streaming) gives the
    figures of `simdat ids eval` trained on the capture's own start (offline, one pass)."""
    doc = json.loads(_benchmark(capsys, '--suite', str(runs), '--detector', 'rules', '--road',
                                str(ROAD), '--json'))
    road = {r['attack']: r for r in doc['rows'] if r['attack'].startswith('ROAD ')}
    profile = load_profile(CONFIG / 'road_profile.yaml')
    assert len(road) == len(sorted(ROAD.glob('*.log'))) > 0
    for log in sorted(ROAD.glob('*.log')):
        batch, report = read_log(log)
        result, _ = evaluate_log(batch, report, profile, None,
                                 road_attack(ROAD / 'metadata.json', log.name), None)
        overall = result.rules[-1]
        row = road[f'ROAD {log.stem}']
        assert (row['true_positives'], row['false_positives'], row['positives']) == \
            (overall.true_positives, overall.false_positives, result.positives), log.name
