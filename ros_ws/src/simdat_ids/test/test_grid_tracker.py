"""The clock-offset grid tracker fed in pieces gives the alerts of one pass (issue 14).

Feeds of one frame (every pair's earlier frame was judged in an earlier feed: the "second
frame in one slot" may name it late), of 7 frames and of 20 ms, over a drive with frames
injected before and after genuine ones, an ECU whose schedule jumps (its grid is acquired
again: those frames wait for their block to close) and an unknown id.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from simdat_ids.detection.frames import FrameBatch
from simdat_ids.detection.profile import load_profile
from simdat_ids.rules import clock_offset
from simdat_ids.rules.features import Features

PROFILE = load_profile(Path(__file__).resolve().parents[1] / 'simdat_ids' / 'config'
                       / 'road_profile.yaml')


def ecu(seed: int, period_s: float, duration_s: float, arbitration_id: int,
        jump_at_s: float = np.inf, jump_s: float = 0.0) -> FrameBatch:
    """One periodic id: t_k = k T + |N(0, 0.2 ms)|, shifted by ``jump_s`` from ``jump_at_s``."""
    rng = np.random.Generator(np.random.PCG64(seed))
    t_s = np.arange(int(duration_s / period_s)) * period_s
    t_s = t_s + np.abs(rng.normal(0, 2e-4, t_s.shape[0])) + np.where(t_s >= jump_at_s, jump_s, 0)
    t_ns = np.rint(t_s * 1e9).astype(np.int64) + 1_000_000_000
    return FrameBatch.from_arrays(t_ns, np.full(t_ns.shape[0], arbitration_id),
                                  np.zeros((t_ns.shape[0], 8), np.uint8))


def drive() -> FrameBatch:
    a = ecu(2, 0.02, 12.0, 0x100)
    b = ecu(3, 0.01, 12.0, 0x200, jump_at_s=6.0, jump_s=0.0043)
    after = a.time_ns[100:300:10] + 800_000
    before = a.time_ns[305:500:15] - 250_000
    inject = np.concatenate([after, before])
    extra = FrameBatch.from_arrays(inject, np.full(inject.shape[0], 0x100),
                                   np.full((inject.shape[0], 8), 0xFF))
    unknown = FrameBatch.from_arrays(1_000_000_000 + np.arange(5) * 700_000_000 + 123,
                                     np.full(5, 0x300), np.zeros((5, 8), np.uint8))
    batch = FrameBatch.concat([a, b, extra, unknown])
    return batch.take(np.argsort(batch.time_ns, kind='stable'))


@pytest.fixture(scope='module')
def model() -> clock_offset.ClockOffsetModel:
    train = FrameBatch.concat([ecu(0, 0.02, 5.0, 0x100), ecu(1, 0.01, 5.0, 0x200)])
    train = train.take(np.argsort(train.time_ns, kind='stable'))
    return clock_offset.calibrate(Features.of(train), PROFILE)


def rows(cols: Any, ref: np.ndarray | None = None) -> list[tuple[Any, ...]]:
    index = cols.frame_index if ref is None else ref[cols.frame_index]
    return sorted(zip(index.tolist(), [cols.details[c] for c in cols.detail_code.tolist()],
                      cols.residual.tolist(), cols.threshold.tolist(), cols.severity.tolist(),
                      strict=True))


def fed_in(batch: FrameBatch, model: clock_offset.ClockOffsetModel, edges: list[int]
           ) -> list[tuple[Any, ...]]:
    tracker = clock_offset.GridTracker(model)
    out: list[tuple[Any, ...]] = []
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        feat = Features.of(batch.take(slice(a, b)))
        unknown, grids = clock_offset.grid_tracker_alerts(tracker, feat, 0, a,
                                                          finish=b == len(batch))
        out += [(i + a, *rest) for i, *rest in rows(unknown)]
        for grid in grids:
            assert (grid.time_ns == batch.time_ns[grid.ref]).all()
            out += rows(grid.columns, grid.ref)
    return sorted(out)


@pytest.mark.parametrize('piece', ['1 frame', '7 frames', '20 ms'])
def test_fed_in_pieces_equals_one_pass(model: clock_offset.ClockOffsetModel,
                                       piece: str) -> None:
    batch = drive()
    n = len(batch)
    if piece == '20 ms':
        t = batch.time_ns - batch.time_ns[0]
        edges = np.searchsorted(t, np.arange(0, int(t[-1]) + 20_000_000, 20_000_000)).tolist()
        edges = sorted(set(edges + [n]))
    else:
        step = int(piece.split()[0])
        edges = list(range(0, n, step)) + [n]
    offline = rows(clock_offset.check(Features.of(batch), model))
    details = {d for _, d, *_ in offline}
    # The drive exercises every kind of alert of the rule.
    assert {'unknown id', 'second frame in one clock slot [s]'} <= details
    assert details & {'early vs clock grid [s]', 'late vs clock grid [s]'}
    assert fed_in(batch, model, edges) == offline


def test_fed_in_pieces_equals_one_pass_with_jitter_tracking() -> None:
    # Tolerances that change at every block close: a frame is judged with those of its
    # moment, whatever the feeds. 0x200's jitter grows sixfold from 4 s on.
    tracking = replace(PROFILE, fit=replace(PROFILE.fit, jitter_tracking=True))
    train = FrameBatch.concat([ecu(0, 0.02, 5.0, 0x100), ecu(1, 0.01, 5.0, 0x200)])
    model = clock_offset.calibrate(Features.of(train.take(np.argsort(train.time_ns,
                                                                    kind='stable'))), tracking)
    calm, noisy = ecu(3, 0.01, 4.0, 0x200), ecu(4, 0.01, 8.0, 0x200)
    rng = np.random.Generator(np.random.PCG64(5))
    late_ns = np.rint(np.abs(rng.normal(0, 1.2e-3, len(noisy))) * 1e9).astype(np.int64)
    noisy = FrameBatch.from_arrays(np.sort(noisy.time_ns + late_ns + 4_000_000_000),
                                   noisy.arbitration_id, noisy.data)
    batch = FrameBatch.concat([drive(), calm, noisy])
    batch = batch.take(np.argsort(batch.time_ns, kind='stable'))
    offline = rows(clock_offset.check(Features.of(batch), model))
    tracker = clock_offset.GridTracker(model)
    clock_offset.grid_tracker_alerts(tracker, Features.of(batch), 0, 0, finish=True)
    widened = tracker._late > model.late_tol_s
    assert widened[model.keys.tolist().index(0x200)]
    n = len(batch)
    for edges in (list(range(0, n, 7)) + [n], list(range(0, n, 1)) + [n]):
        assert fed_in(batch, model, edges) == offline


def _slow_id(extra_at_s: list[float]) -> tuple[FrameBatch, clock_offset.ClockOffsetModel]:
    """A 200 ms id (training: 60 s) and a drive with extra frames ``extra_at_s`` after the
    genuine frame of their slot; the drive's frame times, all of id 0x280."""
    train = ecu(4, 0.2, 60.0, 0x280)
    model = clock_offset.calibrate(Features.of(train), PROFILE)
    genuine = ecu(5, 0.2, 6.0, 0x280)
    extra = np.rint(np.asarray(extra_at_s) * 1e9).astype(np.int64) + 1_000_000_000
    t = np.sort(np.concatenate([genuine.time_ns, extra]))
    return FrameBatch.from_arrays(t, np.full(t.shape[0], 0x280),
                                  np.zeros((t.shape[0], 8), np.uint8)), model


