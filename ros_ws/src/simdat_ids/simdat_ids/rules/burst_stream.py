"""Burst frame by frame (the streaming path of ``burst.check``): sliding-window counts of
each id's frames and of novel frames, kept as the window's frame times.
"""

from __future__ import annotations

from collections import deque

from simdat_ids.detection.alerts import RULE_BURST, SEVERITY_HIGH, SEVERITY_MEDIUM
from simdat_ids.rules.burst import BurstModel
from simdat_ids.rules.frame_view import FrameView
from simdat_ids.rules.periodicity import PeriodicityModel
from simdat_ids.rules.periodicity_stream import AlertRow


class BurstStream:
    """Window counts per frame; ``tail`` selects the new rule set (burst module doc)."""

    def __init__(self, model: BurstModel, periodic: PeriodicityModel, tail: bool) -> None:
        self._known = {k: c for c, k in enumerate(model.keys.tolist())}
        self._limit = model.id_count_max.tolist()
        self._unknown_limit = int(model.unknown_id_count_max)
        self._novel_max = int(model.novel_count_max)
        self._slow = model.slow.tolist()
        self._tail = tail
        self._w_ns = int(round(model.window_s * 1e9))
        # With tail, periodic ids are the clock-offset rule's, not counted here.
        self._uncounted = ({k for k, ok in zip(periodic.keys.tolist(), periodic.periodic.tolist(),
                                               strict=True) if ok} if tail else set())
        self._times: dict[int, deque[int]] = {}
        self._novel: deque[int] = deque()

    def frame(self, f: FrameView, out: list[AlertRow]) -> None:
        """The alerts of frame ``f``."""
        c = self._known.get(f.key, -1)
        t, w_ns = f.t, self._w_ns
        if f.key not in self._uncounted:
            times = self._times.get(f.key)
            if times is None:
                times = self._times[f.key] = deque()
            while times and times[0] <= t - w_ns:
                times.popleft()
            times.append(t)
            limit = self._limit[c] if c >= 0 else self._unknown_limit
            if len(times) > limit:
                out.append((f.row, RULE_BURST, 'id frame count per window [1]',
                            float(len(times)), float(limit), SEVERITY_HIGH))
        countable = c < 0 if self._tail else (c < 0 or not self._slow[c])
        if not countable:
            return
        prev = f.prev
        if (c < 0) if prev is None else (t - prev.t >= w_ns):
            novel = self._novel
            while novel and novel[0] <= t - w_ns:
                novel.popleft()
            novel.append(t)
            if len(novel) > self._novel_max:
                out.append((f.row, RULE_BURST, 'novel ids per window [1]', float(len(novel)),
                            float(self._novel_max), SEVERITY_MEDIUM))
