"""Alerts: a frozen record per alert and a columnar form the vectorised rules produce."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

# Mirrors of simdat_msgs/msg/IdsAlert.msg constants.
RULE_PERIODICITY = 0
RULE_RANGE = 1
RULE_BURST = 2
RULE_KINEMATIC = 3
RULE_SECOC = 4
RULE_INTEGRITY = 5
RULE_NAMES = {
    RULE_PERIODICITY: 'periodicity',
    RULE_RANGE: 'range',
    RULE_BURST: 'burst',
    RULE_KINEMATIC: 'kinematic',
    RULE_SECOC: 'secoc',
    RULE_INTEGRITY: 'integrity',
}
SEVERITY_LOW = 0
SEVERITY_MEDIUM = 1
SEVERITY_HIGH = 2


@dataclass(frozen=True, slots=True)
class Alert:
    """One alert; ``residual`` and ``threshold`` are in the rule's unit named in ``detail``."""

    rule: int
    arbitration_id: int
    frame_index: int
    time_ns: int
    residual: float
    threshold: float
    severity: int
    detail: str


@dataclass(frozen=True, eq=False)
class AlertColumns:
    """Alerts of one rule as arrays; ``detail_code`` indexes ``details``."""

    rule: int
    frame_index: np.ndarray
    residual: np.ndarray
    threshold: np.ndarray
    severity: np.ndarray
    detail_code: np.ndarray
    details: tuple[str, ...]

    def __len__(self) -> int:
        return int(self.frame_index.shape[0])


class AlertBuilder:
    """Collects the alerts of one rule check by check, then freezes them."""

    def __init__(self, rule: int) -> None:
        self.rule = rule
        self._parts: list[tuple[np.ndarray, ...]] = []
        self._details: list[str] = []

    def add(
        self,
        frame_index: np.ndarray,
        residual: np.ndarray,
        threshold: np.ndarray | float,
        severity: int,
        detail: str,
    ) -> None:
        """Add the alerts of one check: frame rows, residuals, thresholds, severity and detail."""
        n = frame_index.shape[0]
        if n == 0:
            return
        if detail not in self._details:
            self._details.append(detail)
        code = self._details.index(detail)
        self._parts.append(
            (
                frame_index.astype(np.int64),
                np.broadcast_to(np.asarray(residual, np.float64), (n,)),
                np.broadcast_to(np.asarray(threshold, np.float64), (n,)),
                np.full(n, severity, np.uint8),
                np.full(n, code, np.int32),
            )
        )

    def build(self) -> AlertColumns:
        """The collected alerts as columns, ordered by frame then by check."""
        if not self._parts:
            empty_i = np.zeros(0, np.int64)
            empty_f = np.zeros(0, np.float64)
            return AlertColumns(
                self.rule, empty_i, empty_f, empty_f, np.zeros(0, np.uint8),
                np.zeros(0, np.int32), (),
            )
        cols = [np.concatenate([p[k] for p in self._parts]) for k in range(5)]
        # Deterministic order: by frame, then by check order.
        order = np.lexsort((cols[4], cols[0]))
        frame_index, residual, threshold, severity, detail_code = (c[order] for c in cols)
        return AlertColumns(self.rule, frame_index, residual, threshold, severity, detail_code,
                            tuple(self._details))


def to_alerts(
    columns: Sequence[AlertColumns],
    time_ns: np.ndarray,
    arbitration_id: np.ndarray,
    index_offset: int = 0,
) -> list[Alert]:
    """Flatten rule columns into Alert records sorted by (frame, rule, detail)."""
    alerts = [
        Alert(
            rule=col.rule,
            arbitration_id=int(arbitration_id[i]),
            frame_index=int(i) + index_offset,
            time_ns=int(time_ns[i]),
            residual=float(r),
            threshold=float(t),
            severity=int(s),
            detail=col.details[c],
        )
        for col in columns
        for i, r, t, s, c in zip(
            col.frame_index.tolist(), col.residual.tolist(), col.threshold.tolist(),
            col.severity.tolist(), col.detail_code.tolist(), strict=True)
    ]
    alerts.sort(key=lambda a: (a.frame_index, a.rule, a.detail))
    return alerts
