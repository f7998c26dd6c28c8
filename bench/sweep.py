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

Process CPU time, which a shared machine inflates far less than wall time, splits the sweep
into what more workers shorten and what they do not (the serial part):
- driver: the sweep's own process: planning the points, starting and closing the cluster
  (serial), and its Dask scheduler and client while the runs go on (a small tax that grows
  with the wall time, so a loaded machine inflates it; reported apart);
- worker start-up: CPU each worker process spent before its first task (interpreter, Dask,
  unpickling the task: the imports of the simulation stack). Every worker pays it, at once;
- first-run warm-up: a worker's first run beyond the median of its later runs (caches and
  lazy imports filled by the first run);
- runs: every run's CPU apart from that warm-up, the part that divides among the workers.
The serial fraction is (driver's plan, start and close + one worker's start-up + warm-up) /
the 1-worker total without the driver's waiting tax, and
Amdahl's law with it predicts the 1 -> 2 ratio an idle 2-core machine would show.

    . tools/env.sh && python bench/sweep.py --json     (the command for an idle re-measurement)
    . tools/env.sh && python bench/sweep.py --json --start-method spawn   (workers as before)
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import resource
import statistics
import tempfile
from pathlib import Path

from simdat_supervisor.sweep.grid import SweepReport, execute_sweep, load_sweep

SWEEP = """name: bench16
scenario: ghost_target
duration_s: {duration_s}
mode: {mode}
grid:
  seed: [1, 2, 3, 4]
  weather.rain_mm_h: [0.0, 16.0]
  attacks.0.range_m: [6.0, 10.0]
"""


def _cpu_s(who: int) -> float:
    usage = resource.getrusage(who)
    return usage.ru_utime + usage.ru_stime


def cpu_split(report: SweepReport, driver_s: float, children_s: float) -> dict[str, float]:
    """The sweep's process CPU time [s] by part (see the module docstring)."""
    by_worker: dict[int, list[tuple[float, float]]] = {}
    for result in report.results.values():
        by_worker.setdefault(result.worker, []).append((result.worker_cpu_s, result.cpu_s))
    startup, warmup, runs = [], 0.0, 0.0
    for tasks in by_worker.values():
        tasks.sort()
        startup.append(tasks[0][0])  # CPU before its first task
        cpus = [cpu for _, cpu in tasks]
        later = statistics.median(cpus[1:]) if len(cpus) > 1 else cpus[0]
        warmup += max(0.0, cpus[0] - later)
        runs += sum(cpus) - max(0.0, cpus[0] - later)
    workers = len(by_worker)
    phases = report.driver_cpu
    fixed = sum(phases.get(k, 0.0) for k in ('plan_cpu_s', 'start_cpu_s', 'close_cpu_s'))
    return {'driver_cpu_s': driver_s, 'driver_fixed_cpu_s': fixed,
            'driver_wait_cpu_s': phases.get('wait_cpu_s', 0.0),
            'worker_startup_cpu_s': sum(startup) / max(workers, 1),
            'first_run_warmup_cpu_s': warmup / max(workers, 1), 'runs_cpu_s': runs,
            'workers_total_cpu_s': children_s}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--duration', type=float, default=4.0, metavar='S',
                        help='simulated seconds per run (default 4)')
    parser.add_argument('--mode', choices=('inprocess', 'lockstep'), default='inprocess')
    parser.add_argument('--out', type=Path, default=None, help='keep the sweeps here')
    parser.add_argument('--json', action='store_true', help='also print one JSON line')
    parser.add_argument('--start-method', choices=('fork', 'spawn', 'forkserver'), default=None,
                        help='how the workers start (default: the sweep\'s, fork on Linux; '
                        'spawn was the default before)')
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        root = args.out or Path(tmp)
        root.mkdir(parents=True, exist_ok=True)
        path = root / 'bench16.yaml'
        path.write_text(SWEEP.format(duration_s=args.duration, mode=args.mode))
        plan = load_sweep(path)
        rates, hashes, figures = {}, [], {}
        for workers in (1, 2):
            driver0, children0 = _cpu_s(resource.RUSAGE_SELF), _cpu_s(resource.RUSAGE_CHILDREN)
            report = execute_sweep(plan, root / f'workers{workers}', workers=workers,
                                   stream=io.StringIO(), start_method=args.start_method)
            cpu = cpu_split(report, _cpu_s(resource.RUSAGE_SELF) - driver0,
                            _cpu_s(resource.RUSAGE_CHILDREN) - children0)
            if report.failed:
                raise SystemExit(f'error: {len(report.failed)} runs failed: {report.failed}')
            rates[workers] = report.runs_per_minute
            hashes.append((report.out_dir / 'hashes.json').read_bytes())
            with open(report.out_dir / 'runs.csv', encoding='utf-8') as stream:
                run_s = sum(float(row['wall_s']) for row in csv.DictReader(stream))
            overhead_s = report.wall_s - run_s / workers
            figures[workers] = {'wall_s': report.wall_s, 'runs_per_minute': rates[workers],
                                'sum_run_wall_s': run_s, 'overhead_s': overhead_s,
                                **{k: round(v, 3) for k, v in cpu.items()}}
            print(f'{workers} worker(s): 16 {args.mode} runs of {args.duration:g} s in '
                  f'{report.wall_s:6.1f} s = {report.runs_per_minute:6.1f} runs/min; runs '
                  f'{run_s:6.1f} s summed, {overhead_s:5.1f} s beyond sum / workers')
            print(f'  CPU: driver {cpu["driver_cpu_s"]:.2f} s (plan + start + close '
                  f'{cpu["driver_fixed_cpu_s"]:.2f} s, waiting {cpu["driver_wait_cpu_s"]:.2f} s)'
                  f', start-up per worker '
                  f'{cpu["worker_startup_cpu_s"]:.2f} s, first-run warm-up per worker '
                  f'{cpu["first_run_warmup_cpu_s"]:.2f} s, runs {cpu["runs_cpu_s"]:.2f} s; all '
                  f'worker processes {cpu["workers_total_cpu_s"]:.2f} s')
        ratio = rates[2] / rates[1]
        one = figures[1]
        serial_s = (one['driver_fixed_cpu_s'] + one['worker_startup_cpu_s']
                    + one['first_run_warmup_cpu_s'])
        serial = serial_s / (serial_s + one['runs_cpu_s'])
        amdahl = 1.0 / (serial + (1.0 - serial) / 2.0)
        print(f'serial fraction by process CPU (1 worker): {serial:.3f} ({serial_s:.2f} s of '
              f'{serial_s + one["runs_cpu_s"]:.2f} s) -> Amdahl 1 -> 2 workers: {amdahl:.2f}x')
        print(f'scaling ratio (2 / 1 workers, wall clock, inflated on a shared machine): '
              f'{ratio:.2f}')
        print(f'hashes identical across worker counts: {hashes[0] == hashes[1]}')
        if args.json:
            print(json.dumps({'mode': args.mode, 'duration_s': args.duration, 'ratio': ratio,
                              'start_method': args.start_method or 'default',
                              'serial_fraction_cpu': round(serial, 4),
                              'amdahl_ratio_cpu': round(amdahl, 3),
                              'identical': hashes[0] == hashes[1],
                              'workers': {str(k): v for k, v in figures.items()}}))


if __name__ == '__main__':
    main()
