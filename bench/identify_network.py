"""identify_network: speed on a long log, and the identified figures against the simulator's.

    python bench/identify_network.py speed [--minutes 10] [--repeat 3]
        A ROAD capture (reverse_light_off_attack_1, 106 ids, ~2.4 k frames/s) tiled in time to
        --minutes of traffic (each copy shifted by a whole 30 s, so the periods stay put but
        the grids' phases jump at every join, which only makes the work harder), then
        identify_network timed: best wall and CPU time of --repeat runs.

    python bench/identify_network.py truth RUN_DIR PRESET SEED
        A run folder (`simdat run --mode inprocess ...`): its candump export identified, per
        cyclic id the nominal period against the DBC's, skew per ECU against the drift the ECU
        timing model drew with SEED, jitter scale against the drawn one, both from the bus
        times of the export and from the release instants (queued_time_ns).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

from simdat_ids.detection.frames import FrameBatch
from simdat_ids.evaluation.log_reader import read_log
from simdat_ids.identify.network import identify_network
from simdat_supervisor import cli
from simdat_vehicle.can.database import VehicleNetwork
from simdat_vehicle.can.ecu_timing import EcuTiming, default_ecu_timing
from simdat_vehicle.vehicle_params import PRESETS, load_vehicle_params

ROAD = Path(__file__).resolve().parents[1].parent / 'shared' / 'data' / 'road'
TILE_NS = 30 * 10**9


def speed(minutes: float, repeat: int) -> int:
    log = ROAD / 'reverse_light_off_attack_1.log'
    if not log.is_file():
        print(f'{log}: ROAD data absent')
        return 2
    one, _ = read_log(log)
    one = one.take(np.nonzero(one.time_ns - one.time_ns[0] < TILE_NS)[0])
    copies = int(np.ceil(minutes * 60e9 / TILE_NS))
    tiles = [FrameBatch(one.time_ns + k * TILE_NS, one.arbitration_id, one.dlc, one.data,
                        one.is_extended) for k in range(copies)]
    batch = FrameBatch.concat(tiles)
    batch = batch.take(np.nonzero(batch.time_ns - batch.time_ns[0] < minutes * 60e9)[0])
    walls, cpus = [], []
    for _ in range(repeat):
        w0, c0 = time.perf_counter(), time.process_time()
        result = identify_network(batch)
        walls.append(time.perf_counter() - w0)
        cpus.append(time.process_time() - c0)
    span_s = (batch.time_ns[-1] - batch.time_ns[0]) * 1e-9
    print(f'identify_network: {len(batch)} frames, {span_s:.0f} s of traffic '
          f'({len(batch) / span_s:.0f} frames/s), {len(result.ids)} ids')
    print(f'best of {repeat}: wall {min(walls):.2f} s, CPU {min(cpus):.2f} s')
    return 0


def truth(run_dir: Path, preset: str, seed: int) -> int:
    network = VehicleNetwork.for_vehicle(load_vehicle_params(PRESETS[preset]).can)
    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / 'run.log'
        cli.main(['export', str(run_dir), '--format', 'candump', '--out', str(log)])
        batch, _ = read_log(log)
    table = pq.read_table(run_dir / 'parquet' / 'can_frames.parquet').to_pydict()
    t = np.array(table['queued_time_ns'], np.int64)
    order = np.argsort(t, kind='stable')
    released = FrameBatch.from_arrays(t[order], np.array(table['arbitration_id'])[order],
                                      np.zeros((t.shape[0], 8), np.uint8))
    bus, rel = identify_network(batch).by_key(), identify_network(released).by_key()
    params = default_ecu_timing()
    print('| ECU | message | period DBC / found [ms] | send type | frames | skew found '
          '[ppm] | -drift [ppm] | scale drawn | scale bus (err) | scale release (err) |')
    print('|---|---|---|---|---|---|---|---|---|---|')
    for ecu in ('BRAKE', 'POWERTRAIN', 'SENSOR'):
        timing = EcuTiming(params, ecu, seed)
        drift = timing.clock.drift_ppm
        for spec in network.specs_sent_by(ecu):
            if not spec.cyclic or spec.frame_id not in bus:
                continue
            f, r = bus[spec.frame_id], rel[spec.frame_id]
            scale = timing.cyclic(spec.name, spec.cycle_time_ns, spec.start_delay_ns).scale
            cells = []
            for g in (f, r):
                j = g.jitter
                cells.append(f'{j.scale:.4f} ({j.scale / scale - 1:+.1%})' if j else '-')
            period = f.timing.period_ns or 0
            print(f'| {ecu} | {spec.name} | {spec.cycle_time_ns / 1e6:g} / {period / 1e6:g} | '
                  f'{f.timing.send_type} | {f.span.frames} | {f.timing.skew_ppm:+.2f} ± '
                  f'{f.timing.skew_se_ppm:.2f} ({f.ecu}) | {-drift:+.2f} | {scale:.4f} | '
                  f'{cells[0]} | {cells[1]} |')
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    sub = parser.add_subparsers(dest='what', required=True)
    s = sub.add_parser('speed')
    s.add_argument('--minutes', type=float, default=10.0)
    s.add_argument('--repeat', type=int, default=3)
    t = sub.add_parser('truth')
    t.add_argument('run_dir', type=Path)
    t.add_argument('preset', choices=sorted(PRESETS))
    t.add_argument('seed', type=int)
    args = parser.parse_args(argv)
    if args.what == 'speed':
        return speed(args.minutes, args.repeat)
    return truth(args.run_dir, args.preset, args.seed)


if __name__ == '__main__':
    sys.exit(main())
