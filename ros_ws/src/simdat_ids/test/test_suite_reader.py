"""The suite reader (simdat_ids.evaluation.suite) on a small suite written here with real files.

The builder's own output is read back in tests/test_dataset.py; here the format's edges:
labels and frames line up, a SimRun comes out, and a bad manifest is one line naming the key.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from simdat_ids.evaluation.sim_eval import summarize
from simdat_ids.evaluation.suite import (
    FORMAT,
    FORMAT_VERSION,
    SUITE_MANIFEST,
    SuiteError,
    canonical_json,
    check_files,
    document_sha256,
    file_sha256,
    load_suite,
)

PERIOD_NS = 20_000_000
# (bus time ns, id, payload, sender, queued tick): two genuine frames around one injection.
FRAMES = [(1_000_000, 0x1A0, b'\x01\x02', 'powertrain', 0),
          (21_000_000, 0x000, b'\xff' * 8, 'attacker', 1),
          (22_000_000, 0x1A0, b'\x01\x03', 'powertrain', 1)]


def _write_run(run_dir: Path) -> dict[str, Any]:
    (run_dir / 'parquet').mkdir(parents=True)
    n = len(FRAMES)
    pq.write_table(pa.table({
        'frame_index': pa.array(range(n), pa.uint64()),
        'bus_time_ns': pa.array([f[0] for f in FRAMES], pa.int64()),
        'arbitration_id': pa.array([f[1] for f in FRAMES], pa.uint32()),
        'is_extended_id': pa.array([False] * n),
        'dlc': pa.array([len(f[2]) for f in FRAMES], pa.uint8()),
        'data': pa.array([f[2] for f in FRAMES], pa.binary())}),
        run_dir / 'parquet' / 'can_frames.parquet')
    pq.write_table(pa.table({
        'tick': pa.array([0, 1, 2], pa.uint64()), 'time_ns': pa.array([0, 1, 2], pa.int64()),
        'attack': pa.array([0, 1, 0], pa.uint8()), 'active': pa.array([False, True, False]),
        'frames_injected': pa.array([0, 1, 0], pa.uint32()),
        'suspended_ecu': pa.array(['', '', ''])}), run_dir / 'parquet' / 'attack_labels.parquet')
    pq.write_table(pa.table({
        'frame_index': pa.array(range(n), pa.uint64()),
        'bus_time_ns': pa.array([f[0] for f in FRAMES], pa.int64()),
        'arbitration_id': pa.array([f[1] for f in FRAMES], pa.uint32()),
        'queued_tick': pa.array([f[4] for f in FRAMES], pa.uint64()),
        'sender': pa.array([f[3] for f in FRAMES]),
        'label': pa.array([f[3] == 'attacker' for f in FRAMES]),
        'attack': pa.array(['none', 'flooding', 'flooding'])}), run_dir / 'labels.parquet')
    (run_dir / 'frames.log').write_text('(0.001000) can0 1A0#0102\n', encoding='ascii')
    names = ['frames.log', 'labels.parquet', 'parquet/attack_labels.parquet',
             'parquet/can_frames.parquet']
    return {name: {'bytes': (run_dir / name).stat().st_size,
                   'sha256': file_sha256(run_dir / name)} for name in names}


def _write_suite(root: Path) -> Path:
    run_id = 'golf-flooding-dry-s01'
    files = _write_run(root / 'runs' / run_id)
    (root / 'DATASHEET.md').write_text('# a suite\n', encoding='utf-8')
    doc: dict[str, Any] = {
        'format': FORMAT, 'format_version': FORMAT_VERSION, 'suite': 'tiny',
        'definition_sha256': '0' * 64, 'mode': 'inprocess', 'duration_s': 0.06,
        'runs': [{'run_id': run_id, 'preset': 'golf', 'vehicle': 'golf7_1.4tsi_dsg',
                  'attack': 'flooding', 'variant': 'flooding', 'weather': 'dry',
                  'rain_mm_h': 0.0, 'seed': 1, 'ticks': 3, 'tick_period_ns': PERIOD_NS,
                  'clients': ['attacker', 'brake', 'bus', 'powertrain', 'sensor'],
                  'scenario_sha256': 'a' * 64, 'recording_sha256': 'b' * 64,
                  'frames': 3, 'positives': 1,
                  'windows': [{'attack': 'flooding', 'onset_ns': PERIOD_NS,
                               'end_ns': 2 * PERIOD_NS, 'suspended_ecu': ''}],
                  'files': files}],
        'unavailable': [{'preset': 'rav4', 'attack': 'rpm_spoof', 'reason': 'no ENGINE_DATA'}],
        'files': {'DATASHEET.md': {'bytes': 10, 'sha256': file_sha256(root / 'DATASHEET.md')}},
    }
    _save(root, doc)
    return root


def _save(root: Path, doc: dict[str, Any]) -> None:
    doc['suite_sha256'] = document_sha256(doc)
    (root / SUITE_MANIFEST).write_text(canonical_json(doc), encoding='utf-8')


def test_a_suite_reads_back_as_runs_with_frames_labels_and_a_sim_run(tmp_path: Path) -> None:
    suite = load_suite(_write_suite(tmp_path))
    assert (suite.name, len(suite), suite.attacks) == ('tiny', 1, ('flooding',))
    run = suite.run('golf-flooding-dry-s01')
    assert suite.select(attack='flooding', preset='golf', weather='dry', seed=1) == (run,)
    assert suite.select(preset='rav4') == ()
    frames, labels = run.frames(), run.labels()
    assert frames.time_ns.tolist() == [f[0] for f in FRAMES]
    assert frames.arbitration_id.tolist() == [f[1] for f in FRAMES]
    assert frames.dlc.tolist() == [2, 8, 2]
    assert labels.label.tolist() == [False, True, False]
    assert labels.attack.tolist() == ['none', 'flooding', 'flooding']
    assert suite.unavailable[0].attack == 'rpm_spoof'
    sim = run.sim_run()
    assert (sim.seed, sim.ticks, sim.mcap_sha256) == (1, 3, 'b' * 64)
    # sim-eval's scoring runs on it: no alerts, one positive frame missed.
    figures = summarize(sim, (), 'offline').score_of('flooding')
    assert (figures.positives, figures.true_positives, figures.false_positives) == (1, 0, 0)
    assert check_files(run.path, run.files) is None
    assert check_files(tmp_path, suite.files) is None


def test_a_changed_byte_is_named_by_check_files(tmp_path: Path) -> None:
    suite = load_suite(_write_suite(tmp_path))
    run = suite.runs[0]
    with run.candump_path.open('r+b') as stream:
        stream.write(b'(1')
    assert check_files(run.path, run.files) == (
        'frames.log: sha256 ' + file_sha256(run.candump_path)[:16] + '... differs from the '
        'manifest\'s ' + run.files['frames.log'].sha256[:16] + '...')
    run.labels_path.unlink()
    assert check_files(run.path, {'labels.parquet': run.files['labels.parquet']}) == (
        'labels.parquet: missing')


@pytest.mark.parametrize(('edit', 'message'), [
    (lambda d: d.update(format='other'), "format: must be 'simdat-suite', got 'other'"),
    (lambda d: d.update(format_version=9), 'format_version: 9 is not supported'),
    (lambda d: d['runs'][0].pop('seed'), 'runs[0].seed: missing'),
    (lambda d: d['runs'][0].update(seed=-1), 'runs[0].seed: must be an integer >= 0, got -1'),
    (lambda d: d['runs'][0]['windows'][0].update(onset_ns='x'),
     "runs[0].windows[0].onset_ns: must be an integer >= 0, got 'x'"),
    (lambda d: d['runs'][0]['files'].update({'../x': {'bytes': 1, 'sha256': 'c' * 64}}),
     'runs[0].files.../x: must be a relative path inside the suite'),
    (lambda d: d['runs'].append(dict(d['runs'][0])), 'runs: run ids must be unique and sorted'),
])
def test_a_bad_manifest_is_one_line_naming_the_key(tmp_path: Path, edit: Any,
                                                   message: str) -> None:
    root = _write_suite(tmp_path)
    doc = json.loads((root / SUITE_MANIFEST).read_text())
    edit(doc)
    _save(root, doc)
    with pytest.raises(SuiteError) as caught:
        load_suite(root)
    assert str(caught.value).startswith(f'{root / SUITE_MANIFEST}: ')
    assert message in str(caught.value)
    assert '\n' not in str(caught.value)


def test_a_hand_edit_without_a_new_digest_and_a_missing_suite_are_refused(
        tmp_path: Path) -> None:
    root = _write_suite(tmp_path)
    text = (root / SUITE_MANIFEST).read_text().replace('"positives": 1', '"positives": 2')
    (root / SUITE_MANIFEST).write_text(text)
    with pytest.raises(SuiteError, match='suite_sha256 does not match'):
        load_suite(root)
    with pytest.raises(SuiteError, match='not a suite folder'):
        load_suite(tmp_path / 'nothing')
