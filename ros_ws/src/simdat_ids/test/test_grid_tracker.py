"""The clock-offset grid tracker fed in pieces gives the alerts of one pass (issue 14).

Feeds of one frame (every pair's earlier frame was judged in an earlier feed: the "second
frame in one slot" may name it late), of 7 frames and of 20 ms, over a drive with frames
injected before and after genuine ones, an ECU whose schedule jumps (its grid is acquired
again: those frames wait for their block to close) and an unknown id.
"""

from __future__ import annotations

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
