"""Sweep throughput: runs per minute of a 16-run sweep with 1 and 2 Dask workers.

    . tools/env.sh && python bench/sweep.py [--duration S] [--mode inprocess|lockstep]
        [--out DIR] [--json]

The sweep: the ghost-target scenario, 4 seeds x 2 rain rates x 2 ghost ranges, runs of S
simulated seconds each (in-process, or lockstep graphs of one process per node, each on its
own ROS_DOMAIN_ID) on a LocalCluster (processes, one thread per worker). The scaling ratio is
runs/min with 2 workers over runs/min with 1; cluster start-up is included. Also printed: the
sum of the runs' own wall times (runs.csv) and what is left of the sweep's wall time beyond
that sum shared over the workers (cluster start-up, scheduling, the last worker idling), so
a ratio below 2 can be told apart from runs that got slower when two ran at once.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import tempfile
from pathlib import Path

from simdat_supervisor.sweep.grid import execute_sweep, load_sweep

SWEEP = """name: bench16
scenario: ghost_target
duration_s: {duration_s}
mode: {mode}
grid:
  seed: [1, 2, 3, 4]
  weather.rain_mm_h: [0.0, 16.0]
  attacks.0.range_m: [6.0, 10.0]
"""


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--duration', type=float, default=4.0, metavar='S',
                        help='simulated seconds per run (default 4)')
    parser.add_argument('--mode', choices=('inprocess', 'lockstep'), default='inprocess')
    parser.add_argument('--out', type=Path, default=None, help='keep the sweeps here')
    parser.add_argument('--json', action='store_true', help='also print one JSON line')
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        root = args.out or Path(tmp)
        root.mkdir(parents=True, exist_ok=True)
        path = root / 'bench16.yaml'
        path.write_text(SWEEP.format(duration_s=args.duration, mode=args.mode))
        plan = load_sweep(path)
        rates, hashes, figures = {}, [], {}
        for workers in (1, 2):
            report = execute_sweep(plan, root / f'workers{workers}', workers=workers,
                                   stream=io.StringIO())
            if report.failed:
                raise SystemExit(f'error: {len(report.failed)} runs failed: {report.failed}')
            rates[workers] = report.runs_per_minute
            hashes.append((report.out_dir / 'hashes.json').read_bytes())
            with open(report.out_dir / 'runs.csv', encoding='utf-8') as stream:
                run_s = sum(float(row['wall_s']) for row in csv.DictReader(stream))
            overhead_s = report.wall_s - run_s / workers
            figures[workers] = {'wall_s': report.wall_s, 'runs_per_minute': rates[workers],
                                'sum_run_wall_s': run_s, 'overhead_s': overhead_s}
            print(f'{workers} worker(s): 16 {args.mode} runs of {args.duration:g} s in '
                  f'{report.wall_s:6.1f} s = {report.runs_per_minute:6.1f} runs/min; runs '
                  f'{run_s:6.1f} s summed, {overhead_s:5.1f} s beyond sum / workers')
        ratio = rates[2] / rates[1]
        print(f'scaling ratio (2 / 1 workers): {ratio:.2f}')
        print(f'hashes identical across worker counts: {hashes[0] == hashes[1]}')
        if args.json:
            print(json.dumps({'mode': args.mode, 'duration_s': args.duration, 'ratio': ratio,
                              'identical': hashes[0] == hashes[1],
                              'workers': {str(k): v for k, v in figures.items()}}))


if __name__ == '__main__':
    main()
