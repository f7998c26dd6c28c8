"""ROAD labels from metadata.json: its layouts and sections, id parsing and the payload mask."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from simdat_ids.detection.frames import FrameBatch
from simdat_ids.errors import LogFormatError
from simdat_ids.evaluation.scoring import (
    parse_injection_id,
    road_attack,
    road_capture,
    road_captures,
    road_labels,
)


def _metadata(tmp_path: Path, injection_id: str, mask: str) -> Path:
    doc = {'test': {'a': {'path': '../data/test/a_1.log', 'injection_id': injection_id,
                          'injection_data_str': mask, 'injection_interval': [1.0, 2.0]}}}
    path = tmp_path / 'metadata.json'
    path.write_text(json.dumps(doc))
    return path


def test_hex_id_with_x_prefix_is_one_id_not_any(tmp_path: Path) -> None:
    attack = road_attack(_metadata(tmp_path, '0x6e0', '595945450000FFFF'), 'a_1.log')
    assert attack.injection_id == 0x6E0
    assert road_attack(_metadata(tmp_path, '0xd0', 'XXXX04XXXXXXXXXX'), 'a_1.log'
                       ).injection_id == 0x0D0


def test_all_x_is_any_id() -> None:
    assert parse_injection_id('XXX', 'here') is None
    assert parse_injection_id('0xXXX', 'here') is None
    assert parse_injection_id('6E0', 'here') == 0x6E0


def test_bad_id_is_a_one_line_error() -> None:
    with pytest.raises(LogFormatError, match="injection_id '0x6g0'"):
        parse_injection_id('0x6g0', 'metadata.json: a')


def test_labels_only_the_injected_id(tmp_path: Path) -> None:
    attack = road_attack(_metadata(tmp_path, '0x6e0', 'FFXXXXXXXXXXXXXX'), 'a_1.log')
    ff = bytes([0xFF] + [0] * 7)
    batch = FrameBatch.from_arrays(
        [0, 1_500_000_000, 1_500_000_001, 1_600_000_000, 3_000_000_000],
        [0x6E0, 0x6E0, 0x0D0, 0x6E0, 0x6E0], [ff, ff, ff, bytes(8), ff])
    assert road_labels(batch, attack, 0).tolist() == [False, True, False, False, False]
    assert np.count_nonzero(road_labels(batch, attack, 0)) == 1


# The shared metadata.json's layout: a benign `train` drive, then `test` and `validation`
# sections whose entries name their logs by path (the held-out captures are of both).
PROCESSED = {
    'train': {'path': '../data/train/ambient_1.log', 'elapsed_sec': 444.8, 'on_dyno': True},
    'test': {'fuzzing_attack': {'path': '../data/test/fuzzing_attack_1.log',
                                'injection_id': 'XXX', 'injection_data_str': 'FFFFFFFFFFFFFFFF',
                                'injection_interval': [4.6, 7.9]}},
    'validation': {'fuzzing_attack': {'path': '../data/validation/fuzzing_attack_2.log',
                                      'injection_id': 'XXX',
                                      'injection_data_str': 'FFFFFFFFFFFFFFFF',
                                      'injection_interval': [11.3, 13.3]}},
}


def _write(tmp_path: Path, doc: object) -> Path:
    path = tmp_path / 'metadata.json'
    path.write_text(json.dumps(doc))
    return path


def test_every_section_is_searched_and_train_is_benign(tmp_path: Path) -> None:
    path = _write(tmp_path, PROCESSED)
    assert road_capture(path, 'fuzzing_attack_1.log').interval_s == (4.6, 7.9)
    second = road_capture(path, 'fuzzing_attack_2.log')
    assert second is not None and second.interval_s == (11.3, 13.3)
    assert second.name == 'fuzzing_attack' and second.injection_id is None
    assert road_capture(path, 'ambient_1.log') is None
    with pytest.raises(LogFormatError, match='ambient_1.log is a benign capture'):
        road_attack(path, 'ambient_1.log')
    with pytest.raises(LogFormatError,
                       match=r'no entry whose path ends in other.log \(sections searched: '
                             r'test, train, validation\)'):
        road_capture(path, 'other.log')


def test_roads_own_layout_is_keyed_by_file_stem(tmp_path: Path) -> None:
    # ROAD's capture_metadata.json: entries at the top, keyed by the capture's stem.
    path = _write(tmp_path, {
        'ambient_dyno_drive_basic_long': {'elapsed_sec': 2000.0, 'on_dyno': True},
        'max_speedometer_attack_1': {'injection_id': '0xd0',
                                     'injection_data_str': 'XXXXXXXXXXFFXXXX',
                                     'injection_interval': [42.0, 66.4], 'on_dyno': True}})
    attack = road_attack(path, 'max_speedometer_attack_1.log')
    assert attack.injection_id == 0xD0 and attack.payload_mask == 'XXXXXXXXXXFFXXXX'
    assert attack.name == 'max_speedometer_attack_1'
    assert road_capture(path, 'ambient_dyno_drive_basic_long.log') is None


@pytest.mark.parametrize(('entry', 'message'), [
    ({'injection_interval': [2.0, 1.0], 'injection_id': 'XXX', 'injection_data_str': ''},
     r'a\.injection_interval: \[2\.0, 1\.0\] ends before it starts'),
    ({'injection_interval': 'soon', 'injection_id': 'XXX', 'injection_data_str': ''},
     r"a\.injection_interval: must be \[start, end\] in seconds, got 'soon'"),
    ({'injection_interval': [1.0, 2.0], 'injection_data_str': 'FF'},
     'a: an injection_interval without injection_id'),
])
def test_bad_entries_are_one_line_errors(tmp_path: Path, entry: dict[str, object],
                                         message: str) -> None:
    path = _write(tmp_path, {'a': entry})
    with pytest.raises(LogFormatError, match=message):
        road_capture(path, 'a.log')


def test_a_folder_lists_its_described_logs_and_warns_of_the_others(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    _write(tmp_path, PROCESSED)
    for name in ('fuzzing_attack_2.log', 'ambient_1.log', 'notes.log'):
        (tmp_path / name).write_text('')
    got = road_captures(tmp_path)
    assert [(log.name, attack is None) for log, attack in got] == [
        ('ambient_1.log', True), ('fuzzing_attack_2.log', False)]
    assert capsys.readouterr().err == (
        f'warning: notes.log: not described by {tmp_path / "metadata.json"}, left out\n')
