"""The byte-state check of the new rule set: its frame threshold decided on training folds."""

from __future__ import annotations

import numpy as np

from simdat_ids.rules.range_rule import byte_bounds, novel_bytes, novel_bytes_threshold


def _frames(rows: list[bytes]) -> np.ndarray:
    return np.array([list(r) for r in rows], np.uint8)


def test_threshold_is_one_more_than_the_most_novel_held_out_frame() -> None:
    # Capture 0: constant payload; capture 1: the same but byte 3 took another state.
    data = _frames([bytes([1, 2, 3, 4, 5, 6, 7, 8])] * 30
                   + [bytes([1, 2, 3, 90, 5, 6, 7, 8])] * 30)
    key = np.full(60, 0x100, np.int64)
    fold = np.repeat([0, 1], 30)
    assert novel_bytes_threshold(data, key, fold, 0.1) == 2
    low, high = byte_bounds(data, np.zeros(60, np.int64), 1, 0.1)
    probe = _frames([bytes([1, 2, 3, 4, 5, 6, 7, 9]), bytes([0xFF] * 8)])
    assert novel_bytes(probe, np.zeros(2, np.int64), low, high).tolist() == [1, 8]


def test_one_capture_or_a_fully_novel_held_out_frame_turns_the_check_off() -> None:
    data = _frames([bytes(8)] * 20 + [bytes([0xFF] * 8)] * 20)
    key = np.full(40, 0x100, np.int64)
    assert novel_bytes_threshold(data, key, np.zeros(40, np.int64), 0.1) == 9
    assert novel_bytes_threshold(data, key, np.repeat([0, 1], 20), 0.1) == 9


def test_ids_of_one_capture_only_and_continuous_bytes_do_not_count() -> None:
    rng = np.random.Generator(np.random.PCG64(3))
    a = np.tile(np.array([[1, 2, 3, 4, 0, 0, 0, 0]], np.uint8), (40, 1))
    a[:, 4] = rng.integers(0, 256, 40)  # more than 16 values: no state, never novel
    data = np.concatenate([a, a.copy(), np.tile(np.uint8(0xAA), (10, 8))])
    key = np.concatenate([np.full(80, 0x100), np.full(10, 0x200)]).astype(np.int64)
    fold = np.repeat([0, 1, 1], [40, 40, 10])  # 0x200 only in capture 1: not judged
    assert novel_bytes_threshold(data, key, fold, 0.1) == 1  # nothing novel was held out
