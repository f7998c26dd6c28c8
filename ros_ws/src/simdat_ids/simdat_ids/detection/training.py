"""Training on several benign segments at once (benign starts of captures, benign captures).

Each segment is one stretch of benign traffic from one capture. Rules that learn counts,
ranges and spreads see the segments appended, each starting ``SEGMENT_GAP_NS`` after the
previous one ended, and each segment is one fold of the rules' cross-validation (the
byte-state threshold: states fitted on the other captures); the clock-offset grid is fitted
per segment (a grid's phase belongs to one capture) and merged: an id is checked when every
segment that has it found a grid, with the widest tolerances; the drift check (phase-step
statistics) is kept on the ids where it raised no alarm on any capture left out of training.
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
# Merged clock-offset tolerances: the widest of the segments plus this many times their
# spread (widest - narrowest of the segments that have a grid for the id). 0 in every shipped
# model: `python bench/crossval_sweep.py` tried 1 and 2 (fewer false alarms on a left-out
# start, but fewer replays flagged there), so it stays an experiment's switch.
TOLERANCE_SPREAD_FACTOR = 0.0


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
    narrow_early = np.full(n, np.inf)
    narrow_late = np.full(n, np.inf)
    periods: list[list[float]] = [[] for _ in range(n)]
    for m in models:
        pos = codes(m.keys, keys)
        seen[pos] = True
        periodic[pos] &= m.periodic
        early[pos] = np.maximum(early[pos], m.early_tol_s)
        late[pos] = np.maximum(late[pos], m.late_tol_s)
        narrow_early[pos] = np.where(m.periodic, np.minimum(narrow_early[pos], m.early_tol_s),
                                     narrow_early[pos])
        narrow_late[pos] = np.where(m.periodic, np.minimum(narrow_late[pos], m.late_tol_s),
                                    narrow_late[pos])
        one[pos] &= m.one_per_slot | ~m.periodic
        for p, per, ok in zip(pos.tolist(), m.period_s.tolist(), m.periodic.tolist(),
                              strict=True):
            if ok:
                periods[p].append(per)
    period = np.array([float(np.median(p)) if p else 1.0 for p in periods])
    periodic &= seen & np.array([bool(p) for p in periods])
    if TOLERANCE_SPREAD_FACTOR > 0:
        k = TOLERANCE_SPREAD_FACTOR
        has = np.isfinite(narrow_early)
        early[has] += k * (early[has] - narrow_early[has])
        late[has] += k * (late[has] - narrow_late[has])
        periodic &= (early < period / 2) & (late < period / 2)
    # The widest phase-step sigma of the segments that could estimate one (drift check).
    # The mean step is relative to the period it was measured with: each segment's becomes
    # the step its true period (segment period + mean step per block's slots) makes on the
    # merged period, less the segment's median over ids (the common mode, as the tracker
    # removes it), averaged over the segments.
    sigma = np.full((len(models), n), np.nan)
    mean = np.full((len(models), n), np.nan)
    block_s = models[0].block_s
    for row, m in enumerate(models):
        if m.step_sigma_s is None or m.step_mean_s is None:
            continue
        pos = codes(m.keys, keys)
        true_period = m.period_s + m.step_mean_s * m.period_s / block_s
        step = (true_period - period[pos]) * block_s / period[pos]
        ok = np.isfinite(step) & np.isfinite(m.step_sigma_s)
        if ok.any():
            step = step - float(np.median(step[ok]))
        sigma[row, pos] = np.where(ok, m.step_sigma_s, np.nan)
        mean[row, pos] = np.where(ok, step, np.nan)
    has = np.isfinite(sigma).any(axis=0) & periodic
    step_sigma = np.full(n, np.nan)
    step_mean = np.full(n, np.nan)
    step_sigma[has] = np.nanmax(sigma[:, has], axis=0)
    step_mean[has] = np.nanmean(mean[:, has], axis=0)
    step_spread = np.full(n, np.nan)
    step_spread[has] = np.nanmax(np.abs(mean[:, has] - step_mean[has]), axis=0)
    # Jitter tracking's reference: the widest jitter of the segments that measured one (the
    # tolerances are the widest too).
    scale = None
    if any(m.offset_scale_s is not None for m in models):
        scales = np.full((len(models), n), np.nan)
        for row, m in enumerate(models):
            if m.offset_scale_s is not None:
                scales[row, codes(m.keys, keys)] = m.offset_scale_s
        has_scale = np.isfinite(scales).any(axis=0) & periodic
        scale = np.full(n, np.nan)
        scale[has_scale] = np.nanmax(scales[:, has_scale], axis=0)
    # Merged tolerances are wider: a slot's width is re-checked by the detector's own rule.
    if not any(m.step_sigma_s is not None for m in models):  # no drift check trained
        return clock_offset.ClockOffsetModel(keys, period, early, late, periodic,
                                             models[0].block_s, one & periodic,
                                             offset_scale_s=scale)
    return clock_offset.ClockOffsetModel(keys, period, early, late, periodic,
                                         models[0].block_s, one & periodic, step_mean,
                                         step_sigma, step_spread, scale)


def calibrate_segments(segments: Sequence[Segment], profile: Profile) -> Model:
    """Calibrate every rule on benign segments of one or more captures."""
    if len(segments) == 1:
        seg = segments[0]
        return calibrate(seg.frames, profile, seg.source, seg.sha256)
    digest = hashlib.sha256()
    for seg in segments:
        digest.update(seg.sha256.encode())
    source = ', '.join(f'{s.source} ({len(s.frames)} training frames, sha256 '
                       f'{s.sha256[:16]})' for s in segments)
    fold = np.repeat(np.arange(len(segments)), [len(s.frames) for s in segments])
    model = calibrate(append([s.frames for s in segments]), profile, source,
                      digest.hexdigest(), fold=fold)
    if model.clock_offset is None:
        return model
    feats = [Features.of(s.frames) for s in segments]
    grids = [clock_offset.calibrate(f, profile, drift=profile.fit.clock_drift) for f in feats]
    return replace(model, clock_offset=drift_validated(merge_grids(grids), grids, feats))


DRIFT_DETAIL = 'clock drift vs trained grid [CUSUM sigma]'


def drift_validated(merged: clock_offset.ClockOffsetModel,
                    grids: Sequence[clock_offset.ClockOffsetModel], feats: Sequence[Features]
                    ) -> clock_offset.ClockOffsetModel:
    """The merged model with the drift check kept only on ids that raise no drift alarm on
    any training capture left out of the training (grids merged from the others, tracked
    over the left-out capture's frames): an id whose phase steps do not carry over from one
    capture to another (its ECU's skew moves with temperature, say) is not drift-checked.
    This is a decision on the training captures only, like the byte-state threshold."""
    if merged.step_sigma_s is None:
        return merged
    bad = np.zeros(merged.keys.shape[0], bool)
    for i, feat in enumerate(feats):
        held = merge_grids([g for j, g in enumerate(grids) if j != i])
        cols = clock_offset.check(feat, held)
        if DRIFT_DETAIL not in cols.details:
            continue
        rows = cols.frame_index[cols.detail_code == cols.details.index(DRIFT_DETAIL)]
        alarmed = np.unique(feat.key[rows])
        bad[codes(alarmed, merged.keys)] = True
    sigma = np.where(bad, np.nan, merged.step_sigma_s)
    return replace(merged, step_sigma_s=sigma)

