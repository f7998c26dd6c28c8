"""`simdat dataset build|verify`: the mini suite built, read back, verified and tampered with.

The mini suite (simdat_supervisor/dataset/suites/mini.yaml) is built once on a Dask
LocalCluster; `verify` then regenerates every run and must find every hash, the datasheet and
suite.json itself identical. Tampered copies must be refused with one line naming the file.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from simdat_ids.evaluation.sim_eval import summarize
from simdat_ids.evaluation.sim_run import read_run
from simdat_ids.evaluation.suite import (
    BENIGN,
    SUITE_MANIFEST,
    canonical_json,
    document_sha256,
    load_suite,
)
from simdat_supervisor import cli
from simdat_supervisor.dataset.build import plan_for
from simdat_supervisor.dataset.suites import load_suite_definition
from simdat_supervisor.dataset.verify import compare_run, select_runs
from simdat_supervisor.recording.manifest import file_sha256
from simdat_vehicle.schema import load_mapping

SCENARIOS = (Path(__file__).resolve().parents[1]
             / 'ros_ws/src/simdat_ids/simdat_ids/config/scenarios')
MINI_RUNS = ('golf-benign-light_rain-s01', 'golf-flooding-light_rain-s01',
             'golf-rpm_spoof-light_rain-s01', 'golf-suspension-light_rain-s01',
             'rav4-benign-light_rain-s01', 'rav4-flooding-light_rain-s01',
             'rav4-rpm_spoof-light_rain-s01', 'rav4-suspension-light_rain-s01')


@pytest.fixture(scope='module')
def mini(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp('suite') / 'mini'
    assert cli.main(['dataset', 'build', '--suite', 'mini', '--out', str(out)]) == 0
    return out


def test_the_mini_suite_regenerates_bit_for_bit(mini: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    capsys.readouterr()
    assert cli.main(['dataset', 'verify', str(mini)]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f'verified:   {len(MINI_RUNS)} runs regenerated identical, ')


def test_the_reader_reads_what_the_builder_wrote(mini: Path) -> None:
    suite = load_suite(mini)
    assert tuple(r.run_id for r in suite) == MINI_RUNS
    assert suite.attacks == ('benign', 'flooding', 'rpm_spoof', 'suspension')
    assert suite.unavailable == ()  # the RAV4 masquerade spoofs its own ENGINE_RPM
    for run in suite:
        frames, labels = run.frames(), run.labels()
        assert len(frames) == run.frame_count == len(labels.label) > 0
        assert int(labels.label.sum()) == run.positives
        lines = run.candump_path.read_text(encoding='ascii').splitlines()
        assert len(lines) == run.frame_count
        first_id = int(lines[0].split()[2].split('#')[0], 16)
        assert first_id == int(frames.arbitration_id[0])
        # Every attack but suspension injects frames, and its positives carry its type.
        if run.attack in (BENIGN, 'suspension'):
            assert run.positives == 0
        else:
            assert run.positives > 0
            assert set(labels.attack[labels.label].tolist()) == {run.attack}
        assert (run.attack == BENIGN) == (run.windows == ())
    flooding = suite.run('golf-flooding-light_rain-s01')
    window = flooding.windows[0]
    assert (window.attack, window.onset_ns, window.end_ns) == ('flooding', 2 * 10 ** 9,
                                                               3 * 10 ** 9)
    figures = summarize(flooding.sim_run(), (), 'offline').score_of('flooding')
    assert (figures.positives, figures.true_positives) == (flooding.positives, 0)
    assert suite.run('rav4-suspension-light_rain-s01').windows[0].suspended_ecu == 'brake'


def test_a_suite_run_is_the_run_simdat_run_records(mini: Path, tmp_path: Path) -> None:
    """The datasheet's claim: `simdat run` with the run's scenario, seed and clients records
    the bag whose hash the suite holds, with the frames and senders of the suite's files."""
    run = load_suite(mini).run('golf-rpm_spoof-light_rain-s01')
    out = tmp_path / 'run'
    assert cli.main(['run', '--scenario', str(run.scenario_path), '--seed', str(run.seed),
                     '--mode', 'inprocess', '--duration', '4', '--clients',
                     ','.join(run.clients), '--out', str(out), '--quiet']) == 0
    assert file_sha256(out / 'rosbag2' / 'recording_0.mcap') == run.recording_sha256
    assert (out / 'manifest.json').read_bytes() == (run.path / 'manifest.json').read_bytes()
    recorded = read_run(out)
    assert np.array_equal(recorded.frames.time_ns, run.frames().time_ns)
    assert np.array_equal(recorded.frames.data, run.frames().data)
    assert recorded.sender.tolist() == run.labels().sender.tolist()


def _copy(mini: Path, tmp_path: Path) -> Path:
    copy = tmp_path / 'copy'
    shutil.copytree(mini, copy)
    return copy


TAMPERED_RUN = 'rav4-flooding-light_rain-s01'


