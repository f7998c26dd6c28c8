"""Where the supervisor's tick time goes: wall seconds per phase of REQUEST -> COMMIT.

A diagnostic for benchmarks (``bench/lockstep.py``), never recorded: the clock is injected by
the caller (``time.perf_counter``), so the core reads no clock of its own. Phases of tick k:

- ``backend``: the scenario backend steps the world to tick k;
- ``send``: the requests are built, converted and sent (REQUEST(k));
- ``write``: COMMIT(k - 1)'s recording and observer topics, run while the clients compute;
- ``wait``: the rest of the time until every Ack(c, k) is in (the clients' compute and the
  transport's latency, beyond what ``write`` overlapped);
- ``commit``: the ack check, bus arbitration and ordering of COMMIT(k).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

PHASES = ('backend', 'send', 'wait', 'write', 'commit')


@dataclass
class TickPhases:
    """Accumulated wall seconds per phase over ``ticks`` ticks (``clock`` returns seconds)."""

    clock: Callable[[], float]
    seconds: dict[str, float] = field(default_factory=lambda: dict.fromkeys(PHASES, 0.0))
    ticks: int = 0

    def add(self, phase: str, seconds: float) -> None:
        """Add ``seconds`` of wall time to ``phase`` (one of PHASES)."""
        self.seconds[phase] += seconds

    def per_tick_ms(self) -> dict[str, float]:
        """Mean milliseconds per tick of every phase (zeros before the first tick)."""
        return {name: 1000.0 * value / max(1, self.ticks) for name, value in self.seconds.items()}
