"""The clock-drift check (fit.clock_drift) on the ROAD benign starts, leave one capture out.

For each shared ROAD capture, the model is trained (``calibrate_segments``, as ``simdat ids
train --labels`` does, with ``fit.clock_drift: true``) on the benign starts of the other
captures, then run over the left-out capture's benign start (training data only, never a
scored window). Prints per left-out capture the ids the drift check kept and the drift
alarms it raised there, by id (a false alarm each: these frames are benign). This is the
evidence behind the shipped profile's ``clock_drift: false``.

Run: bash -c '. tools/env.sh && python bench/clock_drift.py'
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
from common import shared_data

from simdat_ids.cli.train import benign_start
from simdat_ids.detection.detector import Detector
from simdat_ids.detection.profile import load_profile
from simdat_ids.detection.training import DRIFT_DETAIL, calibrate_segments

ROOT = Path(__file__).resolve().parents[1]
PROFILE = ROOT / 'ros_ws/src/simdat_ids/simdat_ids/config/road_profile.yaml'


def main() -> int:
    """Print the leave-one-capture-out drift alarms."""
    road = shared_data('road')
    base = load_profile(PROFILE)
    profile = replace(base, fit=replace(base.fit, clock_drift=True))
    logs = sorted(road.glob('*_attack_1.log'))
    segments = [benign_start(p, road / 'metadata.json', None) for p in logs]
    for i, seg in enumerate(segments):
        model = calibrate_segments([s for j, s in enumerate(segments) if j != i], profile)
        grid = model.clock_offset
        assert grid is not None
        checked = 0 if grid.step_sigma_s is None else int(np.isfinite(grid.step_sigma_s).sum())
        timing = Detector(profile, model).detect_columns(seg.frames)[0]
        rows = np.zeros(0, np.int64)
        if DRIFT_DETAIL in timing.details:
            rows = timing.frame_index[timing.detail_code == timing.details.index(DRIFT_DETAIL)]
        ids, counts = np.unique(seg.frames.arbitration_id[rows], return_counts=True)
        span_s = (seg.frames.time_ns[-1] - seg.frames.time_ns[0]) * 1e-9
        alarms = ', '.join(f'0x{a:X}: {n}' for a, n in zip(ids.tolist(), counts.tolist(),
                                                           strict=True)) or 'none'
        print(f'left out {logs[i].stem} (benign start, {len(seg.frames)} frames, {span_s:.1f} s):'
              f' drift-checked ids {checked} of {int(grid.periodic.sum())} grids; drift alarms'
              f' (frames by id): {alarms}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