@pytest.mark.parametrize(('target', 'named'), [
    (f'runs/{TAMPERED_RUN}/frames.log', f'runs/{TAMPERED_RUN}/frames.log: sha256'),
    (f'runs/{TAMPERED_RUN}/labels.parquet', f'runs/{TAMPERED_RUN}/labels.parquet: sha256'),
    (f'scenarios/{TAMPERED_RUN}.yaml', f'scenarios/{TAMPERED_RUN}.yaml: sha256'),
    ('DATASHEET.md', 'DATASHEET.md: differs from the datasheet suite.json generates'),
])
def test_a_tampered_file_is_named_and_fails_verify(mini: Path, tmp_path: Path, target: str,
                                                   named: str,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    copy = _copy(mini, tmp_path)
    path = copy / target
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0x01  # one bit, size unchanged
    path.write_bytes(bytes(data))
    capsys.readouterr()
    assert cli.main(['dataset', 'verify', str(copy), '--runs', TAMPERED_RUN]) == 1
    err = capsys.readouterr().err
    assert err.startswith(f'error: {copy}: {named}')
    assert err.count('\n') == 1


def test_a_missing_file_and_an_edited_manifest_are_refused(
        mini: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    copy = _copy(mini, tmp_path)
    (copy / 'runs/golf-benign-light_rain-s01/parquet/ground_truth.parquet').unlink()
    capsys.readouterr()
    assert cli.main(['dataset', 'verify', str(copy), '--subset', '1']) == 1
    assert capsys.readouterr().err == (f'error: {copy}: runs/golf-benign-light_rain-s01/'
                                       'parquet/ground_truth.parquet: missing\n')
    manifest = copy / SUITE_MANIFEST
    manifest.write_text(manifest.read_text().replace('"seed": 1', '"seed": 2', 1))
    assert cli.main(['dataset', 'verify', str(copy)]) == 2
    assert 'suite_sha256 does not match' in capsys.readouterr().err


def test_a_regenerated_difference_names_the_key_or_file(mini: Path, tmp_path: Path) -> None:
    doc = json.loads((mini / SUITE_MANIFEST).read_text())
    entry = doc['runs'][1]
    run_id = entry['run_id']
    assert compare_run(run_id, entry, entry) is None
    forged = {**entry, 'recording_sha256': '0' * 64}
    assert compare_run(run_id, forged, entry) == (
        f'runs/{run_id}: regenerated recording_sha256 {entry["recording_sha256"][:37]}... '
        f'differs from the manifest\'s {"0" * 37}...')
    files = {**entry['files'], 'frames.log': {'bytes': 1, 'sha256': 'f' * 64}}
    assert compare_run(run_id, {**entry, 'files': files}, entry).startswith(
        f'runs/{run_id}/frames.log: regenerated sha256 ')
    # A forger who recomputes suite_sha256 gets past the manifest's own check (verify then
    # regenerates the run and compares as above).
    doc['runs'][1] = forged
    doc['suite_sha256'] = document_sha256(doc)
    copy = _copy(mini, tmp_path)
    (copy / SUITE_MANIFEST).write_text(canonical_json(doc))
    assert load_suite(copy).run(run_id).recording_sha256 == '0' * 64


def test_subsets_spread_over_the_suite(mini: Path) -> None:
    suite = load_suite(mini)
    assert select_runs(suite, 2, None) == (MINI_RUNS[0], MINI_RUNS[4])
    assert select_runs(suite, 99, None) == MINI_RUNS
    assert select_runs(suite, None, ['rav4-benign-light_rain-s01']) == (MINI_RUNS[4],)


def test_the_standard_suite_plans_every_attack_on_the_shipped_golf_scenarios() -> None:
    from simdat_ids.attacks.catalogue import ATTACK_TYPES
    plan = plan_for(load_suite_definition('standard'))
    assert len(plan.runs) == 690  # golf 13 scenarios, rav4 10, x 3 rain levels x 10 seeds
    assert {r.attack for r in plan.runs} == set(ATTACK_TYPES) | {BENIGN}
    assert {(u.preset, u.attack) for u in plan.unavailable} == {
        ('rav4', a) for a in ('ghost_target', 'secoc_forgery', 'secoc_replay')}
    for run in plan.runs:
        if run.preset != 'golf' or run.attack == BENIGN or run.seed != 1:
            continue
        shipped = load_mapping(SCENARIOS / f'{run.variant}.yaml')
        mine = dict(run.scenario)
        for doc in (shipped, mine):
            for key in ('name', 'ids'):
                doc.pop(key, None)
            doc['weather'] = {**doc['weather'], 'rain_mm_h': None}
        assert mine == shipped, run.run_id


@pytest.mark.parametrize(('argv', 'message'), [
    (['dataset', 'build', '--suite', 'nope', '--out', 'x'],
     "error: --suite: 'nope' is neither a suite name (mini, standard) nor a suite YAML file"),
    (['dataset', 'verify', '/nonexistent/suite'],
     'error: /nonexistent/suite: not a suite folder (no suite.json)'),
])
def test_bad_input_is_one_line_and_exit_2(argv: list[str], message: str,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(argv) == 2
    assert capsys.readouterr().err == message + '\n'


def test_a_suite_is_never_built_over_a_folder_with_files(
        mini: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(['dataset', 'build', '--suite', 'mini', '--out', str(mini)]) == 2
    assert 'exists and is not empty' in capsys.readouterr().err
    assert cli.main(['dataset', 'verify', str(mini), '--runs', 'no-such-run']) == 2
    assert "no run 'no-such-run'" in capsys.readouterr().err
