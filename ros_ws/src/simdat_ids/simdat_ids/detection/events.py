"""Alert events: consecutive alerts of one rule on one id, merged into one.

Alerts of a rule on an id belong to the same event while each follows the previous one by at
most ``gap_s``, or is the id's next frame after it (hysteresis: an event ends only once the id
has sent a frame without an alert and ``gap_s`` has passed). The second clause is the issue's
definition, "consecutive alerts of one rule on one id": an id sending every 1 s or slower that
is alerted on every frame raises one event, not one per frame. A driver or an operator is
told about events, not frames, so the false-alarm budget of a deployed IDS is counted in
events (issue 12: at most one false event per 10 minutes).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from simdat_ids.detection.alerts import AlertColumns


@dataclass(frozen=True, eq=False)
class AlertEvents:
    """The events of one rule: per event its id key, first/last frame index and alert count;
    ``frames`` are the alerted frames and ``event_of_frame`` their event."""

    rule: int
    key: np.ndarray
    first_index: np.ndarray
    last_index: np.ndarray
    alerts: np.ndarray
    frames: np.ndarray
    event_of_frame: np.ndarray

    def __len__(self) -> int:
        return int(self.key.shape[0])

    def positive(self, label: np.ndarray) -> np.ndarray:
        """Per event: whether any of its alerted frames is labelled positive."""
        out = np.zeros(len(self), bool)
        np.logical_or.at(out, self.event_of_frame, label[self.frames])
        return out


def rank_in_key(key: np.ndarray) -> np.ndarray:
    """Per frame (in stream order): how many earlier frames share its id key."""
    order = np.argsort(key, kind='stable')
    sk = key[order]
    start = np.ones(sk.shape[0], bool)
    start[1:] = sk[1:] != sk[:-1]
    first = np.maximum.accumulate(np.where(start, np.arange(sk.shape[0]), 0))
    rank = np.empty(key.shape[0], np.int64)
    rank[order] = np.arange(sk.shape[0]) - first
    return rank


def alert_events(column: AlertColumns, time_ns: np.ndarray, key: np.ndarray, gap_s: float,
                 within: np.ndarray | None = None) -> AlertEvents:
    """Events of one rule's alerts (module doc; frames in stream order, ``key`` their id
    keys); only alerted frames where ``within`` is true count."""
    frames = np.unique(column.frame_index)
    if within is not None:
        frames = frames[within[frames]]
    k = key[frames]
    t = time_ns[frames]
    order = np.lexsort((t, k))
    frames, k, t = frames[order], k[order], t[order]
    gap_ns = int(round(gap_s * 1e9))
    start = np.ones(frames.shape[0], bool)
    if frames.shape[0] > 1:
        rank = rank_in_key(key)[frames]
        apart = (t[1:] - t[:-1] > gap_ns) & (rank[1:] - rank[:-1] != 1)
        start[1:] = (k[1:] != k[:-1]) | apart
    event = np.cumsum(start) - 1
    n = int(start.sum())
    first = frames[start]
    last = np.zeros(n, np.int64)
    last[event] = frames  # frames are time-ordered within an event: the last write wins
    counts = np.bincount(event, minlength=n) if n else np.zeros(0, np.int64)
    return AlertEvents(column.rule, k[start], first, last, counts, frames, event)
