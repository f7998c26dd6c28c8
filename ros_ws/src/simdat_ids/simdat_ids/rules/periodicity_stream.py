"""Periodicity frame by frame (the streaming path of ``periodicity.check``): the gap to the
previous frame of the same id against the learned period and tolerances; unknown ids.

With clock-offset periodicity only the unknown-id part runs here; the grids are the
``clock_offset.GridTracker``'s, fed the known periodic frames of each batch.
"""

from __future__ import annotations

from simdat_ids.detection.alerts import (
    RULE_PERIODICITY,
    SEVERITY_HIGH,
    SEVERITY_LOW,
    SEVERITY_MEDIUM,
)
from simdat_ids.rules.frame_view import FrameView
from simdat_ids.rules.periodicity import PeriodicityModel

AlertRow = tuple[int, int, str, float, float, int]
"""(row, rule, detail, residual, threshold, severity) of one per-frame alert."""


class PeriodicityStream:
    """Inter-arrival checks per frame; ``codes`` maps id keys to the model's (or the clock
    model's, for unknown ids only with ``gaps`` False) rows."""

    def __init__(self, model: PeriodicityModel, known: dict[int, int], gaps: bool) -> None:
        self._known = known
        self._gaps = gaps
        self._period = model.period_s.tolist()
        self._early = model.early_tol_s.tolist()
        self._late = model.late_tol_s.tolist()
        self._periodic = model.periodic.tolist()

    def frame(self, f: FrameView, out: list[AlertRow]) -> None:
        """The alerts of frame ``f``."""
        c = self._known.get(f.key, -1)
        if c < 0:
            out.append((f.row, RULE_PERIODICITY, 'unknown id', 1.0, 0.0, SEVERITY_HIGH))
            return
        prev = f.prev
        if not self._gaps or prev is None or not self._periodic[c]:
            return
        gap = (f.t - prev.t) * 1e-9
        period = self._period[c]
        early = period - gap
        if early > self._early[c]:
            out.append((f.row, RULE_PERIODICITY, 'early frame [s]', early, self._early[c],
                        SEVERITY_MEDIUM))
        late = gap - period
        if late > self._late[c]:
            out.append((f.row, RULE_PERIODICITY, 'late frame [s]', late, self._late[c],
                        SEVERITY_LOW))