def test_an_extra_frame_in_a_slot_does_not_pull_the_grid() -> None:
    # A cyclic+event id sends a frame 28 ms after a cyclic one (a payload change): that
    # frame is alerted; the genuine frames after it keep their slots and stay quiet. (The
    # grid used to follow the mean of its block's frames: one extra frame of three pulled
    # it by ~10 ms and every genuine frame of the next block was alerted as early.)
    batch, model = _slow_id([3.0286])
    alerted = clock_offset.check(Features.of(batch), model).frame_index
    extra = int(np.flatnonzero(batch.time_ns == 1_000_000_000 + 3_028_600_000)[0])
    assert alerted.tolist() == [extra]


def test_nearest_in_slot_keeps_one_frame_per_slot() -> None:
    t = np.array([0.0001, 0.0286, 0.2, 0.41, 0.3999])
    c = np.array([0, 0, 0, 0, 1])
    r = np.array([0.0001, 0.0286, 0.0, 0.01, -0.0001])
    keep = clock_offset.nearest_in_slot(t, c, r, np.full(5, 0.2))
    assert keep.tolist() == [True, False, True, True, True]


def test_of_two_frames_in_a_slot_the_novel_one_is_the_extra(
        model: clock_offset.ClockOffsetModel) -> None:
    # An injected frame 3 us after the genuine one, nearer to the slot: by offset alone the
    # genuine frame would be called the extra; with novelty (bytes outside their trained
    # states) the injected one is.
    genuine = ecu(2, 0.02, 2.0, 0x100)
    inject_ns = int(genuine.time_ns[60]) + 3_000
    t = np.sort(np.concatenate([genuine.time_ns, [inject_ns]]))
    code = np.zeros(t.shape[0], np.int64)  # 0x100 is the first key of the model
    assert int(model.keys[0]) == 0x100
    injected = int(np.flatnonzero(t == inject_ns)[0])
    novelty = np.zeros(t.shape[0], np.int64)
    novelty[injected] = 8
    ref = np.arange(t.shape[0])
    ids = np.full(t.shape[0], 0x100)
    got = []
    for nov in (None, novelty):
        tracker = clock_offset.GridTracker(model)
        alerts = [tracker.feed(ref, code, t, t, ids, nov), tracker.finish()]
        got.append(sorted(int(a.ref[i]) for a in alerts for i in a.columns.frame_index))
    assert got[1] == [injected]
    assert got[0] != got[1]
