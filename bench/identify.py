"""`simdat identify` on a 10-minute log at about 2.5 k frames/s (issue 15 section 5: < 30 s).

The log is synthesised (nothing here is a real 10-minute drive): the benign start of the ROAD
capture reverse_light_off_attack_1 (16.6 s, ~2.2 k frames/s of a real bus) tiled and re-timed
to 600 s, merged with a simulated RAV4 drive (rav4_scenario.yaml, 120 s, seed 3, exported to
candump, tiled 5x; ~230 frames/s of Toyota traffic) so that the drivetrain part has engine and
wheel speeds to work on. ROAD frames whose ids the RAV4 DBC's sent messages use are dropped
(ROAD's ids are anonymised; an overlap would mix two buses in one signal). Written as one
candump file; the timed part is what the command does: read the log, identify (drivetrain,
dynamics, network) and build the validated profile and preset.

Run: bash -c '. tools/env.sh && python bench/identify.py [--sim-log RAV4.log] [--json]'
(without --sim-log the RAV4 drive is simulated first, not timed). Prints figures and, with
--json, one JSON line.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from common import shared_data

from simdat_ids.detection.frames import FrameBatch
from simdat_ids.evaluation.log_reader import read_log
from simdat_ids.evaluation.scoring import road_attack
from simdat_ids.identify.files import preset_files, profile_file
from simdat_ids.identify.identification import identify
from simdat_ids.identify.roles import roles_from_dbc

ROOT = Path(__file__).resolve().parents[1]
ROAD = shared_data('road')
VEHICLE = ROOT / 'ros_ws/src/simdat_vehicle/simdat_vehicle'
DBC = VEHICLE / 'dbc/toyota_new_mc_pt.dbc'
TOYOTA_IDS = (452, 170, 180, 705, 956, 548)
"""ENGINE_RPM, WHEEL_SPEEDS, SPEED, GAS_PEDAL, GEAR_PACKET, BRAKE_MODULE (the RAV4 preset's)."""
DURATION_S = 600.0


def _tile(batch: FrameBatch, duration_s: float) -> FrameBatch:
    t = batch.time_ns - batch.time_ns[0]
    step = int(t[-1] + np.median(np.diff(t)))
    copies = int(np.ceil(duration_s * 1e9 / step))
    parts = [FrameBatch(t + k * step, batch.arbitration_id, batch.dlc, batch.data,
                        batch.is_extended) for k in range(copies)]
    whole = FrameBatch.concat(parts)
    return whole.take(np.nonzero(whole.time_ns < duration_s * 1e9)[0])


def _candump(batch: FrameBatch, path: Path) -> None:
    sec = batch.time_ns // 1_000_000_000
    usec = (batch.time_ns % 1_000_000_000) // 1000
    lines = []
    for s, u, i, n, row in zip(sec.tolist(), usec.tolist(), batch.arbitration_id.tolist(),
                               batch.dlc.tolist(), batch.data, strict=True):
        lines.append(f'({s}.{u:06d}) can0 {i:03X}#{bytes(row[:n]).hex().upper()}\n')
    path.write_text(''.join(lines))


def _sim_log(tmp: Path) -> Path:
    from simdat_supervisor import cli

    run = tmp / 'rav4'
    cli.main(['run', '--scenario', str(VEHICLE / 'config/rav4_scenario.yaml'), '--mode',
              'inprocess', '--seed', '3', '--clients', 'brake,bus,powertrain,sensor',
              '--out', str(run), '--quiet'])
    log = tmp / 'rav4.log'
    cli.main(['export', str(run), '--out', str(log)])
    return log


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--sim-log', type=Path, help='exported RAV4 drive (candump)')
    parser.add_argument('--json', action='store_true')
    args = parser.parse_args()
    capture = ROAD / 'reverse_light_off_attack_1.log'
    if not capture.is_file():
        print(f'ROAD capture not found at {capture}', file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        sim = args.sim_log or _sim_log(tmp)
        road, _ = read_log(capture)
        onset = road_attack(ROAD / 'metadata.json', capture.name).interval_s[0]
        road = road.take(np.nonzero((road.time_ns - road.time_ns[0] < onset * 1e9)
                                    & ~np.isin(road.arbitration_id, TOYOTA_IDS))[0])
        car, _ = read_log(sim)
        merged = FrameBatch.concat([_tile(road, DURATION_S), _tile(car, DURATION_S)])
        merged = merged.take(np.argsort(merged.time_ns, kind='stable'))
        log = tmp / 'ten_minutes.log'
        _candump(merged, log)
        start = time.perf_counter()
        cpu = time.process_time()
        batch, report = read_log(log)
        read_s = time.perf_counter() - start
        ident = identify(batch, roles_from_dbc(DBC), None, 0.351, 'bench: RAV4 preset')
        ident_s = time.perf_counter() - start - read_s
        written = profile_file(ident, 'bench', tmp / 'p.yaml', report.path, report.sha256)
        preset_files(ident, 'rav4_2018_2.5', tmp / 'v.yaml', report.path)
        total = time.perf_counter() - start
        cpu_s = time.process_time() - cpu
    span = (batch.time_ns[-1] - batch.time_ns[0]) / 1e9
    figures = {
        'frames': len(batch), 'span_s': round(float(span), 3),
        'frames_per_s': round(len(batch) / float(span), 1), 'ids': int(np.unique(batch.key).size),
        'read_s': round(read_s, 3), 'identify_s': round(ident_s, 3), 'total_s': round(total, 3),
        'cpu_s': round(cpu_s, 3), 'gears': len(ident.drivetrain.gears),
        'network': ident.network_status,
        'profile_signals': len(written.profile.signals),
    }
    print(f'log: {figures["frames"]} frames, {figures["span_s"]} s, {figures["frames_per_s"]} '
          f'frames/s, {figures["ids"]} ids (synthesised: ROAD benign start + simulated RAV4, '
          'tiled)')
    print(f'read {read_s:.2f} s, identify {ident_s:.2f} s, total {total:.2f} s wall '
          f'({cpu_s:.2f} s CPU); gears {figures["gears"]}, network {ident.network_status}')
    if args.json:
        print(json.dumps(figures, sort_keys=True))
    return 0


if __name__ == '__main__':
    sys.exit(main())
