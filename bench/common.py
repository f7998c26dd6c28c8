"""What several bench scripts share: the repository root, the shared real-data folder and the
best-of-N timing."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Callable

ROOT = Path(__file__).resolve().parents[1]


def shared_data(name: str = 'road') -> Path:
    """``../shared/data/<name>`` beside the repository, or beside any folder above it (a git
    worktree such as /work/wt/NAME finds /work/shared); the repository's own when none has it
    (the caller reports the data as absent)."""
    for parent in (ROOT, *ROOT.parents):
        candidate = parent.parent / 'shared' / 'data' / name
        if candidate.is_dir():
            return candidate
    return ROOT.parent / 'shared' / 'data' / name


def best_times(work: Callable[[], object], repeats: int) -> tuple[float, float]:
    """The shortest wall time and the shortest CPU time [s] of ``repeats`` calls of ``work``."""
    wall = cpu = float('inf')
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        work()
        wall = min(wall, time.perf_counter() - t0)
        cpu = min(cpu, time.process_time() - c0)
    return wall, cpu
