"""A fitted figure with what it was fitted on: the frames (time range, count), the method and
its uncertainty. Every number ``simdat identify`` writes is one of these."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Fitted:
    """``value`` +- ``uncertainty`` (one standard error, same unit), fitted by ``method`` on
    ``samples`` samples taken from frames between ``first_s`` and ``last_s`` [s from the
    log's first frame]."""

    value: float
    uncertainty: float
    samples: int
    first_s: float
    last_s: float
    method: str
    unit: str = ''

    def to_json(self, digits: int = 6) -> dict[str, Any]:
        """A JSON-able mapping with rounded floats (the provenance the YAMLs carry)."""
        def r(x: float) -> float | None:
            return None if not math.isfinite(x) else float(f'{x:.{digits}g}')
        return {'value': r(self.value), 'uncertainty': r(self.uncertainty),
                'samples': self.samples, 'frames_s': [r(self.first_s), r(self.last_s)],
                'method': self.method, **({'unit': self.unit} if self.unit else {})}

    def text(self) -> str:
        """``value +- uncertainty unit (n samples, a-b s, method)`` for the provenance keys."""
        return (f'{self.value:.6g} +- {self.uncertainty:.2g}{" " + self.unit if self.unit else ""}'
                f' ({self.samples} samples, {self.first_s:.2f}-{self.last_s:.2f} s, '
                f'{self.method})')
