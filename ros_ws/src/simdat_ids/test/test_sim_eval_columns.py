"""The column-wise look-ups of sim_eval give the answers of the dict versions they replaced."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from simdat_ids.attacks.attacker_client import AttackState
from simdat_ids.detection.frames import FrameBatch
from simdat_ids.evaluation.sim_eval import _frame_attacks, _frame_finder
from simdat_ids.evaluation.sim_run import SimRun


def _reference_finder(time_ns: np.ndarray, ids: np.ndarray) -> dict[tuple[int, int], int]:
    """The dict of (bus time, id) -> frame index it replaced: the last frame wins."""
    return {(int(t), int(i)): k for k, (t, i) in enumerate(zip(time_ns, ids, strict=True))}


@pytest.mark.parametrize('sorted_times', [True, False])
def test_frame_finder_equals_the_dict(sorted_times: bool) -> None:
    rng = np.random.default_rng(5)
    n = 4000
    times = np.cumsum(rng.integers(0, 3, n)) * 1000   # repeated times: equal-time frames
    if not sorted_times:
        rng.shuffle(times)
    ids = rng.choice(np.array([0x10, 0x20, 0x7FF, 0x1FFFFFFF], np.uint32), n)
    find = _frame_finder(times.astype(np.int64), ids)
    reference = _reference_finder(times, ids)
    for k in rng.integers(0, n, 500):
        for can_id in (int(ids[k]), 0x30):
            assert find(int(times[k]), can_id) == reference.get((int(times[k]), can_id))
    assert find(int(times.max()) + 1, 0x10) is None
    assert _frame_finder(np.zeros(0, np.int64), np.zeros(0, np.uint32))(0, 0x10) is None


def _run(frame_tick: np.ndarray, states: tuple[AttackState, ...]) -> SimRun:
    n = len(frame_tick)
    frames = FrameBatch.from_arrays(frame_tick * 20_000_000, np.full(n, 0x10), [b''] * n)
    return SimRun(Path('run'), 1, 20_000_000, int(frame_tick.max(initial=0)) + 1, 's', (),
                  frames, np.array(['ecu'] * n, dtype=object), frame_tick, (), states, '')


def test_frame_attacks_equal_the_dict() -> None:
    rng = np.random.default_rng(9)
    frame_tick = np.sort(rng.integers(0, 300, 3000)).astype(np.int64)
    # some ticks without a state, one tick recorded twice (the last state wins)
    states = tuple(AttackState(int(t), int(rng.integers(0, 12)), True)
                   for t in rng.permutation(np.arange(0, 320, 1))[:250]) + (AttackState(7, 3),)
    run = _run(frame_tick, states)
    state_of = {s.tick: s.attack for s in states}
    expected = [state_of.get(int(t), 0) for t in frame_tick]
    assert _frame_attacks(run).tolist() == expected
    assert _frame_attacks(_run(frame_tick, ())).tolist() == [0] * len(frame_tick)
    assert _frame_attacks(_run(np.zeros(0, np.int64), states)).tolist() == []
