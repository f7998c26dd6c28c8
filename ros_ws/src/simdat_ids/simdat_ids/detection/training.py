"""Training on several benign segments at once (benign starts of captures, benign captures).

Each segment is one stretch of benign traffic from one capture. Rules that learn counts,
ranges and spreads see the segments appended, each starting ``SEGMENT_GAP_NS`` after the
previous one ended, and each segment is one fold of the rules' cross-validation (the
byte-state threshold: states fitted on the other captures); the clock-offset grid is fitted
per segment (a grid's phase belongs to one capture) and merged: an id is checked when every
segment that has it found a grid, with the widest tolerances.
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from simdat_ids.detection.frames import FrameBatch
from simdat_ids.detection.model import Model, calibrate
from simdat_ids.detection.profile import Profile
from simdat_ids.rules import clock_offset
from simdat_ids.rules.features import Features, codes

SEGMENT_GAP_NS = 1_000_000_000  # between appended segments: longer than any period or window


@dataclass(frozen=True, eq=False)
class Segment:
    """Benign frames of one capture, with the capture's name and sha256 (provenance)."""

    frames: FrameBatch
    source: str
    sha256: str


def append(segments: Sequence[FrameBatch]) -> FrameBatch:
    """Segments shifted in time so each starts SEGMENT_GAP_NS after the previous one."""
    out = []
    offset_ns = 0
    for batch in segments:
        shift = offset_ns - int(batch.time_ns[0])
        out.append(replace(batch, time_ns=batch.time_ns + shift))
        offset_ns = int(batch.time_ns[-1]) + shift + SEGMENT_GAP_NS
    return FrameBatch.concat(out)


def merge_grids(models: Sequence[clock_offset.ClockOffsetModel]) -> clock_offset.ClockOffsetModel:
    """One clock-offset model from per-segment ones (module doc)."""
    keys = np.unique(np.concatenate([m.keys for m in models]))
    n = keys.shape[0]
    periodic = np.ones(n, bool)
    seen = np.zeros(n, bool)
    early = np.zeros(n)
    late = np.zeros(n)
    one = np.ones(n, bool)
    periods: list[list[float]] = [[] for _ in range(n)]
    for m in models:
        pos = codes(m.keys, keys)
        seen[pos] = True
        periodic[pos] &= m.periodic
        early[pos] = np.maximum(early[pos], m.early_tol_s)
        late[pos] = np.maximum(late[pos], m.late_tol_s)
        one[pos] &= m.one_per_slot | ~m.periodic
        for p, per, ok in zip(pos.tolist(), m.period_s.tolist(), m.periodic.tolist(),
                              strict=True):
            if ok:
                periods[p].append(per)
    period = np.array([float(np.median(p)) if p else 1.0 for p in periods])
    periodic &= seen & np.array([bool(p) for p in periods])
    # Merged tolerances are wider: a slot's width is re-checked by the detector's own rule.
    return clock_offset.ClockOffsetModel(keys, period, early, late, periodic,
                                         models[0].block_s, one & periodic)


def calibrate_segments(segments: Sequence[Segment], profile: Profile) -> Model:
    """Calibrate every rule on benign segments of one or more captures."""
    if len(segments) == 1:
        seg = segments[0]
        return calibrate(seg.frames, profile, seg.source, seg.sha256)
    digest = hashlib.sha256()
    for seg in segments:
        digest.update(seg.sha256.encode())
    source = ', '.join(f'{s.source} ({len(s.frames)} frames before its injection, sha256 '
                       f'{s.sha256[:16]})' for s in segments)
    fold = np.repeat(np.arange(len(segments)), [len(s.frames) for s in segments])
    model = calibrate(append([s.frames for s in segments]), profile, source,
                      digest.hexdigest(), fold=fold)
    if model.clock_offset is None:
        return model
    grids = [clock_offset.calibrate(Features.of(s.frames), profile) for s in segments]
    return replace(model, clock_offset=merge_grids(grids))

