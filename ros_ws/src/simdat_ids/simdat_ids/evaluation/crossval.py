"""Leave-one-capture-out on benign training segments: the held-out false-alarm proxy.

For each capture, the model is calibrated (``training.calibrate_segments``, as ``simdat ids
train --labels`` does) on the benign segments of the *other* captures and run over the
left-out capture's benign segment. Every frame there is benign and none of it is ever scored
(it is the training part of its capture), so every alert is a false positive and every alert
event a false event. This is the honest proxy for captures of other days the shipped model
has not seen, and the only place a profile switch may be selected on (issue 12).

False alarms alone would favour any wider threshold, so ``inject`` adds the other side: that
many frames are inserted into a copy of the left-out segment, each a copy of the previous
frame of an id the segment sends at least ``MIN_INJECT_FRAMES`` times (same id, DLC and
payload: a replayed value that only its timing gives away), at a uniformly random time; the
share of them any rule flags is the split's injection TPR. The insertions (and the
masquerades below) come from ``numpy.random.Generator`` streams seeded by ``seed`` and the
split's number, so the figures are reproducible; false positives and events are always
counted on the unaltered segment.
Replays show up as a second frame in a slot; ``masquerade`` measures the other timing case:
that many ids (sending at most every ``MASQUERADE_MAX_PERIOD_S``) each have their frames of
one ``MASQUERADE_S`` window moved by a third of their period (the ECU silenced, another
sender on another phase, the same payloads); the split reports how many of those frames are
flagged and in how many episodes at least one is.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from simdat_ids.detection.alerts import RULE_NAMES, AlertColumns
from simdat_ids.detection.detector import Detector
from simdat_ids.detection.events import alert_events
from simdat_ids.detection.frames import FrameBatch
from simdat_ids.detection.profile import Profile
from simdat_ids.detection.training import Segment, calibrate_segments
from simdat_ids.errors import InputError

MIN_INJECT_FRAMES = 20  # an id injected into is one the segment sends this often (periodic)
MASQUERADE_S = 1.0  # window of one masquerade episode [s]
MASQUERADE_MAX_PERIOD_S = 0.2  # masqueraded ids send at least 5 frames in the window


@dataclass(frozen=True)
class FalseEvent:
    """One false alert event on a held-out segment: rule, id, first alert time from the
    segment's first frame [s], duration [s], alerts, and the detail of its first alert."""

    rule: str
    arbitration_id: int
    start_s: float
    duration_s: float
    alerts: int
    detail: str


