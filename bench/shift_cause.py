"""Cost of the engine coupling's shift cause (rules/shift_cause.py), with and without it.

Workload: a simulated RAV4 drive (simdat_vehicle/config/rav4_scenario.yaml, in-process, seed
3, 60 s), the shipped rav4_profile.yaml (shift cause on GAS_PEDAL.GAS_PEDAL and ETQREAL) and
the same profile without ``shift_cause``; each model fitted on the drive's first 30 s. Figures
(best of ``--repeats``, wall and CPU time of this process; the machine may be shared):

- offline: frames/s of one ``Detector.detect_columns`` over the whole drive;
- streaming: us/frame of the per-frame streaming detector fed 20 ms slices
  (bench/ids_stream.py's ``measure``), and the CPU us/tick of the kinematic rule's per-frame
  entry points (``rule_breakdown``).

Prints a table and, with ``--json``, one JSON line.
Run: bash -c '. tools/env.sh && python bench/shift_cause.py [--json] [--repeats N]'
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import warnings
from dataclasses import replace
from functools import partial
from pathlib import Path

import numpy as np
from common import ROOT, best_times
from ids_stream import measure, rule_breakdown

from simdat_ids.detection.detector import Detector
from simdat_ids.detection.frames import FrameBatch
from simdat_ids.detection.ids_client import packaged
from simdat_ids.detection.model import calibrate
from simdat_ids.detection.profile import Profile, load_profile
from simdat_ids.evaluation.sim_run import read_run
from simdat_supervisor import cli

DRIVE = ROOT / 'ros_ws/src/simdat_vehicle/simdat_vehicle/config/rav4_scenario.yaml'
TRAIN_UNTIL_NS = 30_000_000_000
TICK_NS = 20_000_000


def _drive() -> FrameBatch:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / 'run'
        code = cli.main(['run', '--scenario', str(DRIVE), '--mode', 'inprocess', '--duration',
                         '60', '--seed', '3', '--clients', 'brake,bus,powertrain,sensor',
                         '--out', str(out), '--quiet'])
        if code != 0:
            raise SystemExit(f'simdat run failed ({code})')
        return read_run(out).frames


def _slices(batch: FrameBatch) -> list[FrameBatch]:
    t = batch.time_ns - batch.time_ns[0]
    edges = np.searchsorted(t, np.arange(0, int(t[-1]) + TICK_NS, TICK_NS), side='left')
    edges = np.append(edges, len(batch))
    return [batch.take(slice(int(a), int(b))) for a, b in zip(edges[:-1], edges[1:],
                                                              strict=True)]


def _offline(detector: Detector, batch: FrameBatch, repeats: int) -> tuple[float, float]:
    best, cpu = best_times(partial(detector.detect_columns, batch), repeats)
    return len(batch) / best, len(batch) / cpu


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--repeats', type=int, default=5)
    parser.add_argument('--json', action='store_true', help='also print one JSON line')
    args = parser.parse_args(argv)
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')  # the DBC's skipped PCS_HUD message, said elsewhere
        shipped = load_profile(packaged('rav4_profile.yaml'))
    assert shipped.engine is not None
    profiles: dict[str, Profile] = {
        'with shift_cause': shipped,
        'without': replace(shipped, engine=replace(shipped.engine, shift_cause=None))}
    batch = _drive()
    train = batch.take(np.nonzero(batch.time_ns < TRAIN_UNTIL_NS)[0])
    ticks = _slices(batch)
    rows = {}
    print(f'RAV4 drive, 60 s, {len(batch)} frames; best of {args.repeats}')
    print(f'{"profile":<18} {"offline frames/s":>16} {"(CPU)":>11} {"stream us/frame":>15}'
          f' {"(CPU)":>7} {"kinematic CPU us/tick":>21}')
    for name, profile in profiles.items():
        detector = Detector(profile, calibrate(train, profile, 'rav4_scenario seed 3, 0-30 s'))
        fps, fps_cpu = _offline(detector, batch, args.repeats)
        stream = measure(detector, ticks, args.repeats)
        rules = rule_breakdown(detector, ticks)
        kin = rules.get('kinematic', 0.0) + rules.get('kinematic_track', 0.0)
        rows[name] = {'offline_frames_per_s': fps, 'offline_cpu_frames_per_s': fps_cpu,
                      **stream, 'kinematic_cpu_us_per_tick': kin}
        print(f'{name:<18} {fps:>16,.0f} {fps_cpu:>11,.0f} {stream["us_per_frame"]:>15.2f}'
              f' {stream["cpu_us_per_frame"]:>7.2f} {kin:>21.1f}')
    if args.json:
        print(json.dumps(rows, sort_keys=True))
    return 0


if __name__ == '__main__':
    sys.exit(main())
