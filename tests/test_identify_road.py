"""`simdat identify` on the shared ROAD captures (skips without ../shared/data/road), and its
one-line errors on bad input.

ROAD has no DBC: the skeleton route (road_profile.yaml) applies. Identified on each capture's
benign start (before the injection onset in metadata.json); the drivetrain is reported not
identifiable (no engine speed on that bus), never invented; the wheel-speed dynamics and the
network part are identified. The identified profile is then trained and scored exactly as
`simdat ids eval --labels` does (README table: `simdat ids road-table ROAD --identified`);
the figures are pinned here.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from simdat_ids.cli.road_table import evaluations
from simdat_ids.detection.profile import load_profile
from simdat_supervisor import cli

ROOT = Path(__file__).resolve().parents[1]
ROAD = ROOT.parent / 'shared/data/road'
CONFIG = ROOT / 'ros_ws/src/simdat_ids/simdat_ids/config'
SKELETON = CONFIG / 'road_profile.yaml'
needs_road = pytest.mark.skipif(not (ROAD / 'metadata.json').is_file(),
                                reason=f'ROAD captures not found at {ROAD}')

# (TPR, FPR, FP, false events) of the identified profile, own benign start.
PINNED = {
    'correlated_signal_attack_1': (1.0, 0.00118, 63, 14),
    'fuzzing_attack_1': (0.9932, 0.00062, 22, 12),
    'reverse_light_off_attack_1': (1.0, 0.00008, 2, 1),
}


@needs_road
def test_identify_on_the_benign_start(tmp_path: Path, capsys: pytest.CaptureFixture[str]
                                      ) -> None:
    log = ROAD / 'reverse_light_off_attack_1.log'
    out = tmp_path / 'road.yaml'
    assert cli.main(['identify', str(log), '--profile', str(SKELETON), '--labels',
                     str(ROAD / 'metadata.json'), '--out', str(out), '--json']) == 0
    result = json.loads(capsys.readouterr().out)
    assert result['drivetrain']['status'].startswith('not identifiable: no engine-speed')
    assert result['train_span_s'][1] < 16.63  # the injection starts at 16.63 s
    assert {r['signal'] for r in result['dynamics']} >= {f'WheelSpeed{k}' for k in range(1, 5)}
    profile = load_profile(out)
    assert profile.engine is None
    assert len(profile.consistency_groups) == 1
    assert 'identified_on' in profile.provenance


@needs_road
def test_identified_profile_on_road_matches_the_pinned_table() -> None:
    rows = [r for r in evaluations(ROAD, str(SKELETON), str(CONFIG / 'road_profile_paper.yaml'),
                                   str(CONFIG / 'road_model.json'), identified=True)
            if r[1] == 'identified profile, own start']
    assert [r[0] for r in rows] == sorted(PINNED)
    for capture, _, ev in rows:
        overall = ev.rules[-1]
        tpr, fpr, fp, events = PINNED[capture]
        print(f'{capture}: TPR {overall.tpr:.4f} FPR {overall.fpr:.5f} FP '
              f'{overall.false_positives} false events {overall.false_alert_events}')
        assert round(overall.tpr, 4) == tpr
        assert round(overall.fpr, 5) == fpr
        assert overall.false_positives == fp
        assert overall.false_alert_events == events


def _error(argv: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    capsys.readouterr()
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith('error: ') and err.count('\n') == 1, err
    return err


def test_bad_input_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    dbc = ROOT / 'ros_ws/src/simdat_vehicle/simdat_vehicle/dbc/simdat_vehicle.dbc'
    out = str(tmp_path / 'p.yaml')
    assert 'nope.log' in _error(['identify', str(tmp_path / 'nope.log'), '--dbc', str(dbc),
                                 '--out', out], capsys)
    log = tmp_path / 'x.log'
    log.write_text('(1.000000) can0 100#00\n')
    assert 'no.dbc' in _error(['identify', str(log), '--dbc', str(tmp_path / 'no.dbc'),
                               '--out', out], capsys)
    assert '--train-until' in _error(['identify', str(log), '--dbc', str(dbc),
                                      '--train-until', '-1', '--out', out], capsys)
    assert '--out' in _error(['identify', str(log), '--dbc', str(dbc), '--out', str(log)],
                             capsys)
    assert 'drivetrain' in _error(['identify', str(log), '--dbc', str(dbc), '--out', out,
                                   '--preset-out', str(tmp_path / 'v.yaml')], capsys)
    assert not (tmp_path / 'p.yaml').exists()
    with pytest.raises(SystemExit) as stop:
        cli.main(['identify', str(log), '--out', out])  # neither --dbc nor --profile
    assert stop.value.code == 2


def test_readme_shows_the_current_help(monkeypatch: pytest.MonkeyPatch,
                                       capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setenv('COLUMNS', '99')
    capsys.readouterr()
    with pytest.raises(SystemExit):
        cli.main(['identify', '--help'])
    shown = capsys.readouterr().out.rstrip('\n')
    readme = (ROOT / 'README.md').read_text()
    block = readme.split('<!-- identify-help -->', 1)[1].split('```')[1]
    assert block.strip('\n').split('\n', 1)[1] == shown