@dataclass(frozen=True)
class Split:
    """Figures of one left-out segment: per rule (and 'overall') false positives (frames)
    and false alert events; ``minutes`` is the segment's span."""

    held_out: str
    trained_on: tuple[str, ...]
    frames: int
    minutes: float
    false_positives: dict[str, int]
    false_events: dict[str, int]
    events: tuple[FalseEvent, ...]
    injected: int = 0
    injected_flagged: int = 0
    masqueraded: int = 0  # frames moved
    masqueraded_flagged: int = 0
    episodes: int = 0
    episodes_flagged: int = 0

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready dict."""
        return {'held_out': self.held_out, 'trained_on': list(self.trained_on),
                'frames': self.frames, 'minutes': self.minutes,
                'false_positives': self.false_positives, 'false_events': self.false_events,
                'events': [e.__dict__ for e in self.events], 'injected': self.injected,
                'injected_flagged': self.injected_flagged, 'masqueraded': self.masqueraded,
                'masqueraded_flagged': self.masqueraded_flagged, 'episodes': self.episodes,
                'episodes_flagged': self.episodes_flagged}


def _events(col: AlertColumns, seg: Segment, gap_s: float) -> list[FalseEvent]:
    batch = seg.frames
    ev = alert_events(col, batch.time_ns, batch.key, gap_s)
    first_detail = {}
    for row in range(len(col) - 1, -1, -1):  # first alert of each frame wins
        first_detail[int(col.frame_index[row])] = col.details[int(col.detail_code[row])]
    t0 = int(batch.time_ns[0])
    out = []
    for i in range(len(ev)):
        a, b = int(ev.first_index[i]), int(ev.last_index[i])
        out.append(FalseEvent(RULE_NAMES[col.rule], int(batch.arbitration_id[a]),
                              (int(batch.time_ns[a]) - t0) * 1e-9,
                              (int(batch.time_ns[b]) - int(batch.time_ns[a])) * 1e-9,
                              int(ev.alerts[i]), first_detail[a]))
    return out


def with_injections(batch: FrameBatch, count: int, rng: np.random.Generator
                    ) -> tuple[FrameBatch, np.ndarray]:
    """``batch`` with ``count`` replayed frames inserted (module doc) and the mask of them."""
    ids, n = np.unique(batch.key, return_counts=True)
    ids = ids[n >= MIN_INJECT_FRAMES]
    if count <= 0 or ids.shape[0] == 0 or len(batch) < 2:
        return batch, np.zeros(len(batch), bool)
    t0, t1 = int(batch.time_ns[0]), int(batch.time_ns[-1])
    times = np.sort(rng.integers(t0, t1, count, endpoint=True))
    keys = ids[rng.integers(0, ids.shape[0], count)]
    src = np.empty(count, np.int64)
    for i, (key, t) in enumerate(zip(keys.tolist(), times.tolist(), strict=True)):
        rows = batch.rows_of_key(key)
        j = int(np.searchsorted(batch.time_ns[rows], t, side='right')) - 1
        src[i] = rows[max(j, 0)]
    extra = batch.take(src)
    extra = FrameBatch(times.astype(batch.time_ns.dtype), extra.arbitration_id, extra.dlc,
                       extra.data, extra.is_extended)
    both = FrameBatch.concat([batch, extra])
    order = np.argsort(both.time_ns, kind='stable')
    mask = np.zeros(len(both), bool)
    mask[len(batch):] = True
    return both.take(order), mask[order]


def with_masquerades(batch: FrameBatch, count: int, rng: np.random.Generator
                     ) -> tuple[FrameBatch, np.ndarray, list[np.ndarray]]:
    """``batch`` with ``count`` ids masqueraded (module doc): the batch in time order, the
    mask of the moved frames and, per episode, their rows."""
    ids, n = np.unique(batch.key, return_counts=True)
    span_s = (int(batch.time_ns[-1]) - int(batch.time_ns[0])) * 1e-9 if len(batch) else 0.0
    fit = []
    for key, frames in zip(ids.tolist(), n.tolist(), strict=True):
        rows = batch.rows_of_key(key)
        if frames >= MIN_INJECT_FRAMES:
            period_s = float(np.median(np.diff(batch.time_ns[rows]))) * 1e-9
            if 0 < period_s <= MASQUERADE_MAX_PERIOD_S:
                fit.append((key, period_s))
    if count <= 0 or not fit or span_s <= MASQUERADE_S:
        return batch, np.zeros(len(batch), bool), []
    pick = rng.choice(len(fit), size=min(count, len(fit)), replace=False)
    time_ns = batch.time_ns.copy()
    moved = np.zeros(len(batch), bool)
    episodes = []
    for k in sorted(pick.tolist()):
        key, period_s = fit[k]
        start = int(batch.time_ns[0]) + round(rng.uniform(0, span_s - MASQUERADE_S) * 1e9)
        rows = batch.rows_of_key(key)
        rows = rows[(time_ns[rows] >= start) & (time_ns[rows] < start + MASQUERADE_S * 1e9)]
        time_ns[rows] += round(period_s / 3 * 1e9)
        moved[rows] = True
        episodes.append(rows)
    order = np.argsort(time_ns, kind='stable')
    where = np.empty(len(batch), np.int64)
    where[order] = np.arange(len(batch))
    out = FrameBatch(time_ns[order], batch.arbitration_id[order], batch.dlc[order],
                     batch.data[order], batch.is_extended[order])
    return out, moved[order], [where[r] for r in episodes]


def _flagged(profile: Profile, model: Any, batch: FrameBatch) -> np.ndarray:
    hit = np.zeros(len(batch), bool)
    for col in Detector(profile, model).detect_columns(batch):
        hit[col.frame_index] = True
    return hit


def leave_one_out(segments: Sequence[Segment], profile: Profile, inject: int = 0,
                  seed: int = 0, masquerade: int = 0) -> list[Split]:
    """One split per segment: trained on the others, run over it (module doc); ``inject``
    replayed frames and ``masquerade`` masqueraded ids per split measure detection."""
    if len(segments) < 2:
        raise InputError(f'leave-one-capture-out needs at least 2 captures, got '
                         f'{len(segments)}')
    out = []
    gap_s = profile.fit.event_gap_s
    for i, seg in enumerate(segments):
        rest = [s for j, s in enumerate(segments) if j != i]
        model = calibrate_segments(rest, profile)
        columns = Detector(profile, model).detect_columns(seg.frames)
        n = len(seg.frames)
        fp: dict[str, int] = {}
        fe: dict[str, int] = {}
        events: list[FalseEvent] = []
        hit = np.zeros(n, bool)
        for col in columns:
            name = RULE_NAMES[col.rule]
            mask = np.zeros(n, bool)
            mask[col.frame_index] = True
            hit |= mask
            found = _events(col, seg, gap_s)
            fp[name] = int(mask.sum())
            fe[name] = len(found)
            events.extend(found)
        fp['overall'] = int(hit.sum())
        fe['overall'] = len(events)
        span_s = (int(seg.frames.time_ns[-1]) - int(seg.frames.time_ns[0])) * 1e-9
        events.sort(key=lambda e: (e.start_s, e.rule, e.arbitration_id))
        flagged_injections = 0
        rng = np.random.Generator(np.random.PCG64([seed, i]))
        attacked, mask = with_injections(seg.frames, inject, rng)
        if mask.any():
            flagged_injections = int((_flagged(profile, model, attacked) & mask).sum())
        moved_batch, moved, episodes = with_masquerades(
            seg.frames, masquerade, np.random.Generator(np.random.PCG64([seed, i, 1])))
        hit_m = _flagged(profile, model, moved_batch) if moved.any() else moved
        out.append(Split(seg.source, tuple(s.source for s in rest), n, span_s / 60, fp, fe,
                         tuple(events), int(mask.sum()), flagged_injections,
                         int(moved.sum()), int((hit_m & moved).sum()), len(episodes),
                         sum(int(hit_m[r].any()) for r in episodes)))
    return out


def summary(splits: Sequence[Split]) -> dict[str, Any]:
    """All splits together: frames, minutes, FP, FPR, false events and events per 10 min,
    injected frames, how many were flagged and their share (NaN without injections), the
    same for masqueraded frames, and masquerade episodes with a flagged frame."""
    frames = sum(s.frames for s in splits)
    minutes = sum(s.minutes for s in splits)
    fp = sum(s.false_positives['overall'] for s in splits)
    fe = sum(s.false_events['overall'] for s in splits)
    injected = sum(s.injected for s in splits)
    caught = sum(s.injected_flagged for s in splits)
    moved = sum(s.masqueraded for s in splits)
    moved_caught = sum(s.masqueraded_flagged for s in splits)
    episodes = sum(s.episodes for s in splits)
    episodes_caught = sum(s.episodes_flagged for s in splits)
    return {'frames': frames, 'minutes': minutes, 'false_positives': fp,
            'fpr': fp / frames if frames else float('nan'), 'false_events': fe,
            'false_events_per_10_min': fe / minutes * 10 if minutes > 0 else float('nan'),
            'injected': injected, 'injected_flagged': caught,
            'injection_tpr': caught / injected if injected else float('nan'),
            'masqueraded': moved, 'masqueraded_flagged': moved_caught,
            'masquerade_tpr': moved_caught / moved if moved else float('nan'),
            'episodes': episodes, 'episodes_flagged': episodes_caught}
