"""How far the clock-offset tolerances miss on a capture left out of training (ROAD benign starts).

The leave-one-capture-out splits of ``simdat ids crossval ../shared/data/road``: trained on
the benign starts of two captures, tracked over the third's benign start (training data only,
never a scored window). Prints per left-out capture the checked ids whose grid offsets leave
their tolerances there, each with its period, early/late tolerance and the extra tolerance
[ms] that its worst frame would have needed. This is the evidence for what a tolerance margin
would have to be to carry over between captures (issue 12, closing note of ids-honest).
Then, for the 200 replays ``simdat ids crossval --inject 200`` inserts there (seed 0), how
many are flagged on ids with a checked grid and on ids without one.

Run: bash -c '. tools/env.sh && python bench/crossval_margins.py'
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from common import ROAD_PROFILE, road_benign_starts

from simdat_ids.detection.detector import Detector
from simdat_ids.detection.profile import load_profile
from simdat_ids.detection.training import calibrate_segments
from simdat_ids.evaluation.crossval import with_injections
from simdat_ids.rules import clock_offset
from simdat_ids.rules.features import Features, codes


def main() -> int:
    """Print the per-id tolerance shortfalls of each split."""
    found = road_benign_starts()
    if found is None:
        return 1
    logs, segments = found
    profile = load_profile(ROAD_PROFILE)
    for held, log in enumerate(logs):
        rest = [s for j, s in enumerate(segments) if j != held]
        model = calibrate_segments(rest, profile)
        grid = model.clock_offset
        assert grid is not None
        feat = Features.of(segments[held].frames)
        code = codes(feat.key, grid.keys)
        safe = np.maximum(code, 0)
        checked = (code >= 0) & grid.periodic[safe]
        off = clock_offset.grid_offsets(feat.time_ns, np.where(checked, code, -1),
                                        grid.period_s, grid.block_s)
        need = np.maximum(np.maximum(-off - grid.early_tol_s[safe], off - grid.late_tol_s[safe]),
                          0.0)
        rows = []
        for c in np.unique(code[checked]).tolist():
            worst = float(np.nanmax(np.where(code == c, need, np.nan)))
            if worst > 0:
                rows.append((worst, c))
        rows.sort(reverse=True)
        cells = ', '.join(
            f'0x{int(grid.keys[c]):X} (period {grid.period_s[c] * 1e3:.0f} ms, tolerance '
            f'-{grid.early_tol_s[c] * 1e3:.1f}/+{grid.late_tol_s[c] * 1e3:.1f} ms): '
            f'+{w * 1e3:.2f} ms' for w, c in rows) or 'none'
        print(f'left out {Path(log).stem} ({int(grid.periodic.sum())} checked grids): {cells}')
        rng = np.random.Generator(np.random.PCG64([0, held]))  # as crossval --seed 0
        batch, mask = with_injections(segments[held].frames, 200, rng)
        hit = np.zeros(len(batch), bool)
        for col in Detector(profile, model).detect_columns(batch):
            hit[col.frame_index] = True
        c = codes(batch.key, grid.keys)
        on_grid = (c >= 0) & grid.periodic[np.maximum(c, 0)]
        print(f'  replays flagged: on ids with a grid {int((hit & mask & on_grid).sum())}/'
              f'{int((mask & on_grid).sum())}, on ids without one '
              f'{int((hit & mask & ~on_grid).sum())}/{int((mask & ~on_grid).sum())}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
