"""Inter-arrival-time detector after Song, Kim & Kim, ICOIN 2016 ("Intrusion detection system
based on the analysis of time intervals of CAN messages for in-vehicle network").

The paper's observation: an injected frame of a periodic id arrives between two genuine ones,
so the interval since the id's previous frame shrinks (to about half the period or less when
frames are injected at the id's rate or faster). Per id it learns the normal interval from
benign traffic and flags a frame whose interval is much shorter.

Here the score of a frame is ``period / interval`` (1 for a frame on schedule; 2 for one at
half the period). Fitted per id on the benign segments (``fit``): ``period`` = the mean
benign interval, threshold = the larger of the paper's rule (``min_ratio`` = 2: an interval
under half the normal one) and the largest ratio seen in the benign segments (no alert on
training traffic). Ids seen fewer than ``min_intervals`` times in training are not judged by
timing; an id never seen in training scores :data:`UNKNOWN_SCORE` (a white-list, which the
paper's method implies: it only knows the ids it learned). Fitted on no frames at all, it
never alerts.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from simdat_ids.detection.alerts import SEVERITY_MEDIUM
from simdat_ids.detection.frames import FrameBatch, last_index_per_key, previous_same_key
from simdat_ids.plugins.interface import DetectorAlert
from simdat_ids.rules.features import codes

UNKNOWN_SCORE = 1e6
"""Score of a frame whose id was not in the training traffic."""
RULE_INTERVAL = 0
RULE_UNKNOWN_ID = 1


class IntervalDetector:
    """Song et al. 2016: flag frames whose interval since the id's last frame is too short.

    ``min_ratio``: the paper's rule, interval < period / 2 (ratio 2.0). ``min_intervals``:
    benign intervals an id needs to be judged. ``flag_unknown_ids``: alert on ids not seen in
    training.
    """

    def __init__(self, min_ratio: float = 2.0, min_intervals: int = 5,
                 flag_unknown_ids: bool = True) -> None:
        if not min_ratio > 1.0:
            raise ValueError(f'min_ratio must be > 1, got {min_ratio}')
        self.min_ratio = float(min_ratio)
        self.min_intervals = int(min_intervals)
        self.flag_unknown_ids = bool(flag_unknown_ids)
        self.last_scores: np.ndarray | None = None
        self.fit([])

    def fit(self, segments: Sequence[FrameBatch]) -> None:
        """Per id: mean benign interval [ns] and the ratio threshold (module docstring).

        Arrays have one slot per learned id plus a last one for every unknown id."""
        parts_k, parts_dt = [np.zeros(0, np.int64)], [np.zeros(0)]
        for batch in segments:
            prev = previous_same_key(batch.key)
            has = prev >= 0
            parts_k.append(batch.key[has])
            parts_dt.append((batch.time_ns[has] - batch.time_ns[prev[has]]).astype(np.float64))
        self.keys = np.unique(np.concatenate([np.zeros(0, np.int64)]
                                             + [b.key for b in segments]))
        n = self.keys.shape[0]
        k, dt = np.concatenate(parts_k), np.concatenate(parts_dt)
        pos = codes(k, self.keys)
        count = np.bincount(pos, minlength=n + 1)
        total = np.bincount(pos, weights=dt, minlength=n + 1)
        self.period_ns = np.where(count > 0, total / np.maximum(count, 1), 0.0)
        self.judged = (count >= self.min_intervals) & (self.period_ns > 0)
        ratio = self.period_ns[pos] / np.maximum(dt, 1.0)
        worst = np.zeros(n + 1)
        np.maximum.at(worst, pos, ratio)
        self.threshold = np.maximum(self.min_ratio, worst)
        self.period_ns[n], self.judged[n], self.threshold[n] = 0.0, False, 1.0
        self._last_ns = np.full(n + 1, -1, np.int64)

    def reset(self, seed: int, tick_period_ns: int) -> None:
        """Forget the last frame times (the learned periods stay)."""
        del seed, tick_period_ns  # deterministic without randomness; time comes with frames
        self._last_ns = np.full(self.keys.shape[0] + 1, -1, np.int64)

    def scores(self, frames: FrameBatch) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per frame: score, threshold and whether its id is known; updates the last frame
        time of every id."""
        key, t = frames.key, frames.time_ns
        n = self.keys.shape[0]
        pos = codes(key, self.keys)
        known = pos >= 0
        p = np.where(known, pos, n)
        prev = previous_same_key(key)
        prev_ns = np.where(prev >= 0, t[np.maximum(prev, 0)], self._last_ns[p])
        judged = known & (prev_ns >= 0) & self.judged[p]
        dt = np.maximum((t - prev_ns).astype(np.float64), 1.0)
        score = np.where(judged, self.period_ns[p] / dt, 0.0)
        if self.flag_unknown_ids and n:  # unfitted (no training frames): no white-list
            score = np.where(known, score, UNKNOWN_SCORE)
        last = last_index_per_key(key)
        last = last[known[last]]
        self._last_ns[p[last]] = t[last]
        return score, self.threshold[p], known

    def feed(self, frames: FrameBatch, tick: int) -> list[DetectorAlert]:
        """Frames of one tick -> alerts on those that came too early (or have unknown ids)."""
        del tick
        score, threshold, known = self.scores(frames)
        self.last_scores = score
        return [DetectorAlert.on_frame(
                    frames, i, score[i], threshold[i],
                    RULE_INTERVAL if known[i] else RULE_UNKNOWN_ID, SEVERITY_MEDIUM,
                    'period / interval [1]' if known[i] else 'id not in training [1]')
                for i in np.nonzero(score > threshold)[0].tolist()]
