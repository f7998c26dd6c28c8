"""Offline IDS throughput on each ROAD capture, previous and new rule sets in the same run.

Rule sets: 'paper' = road_profile_paper.yaml trained on the capture's benign start (the rules
before issue 12); 'new' = road_profile.yaml with the shipped road_model.json (clock-offset
periodicity, tail thresholds). Detection only (the log is read once, outside the timing);
best of REPEATS, wall time and (the machine is shared) CPU time of this process. Prints
figures only (``--json``: also one JSON line).

Run: bash -c '. tools/env.sh && python bench/ids.py [--json]'
"""

from __future__ import annotations

import json
import sys
import time
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
from common import best_times, shared_data

from simdat_ids.detection.detector import Detector
from simdat_ids.detection.model import Model, calibrate
from simdat_ids.detection.profile import load_profile
from simdat_ids.evaluation.log_reader import read_log
from simdat_ids.evaluation.scoring import road_attack

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / 'ros_ws/src/simdat_ids/simdat_ids/config'
REPEATS = 5


def measure_all(road: Path) -> dict[str, dict[str, Any]]:
    """Per capture and rule set: frames, read and detect time [s], frames/s, x real time."""
    paper = load_profile(CONFIG / 'road_profile_paper.yaml')
    new = load_profile(CONFIG / 'road_profile.yaml')
    shipped = Model.load(CONFIG / 'road_model.json')
    out: dict[str, dict[str, Any]] = {}
    for log in sorted(road.glob('*_attack_1.log')):
        t0 = time.perf_counter()
        batch, report = read_log(log)
        read_s = time.perf_counter() - t0
        attack = road_attack(road / 'metadata.json', log)
        rel = (batch.time_ns - report.first_time_ns) * 1e-9
        own = calibrate(batch.take(np.nonzero(rel < attack.interval_s[0])[0]), paper)
        capture_fps = len(batch) / ((batch.time_ns[-1] - batch.time_ns[0]) * 1e-9)
        for name, detector in (('paper', Detector(paper, own)), ('new', Detector(new, shipped))):
            best, cpu = best_times(partial(detector.detect_columns, batch), REPEATS)
            fps = len(batch) / best
            out[f'{log.stem} {name}'] = {
                'capture': log.name, 'rules': name, 'frames': len(batch), 'read_s': read_s,
                'detect_s': best, 'frames_per_s': fps, 'x_real_time': fps / capture_fps,
                'cpu_frames_per_s': len(batch) / cpu}
    return out


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    road = shared_data('road')
    if not (road / 'metadata.json').exists():
        print(f'ROAD data not found at {road}; nothing to measure')
        return 0
    rows = measure_all(road)
    print(f'{"capture":<30} {"rules":<6} {"frames":>7} {"read_s":>7} {"detect_s":>8}'
          f' {"frames/s":>11} {"x real time":>11} {"CPU frames/s":>12}')
    for r in rows.values():
        print(f'{r["capture"]:<30} {r["rules"]:<6} {r["frames"]:>7} {r["read_s"]:>7.3f}'
              f' {r["detect_s"]:>8.4f} {r["frames_per_s"]:>11,.0f} {r["x_real_time"]:>11,.0f}'
              f' {r["cpu_frames_per_s"]:>12,.0f}')
    if '--json' in args:
        print(json.dumps({'bench': 'ids', 'repeats': REPEATS, 'captures': rows},
                         sort_keys=True))
    return 0


if __name__ == '__main__':
    sys.exit(main())
