"""ROAD captures (real vehicle); skipped where the shared data folder is absent."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from simdat_ids.cli import main as ids_main
from simdat_ids.cli.eval import main
from simdat_ids.cli.road_table import evaluations, markdown
from simdat_ids.evaluation.log_eval import LogEvaluation


def _road_dir() -> Path:
    # ../shared/data/road from the repository root; a git worktree sits deeper, so look up.
    for parent in Path(__file__).resolve().parents[4:]:
        if (parent / '..' / 'shared' / 'data' / 'road').is_dir():
            return parent / '..' / 'shared' / 'data' / 'road'
    return Path(__file__).resolve().parents[4] / '..' / 'shared' / 'data' / 'road'


ROAD = _road_dir()
CONFIG = Path(__file__).resolve().parents[1] / 'simdat_ids' / 'config'
PROFILE = CONFIG / 'road_profile.yaml'
PAPER_PROFILE = CONFIG / 'road_profile_paper.yaml'
MODEL = CONFIG / 'road_model.json'
pytestmark = pytest.mark.skipif(not (ROAD / 'metadata.json').exists(),
                                reason=f'ROAD data not found at {ROAD}')

# (TP, FP, false alert events) per rule, scored per frame after the injection onset, from
# `simdat ids road-table ../shared/data/road` (the README table).
PINNED = {
    ('correlated_signal_attack_1', 'paper rules, own start'): {
        'periodicity': (1989, 3414, 248), 'range': (0, 307, 6), 'burst': (2084, 2091, 0),
        'kinematic': (2087, 0, 0), 'overall': (2087, 4955, 254)},
    ('correlated_signal_attack_1', 'new rules, own start'): {
        'periodicity': (0, 13, 6), 'range': (0, 0, 0), 'burst': (0, 0, 0),
        'kinematic': (2087, 41, 1), 'overall': (2087, 54, 7)},
    ('correlated_signal_attack_1', 'new rules, shipped model'): {
        'periodicity': (0, 11, 4), 'range': (0, 0, 0), 'burst': (0, 0, 0),
        'kinematic': (2087, 0, 0), 'overall': (2087, 11, 4)},
    ('fuzzing_attack_1', 'paper rules, own start'): {
        'periodicity': (588, 2411, 185), 'range': (6, 7, 1), 'burst': (526, 466, 30),
        'kinematic': (0, 0, 0), 'overall': (588, 2771, 216)},
    ('fuzzing_attack_1', 'new rules, own start'): {
        'periodicity': (588, 10, 9), 'range': (2, 2, 0), 'burst': (554, 0, 0),
        'kinematic': (0, 5, 1), 'overall': (588, 17, 10)},
    ('fuzzing_attack_1', 'new rules, shipped model'): {
        'periodicity': (586, 0, 0), 'range': (22, 1, 0), 'burst': (554, 0, 0),
        'kinematic': (0, 0, 0), 'overall': (588, 1, 0)},
    ('reverse_light_off_attack_1', 'paper rules, own start'): {
        'periodicity': (673, 1322, 138), 'range': (673, 0, 0), 'burst': (670, 676, 0),
        'kinematic': (0, 0, 0), 'overall': (673, 1932, 138)},
    ('reverse_light_off_attack_1', 'new rules, own start'): {
        'periodicity': (0, 2, 1), 'range': (673, 0, 0), 'burst': (0, 0, 0),
        'kinematic': (0, 0, 0), 'overall': (673, 2, 1)},
    ('reverse_light_off_attack_1', 'new rules, shipped model'): {
        'periodicity': (0, 0, 0), 'range': (673, 0, 0), 'burst': (0, 0, 0),
        'kinematic': (0, 0, 0), 'overall': (673, 0, 0)},
}


@pytest.fixture(scope='module')
def table() -> dict[tuple[str, str], LogEvaluation]:
    rows = evaluations(ROAD, str(PROFILE), str(PAPER_PROFILE), str(MODEL))
    return {(capture, name): ev for capture, name, ev in rows}


def _rules(ev: LogEvaluation) -> dict[str, Any]:
    return {r.rule: r for r in ev.rules}


def _counts(ev: LogEvaluation) -> dict[str, tuple[int, int, int]]:
    return {r.rule: (r.true_positives, r.false_positives, r.false_alert_events)
            for r in ev.rules}


def test_every_figure_of_the_table_is_pinned(table: dict[tuple[str, str], LogEvaluation]
                                             ) -> None:
    assert {key: _counts(ev) for key, ev in table.items()} == PINNED


@pytest.mark.parametrize('capture', sorted({c for c, _ in PINNED}))
def test_shipped_model_within_the_false_alarm_target(
        table: dict[tuple[str, str], LogEvaluation], capture: str) -> None:
    rules = _rules(table[(capture, 'new rules, shipped model')])
    for name, r in rules.items():
        assert r.fpr <= 1e-3, name  # issue 12: <= 0.1 % per rule and all rules together
    assert rules['overall'].fpr <= 2.5e-4


def test_true_positive_rates_with_their_false_positive_rates(
        table: dict[tuple[str, str], LogEvaluation]) -> None:
    # Correlated signal and reverse light: TPR 1.0; fuzzing 0.9932 (588 of 592) with the shipped
    # model (the byte-state check, threshold 7 novel bytes from the captures left out one at a
    # time, catches FFFF frames on known ids that sit in a genuine frame's slot).
    for capture in ('correlated_signal_attack_1', 'reverse_light_off_attack_1'):
        overall = _rules(table[(capture, 'new rules, shipped model')])['overall']
        assert overall.tpr == 1.0 and overall.fpr <= 2.5e-4
    fuzz = _rules(table[('fuzzing_attack_1', 'new rules, shipped model')])
    assert fuzz['overall'].tpr >= 0.99 and fuzz['overall'].fpr < 5e-5
    assert fuzz['range'].true_positives == 22 and fuzz['range'].fpr < 5e-5


def test_false_alert_events_with_the_shipped_model(
        table: dict[tuple[str, str], LogEvaluation]) -> None:
    # Issue 12: <= 1 false event per 10 min. Met on fuzzing (the FFFF frame 3 us after a
    # genuine 0x69e frame is the extra of the slot by its novel bytes, not the genuine one
    # nearer to the slot) and reverse_light_off, with TPR >= 0.99 and FPR <= 0.1 % there.
    # Not met on correlated_signal: 4 events in 0.40 min, all on the periodicity rule
    # (0x280 event-triggered sends at the injection start and end, a second 0x3c1 frame in
    # one slot, a 5 ms schedule shift of 0x66c), while its TPR is 1.0 at FPR 0.019 %.
    for capture, events in (('fuzzing_attack_1', 0), ('reverse_light_off_attack_1', 0),
                            ('correlated_signal_attack_1', 4)):
        ev = table[(capture, 'new rules, shipped model')]
        overall = _rules(ev)['overall']
        assert overall.false_alert_events == events, capture
        assert overall.tpr >= 0.99 and overall.fpr <= 1e-3, capture
        if events == 0:
            assert ev.to_json()['false_alert_events_per_10_min'] == 0.0


def test_byte_state_threshold_is_decided_on_the_training_captures() -> None:
    from simdat_ids.detection.model import Model

    # Leave-one-capture-out over the three benign starts: the most novel bytes a held-out
    # benign frame had was 6; a capture's own start alone cannot decide it (off, 9).
    assert Model.load(MODEL).range.novel_bytes_min == 7


def test_paper_rules_are_what_the_new_ones_improve_on(
        table: dict[tuple[str, str], LogEvaluation]) -> None:
    for capture in ('correlated_signal_attack_1', 'fuzzing_attack_1',
                    'reverse_light_off_attack_1'):
        paper = _rules(table[(capture, 'paper rules, own start')])['overall']
        new = _rules(table[(capture, 'new rules, shipped model')])['overall']
        assert paper.fpr > 0.07 and new.fpr < paper.fpr / 300


def test_wheel_consistency_catches_correlated_signal_at_once(
        table: dict[tuple[str, str], LogEvaluation]) -> None:
    kin = _rules(table[('correlated_signal_attack_1', 'new rules, shipped model')])['kinematic']
    assert kin.tpr == 1.0 and kin.fpr == 0.0 and kin.latency_s < 0.05


def test_training_frames_are_not_scored(table: dict[tuple[str, str], LogEvaluation]) -> None:
    ev = table[('fuzzing_attack_1', 'new rules, shipped model')]
    assert ev.training_frames == 10376 and ev.frames_scored == 46248 - 10376
    assert ev.positives == 592 and ev.negatives == ev.frames_scored - 592


def test_shipped_model_is_reproduced_by_its_command(tmp_path: Path) -> None:
    out = tmp_path / 'road_model.json'
    logs = [str(p) for p in sorted(ROAD.glob('*_attack_1.log'))]
    assert ids_main(['train', *logs, '--labels', str(ROAD / 'metadata.json'),
                       '--profile', str(PROFILE), '--out', str(out)]) == 0
    assert out.read_bytes() == MODEL.read_bytes()


def test_cli_prints_report(capsys) -> None:  # type: ignore[no-untyped-def]
    log = ROAD / 'fuzzing_attack_1.log'
    assert main(['eval', str(log), '--profile', str(PROFILE), '--labels',
                 str(ROAD / 'metadata.json'), '--model', str(MODEL)]) == 0
    out = capsys.readouterr().out
    assert 'rejected: id_out_of_range=3094' in out
    assert 'attack: fuzzing_attack' in out and 'training frames 10376 (not scored)' in out
    overall = [line.split() for line in out.splitlines() if line.startswith('overall')]
    assert overall and overall[0][1:3] == ['0.9932', '0.00003']


def test_cli_json(capsys) -> None:  # type: ignore[no-untyped-def]
    log = ROAD / 'reverse_light_off_attack_1.log'
    assert main(['eval', str(log), '--profile', str(PROFILE), '--labels',
                 str(ROAD / 'metadata.json'), '--model', str(MODEL), '--json']) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc['training_frames'] == 37251 and doc['frames_scored'] == 63654 - 37251
    rng = doc['rules']['range']
    assert (rng['true_positives'], rng['false_positives'], rng['tpr'], rng['fpr']) == (
        673, 0, 1.0, 0.0)
    assert rng['alert_events'] == 1 and rng['false_alert_events'] == 0
    assert set(rng) >= {'precision', 'latency_s', 'alerts', 'frames_scored'}
    assert doc['false_alert_events_per_10_min'] == 0.0


def test_readme_table_is_the_commands_output(table: dict[tuple[str, str], LogEvaluation]
                                             ) -> None:
    # The README's IDS-on-ROAD table is `simdat ids road-table ../shared/data/road`, line for
    # line (regenerate it with that command when a figure moves).
    readme = (Path(__file__).resolve().parents[4] / 'README.md').read_text().splitlines()
    rows = [(capture, name, ev) for (capture, name), ev in table.items()]
    for line in markdown(rows).splitlines():
        assert line in readme, line


# `simdat ids crossval ../shared/data/road --inject 200 --masquerade 20`: trained on two
# benign starts, run over the third (training data only, never scored): per held-out start
# its frames, per rule (false positives, false alert events), how many of 200 replayed frames
# inserted into it were flagged, and (frames moved, flagged, episodes with an alert) of 20
# masqueraded ids. The honest proxy for captures this repository lacks.
CROSSVAL = {
    'correlated_signal_attack_1': (20592, {
        'periodicity': (148, 9), 'range': (0, 0), 'burst': (0, 0), 'kinematic': (0, 0),
        'overall': (148, 9)}, 171, (565, 298, 19)),
    'fuzzing_attack_1': (10376, {
        'periodicity': (2, 1), 'range': (0, 0), 'burst': (0, 0), 'kinematic': (0, 0),
        'overall': (2, 1)}, 175, (610, 250, 16)),
    'reverse_light_off_attack_1': (37251, {
        'periodicity': (3, 2), 'range': (104, 2), 'burst': (0, 0), 'kinematic': (19, 1),
        'overall': (126, 5)}, 156, (695, 199, 14)),
}
CROSSVAL_ARGS = ['crossval', str(ROAD), '--inject', '200', '--masquerade', '20']


def test_crossval_on_the_benign_starts_is_pinned(capsys) -> None:  # type: ignore[no-untyped-def]
    assert ids_main([*CROSSVAL_ARGS, '--json']) == 0
    doc = json.loads(capsys.readouterr().out)
    got = {Path(s['held_out']).stem: (s['frames'], {
        rule: (s['false_positives'][rule], s['false_events'][rule])
        for rule in s['false_positives']}, s['injected_flagged'],
        (s['masqueraded'], s['masqueraded_flagged'], s['episodes_flagged']))
        for s in doc['splits']}
    assert got == CROSSVAL
    assert all(s['injected'] == 200 and s['episodes'] == 20 for s in doc['splits'])
    assert doc['total']['false_events'] == sum(v[1]['overall'][1] for v in CROSSVAL.values())


def test_readme_crossval_block_is_the_commands_output(capsys) -> None:  # type: ignore[no-untyped-def]
    assert ids_main(CROSSVAL_ARGS) == 0
    lines = [line for line in capsys.readouterr().out.splitlines()
             if line.startswith(('|', 'all splits', 'injected', 'masqueraded'))]
    readme = (Path(__file__).resolve().parents[4] / 'README.md').read_text().splitlines()
    assert len(lines) == 8
    for line in lines:
        assert line in readme, line


def _held_out_style_folder(tmp_path: Path) -> Path:
    # The held-out folder's shape: a benign `train` capture, attack captures in `test` and in
    # `validation`. The benign capture here is correlated_signal's start (before its onset).
    doc = json.loads((ROAD / 'metadata.json').read_text())
    start_s = doc['test']['correlated_signal_attack']['injection_interval'][0]
    lines = (ROAD / 'correlated_signal_attack_1.log').read_text().splitlines()
    t0 = float(lines[0][1:lines[0].index(')')])
    benign = [line for line in lines if float(line[1:line.index(')')]) - t0 < start_s]
    (tmp_path / 'benign_drive.log').write_text('\n'.join(benign) + '\n')
    reverse = dict(doc['test']['reverse_light_off_attack'])
    meta = {'train': {'path': '../data/train/benign_drive.log', 'elapsed_sec': start_s},
            'test': {'fuzzing_attack': doc['test']['fuzzing_attack']},
            'validation': {'reverse_light_off_attack': reverse}}
    (tmp_path / 'metadata.json').write_text(json.dumps(meta))
    for name in ('fuzzing_attack_1.log', 'reverse_light_off_attack_1.log'):
        (tmp_path / name).symlink_to((ROAD / name).resolve())
    return tmp_path


def test_road_table_scores_validation_captures_and_trains_on_benign_ones(
        tmp_path: Path, table: dict[tuple[str, str], LogEvaluation],
        capsys: pytest.CaptureFixture[str]) -> None:
    folder = _held_out_style_folder(tmp_path)
    rows = evaluations(folder, str(PROFILE), str(PAPER_PROFILE), str(MODEL))
    got = {(capture, name): ev for capture, name, ev in rows}
    assert sorted({capture for capture, _ in got}) == ['fuzzing_attack_1',
                                                       'reverse_light_off_attack_1']
    for capture in ('fuzzing_attack_1', 'reverse_light_off_attack_1'):
        # A validation entry is scored exactly as a test entry is.
        for name in ('new rules, own start', 'new rules, shipped model'):
            assert _counts(got[(capture, name)]) == _counts(table[(capture, name)]) == PINNED[
                (capture, name)]
        benign = got[(capture, 'new rules, benign captures')]
        assert benign.model_source == 'benign captures'
        assert benign.frames_scored == table[(capture, 'new rules, own start')].frames_scored
    assert 'benign capture (trained on, not scored): benign_drive.log, 20592 frames' in (
        capsys.readouterr().err)


def test_crossval_holds_out_a_benign_capture_whole(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert ids_main(['crossval', str(_held_out_style_folder(tmp_path)), '--json']) == 0
    splits = {Path(s['held_out']).name: s['frames']
              for s in json.loads(capsys.readouterr().out)['splits']}
    assert splits == {'benign_drive.log': 20592, 'fuzzing_attack_1.log': 10376,
                      'reverse_light_off_attack_1.log': 37251}
