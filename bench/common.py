"""What several bench scripts share: the repository root, the shared real-data folder, the ROAD
benign starts and the best-of-N timing."""

from __future__ import annotations

import time
from pathlib import Path
from typing import TYPE_CHECKING, Callable

if TYPE_CHECKING:
    from simdat_ids.detection.training import Segment

ROOT = Path(__file__).resolve().parents[1]
ROAD_PROFILE = ROOT / 'ros_ws/src/simdat_ids/simdat_ids/config/road_profile.yaml'


def shared_data(name: str = 'road') -> Path:
    """``../shared/data/<name>`` beside the repository, or beside any folder above it (a git
    worktree such as /work/wt/NAME finds /work/shared); the repository's own when none has it
    (the caller reports the data as absent)."""
    for parent in (ROOT, *ROOT.parents):
        candidate = parent.parent / 'shared' / 'data' / name
        if candidate.is_dir():
            return candidate
    return ROOT.parent / 'shared' / 'data' / name


def road_benign_starts() -> tuple[list[Path], list[Segment]] | None:
    """The shared ROAD captures (sorted) and their benign starts before each injection, the
    training segments of ``simdat ids crossval``; None (after saying so) when the data is
    absent."""
    from simdat_ids.cli.train import benign_start

    road = shared_data('road')
    if not (road / 'metadata.json').is_file():
        print(f'ROAD data not found at {road}')
        return None
    logs = sorted(road.glob('*_attack_1.log'))
    return logs, [benign_start(p, road / 'metadata.json', None) for p in logs]


def best_times(work: Callable[[], object], repeats: int) -> tuple[float, float]:
    """The shortest wall time and the shortest CPU time [s] of ``repeats`` calls of ``work``."""
    wall = cpu = float('inf')
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        work()
        wall = min(wall, time.perf_counter() - t0)
        cpu = min(cpu, time.process_time() - c0)
    return wall, cpu
