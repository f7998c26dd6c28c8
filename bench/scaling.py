"""Growth curve (issue 14): ms/tick and RTF, in-process and lockstep, against the work.

Axes:
- vehicles on a highway-env road: 5, 10, 20, 50 (ego + lead + background; the default
  scenario, IDS and every default client in the loop);
- bus load: 1x, 4x, 16x the frames per tick of short_kinematic, the extra frames offered by a
  flooding attacker ECU (low-priority id 0x7FF, from tick 0). The 4x / 16x rows have the
  attacker as a 6th client. At 500 kbit/s the bus carries ~90 8-byte frames per 20 ms tick, so
  16x saturates it: the delivered frames per tick are printed next to the offered ones;
- client nodes: 5, 8, 12 on short_kinematic: the 5 default clients plus 0, 3 or 7 extra load
  ECUs (``ecu_<x>``, can/ecu_client: each a node process in lockstep that queues one frame of
  each of the vehicle's 8 scheduled DBC messages per tick, on the vehicle's own ids).

Lockstep rows run the real graph (one process per node) through bench/lockstep.py's own
measurement function (perf-loop's), so the two benches measure the same thing.

    . tools/env.sh && python bench/scaling.py [--duration 10] [--no-lockstep] [--json]
        [--out docs/figures/scaling.png]

Prints a table and a JSON line; the machine may be shared (load printed). Asserts nothing.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.util
import json
import math
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, Callable

import yaml

from simdat_supervisor.cli.run import run_inprocess
from simdat_supervisor.run.clients import default_clients
from simdat_supervisor.run.session import RunConfig
from simdat_vehicle.scenario.config import load_scenario

ROOT = Path(__file__).resolve().parents[1]
DEFAULT = ROOT / 'ros_ws/src/simdat_vehicle/simdat_vehicle/config/default_scenario.yaml'
SHORT = ROOT / 'tests/scenarios/short_kinematic.yaml'
VEHICLES = (5, 10, 20, 50)
BUS_LOAD = (1, 4, 16)
CLIENT_NODES = (5, 8, 12)
# Lockstep rows' ROS_DOMAIN_IDs: below the tests' 150-229, so a test graph on the same machine
# cannot end a row's run with its /simdat/run_end (a client exited early once at 187).
DOMAIN_BASE = 60


def _lockstep_function() -> Callable[[RunConfig, int], dict[str, Any] | None]:
    """bench/lockstep.py's measurement: ``measure(config, domain_id)`` if it has one, else its
    ``lockstep(config, domain_id, env)`` (the function its own rows use)."""
    spec = importlib.util.spec_from_file_location('bench_lockstep', ROOT / 'bench/lockstep.py')
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    if hasattr(module, 'measure'):
        return lambda config, domain: module.measure(config, domain_id=domain)
    return lambda config, domain: module.lockstep(config, domain, {})


def _write(folder: Path, name: str, doc: dict[str, Any]) -> Path:
    path = folder / f'{name}.yaml'
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


Row = tuple[str, str, Path, tuple[str, ...] | None]


def scenarios(folder: Path, duration_s: float) -> list[Row]:
    """(axis, point, scenario file, clients or None for the scenario's) of every row."""
    rows = []
    base = yaml.safe_load(DEFAULT.read_text())
    for total in VEHICLES:
        doc = {**base, 'name': f'scaling_vehicles_{total}', 'duration_s': duration_s,
               'events': [],
               'environment': {**base['environment'], 'vehicles_count': total - 2}}
        rows.append(('vehicles', str(total), _write(folder, doc['name'], doc), None))
    short = yaml.safe_load(SHORT.read_text())
    base_frames = _frames_per_tick(folder, _write(folder, 'scaling_bus_1', {
        **short, 'name': 'scaling_bus_1', 'duration_s': duration_s}))
    for load in BUS_LOAD:
        doc = {**short, 'name': f'scaling_bus_{load}', 'duration_s': duration_s}
        if load > 1:
            extra = round((load - 1) * base_frames)
            doc['attacks'] = [{'type': 'flooding', 'start_tick': 0,
                               'duration_ticks': round(duration_s / 0.02) - 1, 'id': 0x7FF,
                               'frames_per_tick': extra}]
        rows.append(('bus load', f'{load}x', _write(folder, doc['name'], doc), None))
    short_run = _write(folder, 'scaling_clients', {**short, 'name': 'scaling_clients',
                                                   'duration_s': duration_s})
    base_clients = default_clients(load_scenario(short_run))
    for total in CLIENT_NODES:
        extra = tuple(f'ecu_{k}' for k in range(1, total - len(base_clients) + 1))
        rows.append(('clients', str(total), short_run, base_clients + extra))
    return rows


def _frames_per_tick(folder: Path, scenario: Path) -> float:
    summary = _inprocess(scenario, folder / 'probe')
    return summary['frames'] / summary['ticks']


def _config(scenario: Path, out: Path, clients: tuple[str, ...] | None = None) -> RunConfig:
    return RunConfig(scenario_path=scenario, output_dir=out,
                     clients=clients or default_clients(load_scenario(scenario)),
                     stall_timeout_s=120.0, stall_policy='abort').validated()


def _frames(run_dir: Path) -> int:
    manifest = json.loads((run_dir / 'manifest.json').read_text())
    return int(manifest['table_rows'].get('can_frames', 0))


def _inprocess(scenario: Path, out: Path,
               clients: tuple[str, ...] | None = None) -> dict[str, Any]:
    config = _config(scenario, out, clients)
    cpu = time.process_time()
    summary = run_inprocess(dataclasses.replace(config, mode='inprocess'))
    summary['cpu_s'] = time.process_time() - cpu
    summary['frames'] = _frames(Path(summary['run_dir']))
    summary['clients'] = len(config.clients)
    return summary


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--duration', type=float, default=10.0, help='simulated s per row')
    parser.add_argument('--no-lockstep', action='store_true', help='in-process rows only')
    parser.add_argument('--json', action='store_true', help='also print one JSON line')
    parser.add_argument('--out', type=Path, default=None, help='PNG of the curves')
    parser.add_argument('--axes', nargs='*', default=None,
                        choices=('vehicles', 'bus_load', 'clients'),
                        help='only these axes (default: all three)')
    args = parser.parse_args(argv)
    work = Path(tempfile.mkdtemp(prefix='simdat-scaling-'))
    lockstep = None if args.no_lockstep else _lockstep_function()
    results: list[dict[str, Any]] = []
    try:
        for n, (axis, point, scenario, clients) in enumerate(scenarios(work, args.duration)):
            if args.axes and axis.replace(' ', '_') not in args.axes:
                continue
            row: dict[str, Any] = {'axis': axis, 'point': point}
            summary = _inprocess(scenario, work / f'in-{n}', clients)
            row['clients'] = summary['clients']
            row['frames_per_tick'] = summary['frames'] / summary['ticks']
            row['inprocess_ms'] = 1e3 * summary['wall_s'] / summary['ticks']
            row['inprocess_cpu_ms'] = 1e3 * summary['cpu_s'] / summary['ticks']
            if lockstep is not None:
                graph = lockstep(_config(scenario, work / f'ls-{n}', clients), DOMAIN_BASE + n)
                if graph is not None:
                    row['lockstep_ms'] = 1e3 * graph['wall_s'] / graph['ticks']
                    cpu = graph.get('cpu_ms_per_tick') or {}
                    if 'total' in cpu:
                        row['lockstep_cpu_ms'] = cpu['total']
            results.append(row)
            print(f'  done: {axis} {point} {json.dumps(row)}', file=sys.stderr, flush=True)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    print(f'{args.duration:g} s simulated per row, 20 ms ticks; shared 2-core machine, load '
          f'{os.getloadavg()[0]:.1f} at the end')
    print('ms/tick = wall time (inflated on a shared machine); cpu = CPU ms per tick of the '
          'in-process run (start-up included) / of every lockstep process')
    print(f'{"axis":>9s} {"point":>6s} {"clients":>7s} {"frames/tick":>11s} '
          f'{"in-process ms/tick":>18s} {"RTF":>6s} {"cpu":>6s} {"lockstep ms/tick":>16s} '
          f'{"RTF":>6s} {"cpu":>6s}')
    for r in results:
        lock = r.get('lockstep_ms')
        lock_cols = (f'{lock:16.2f} {20.0 / lock:6.2f} {r.get("lockstep_cpu_ms", math.nan):6.2f}'
                     if lock else f'{"-":>16s} {"-":>6s} {"-":>6s}')
        print(f'{r["axis"]:>9s} {r["point"]:>6s} {r["clients"]:7d} {r["frames_per_tick"]:11.1f} '
              f'{r["inprocess_ms"]:18.2f} {20.0 / r["inprocess_ms"]:6.2f} '
              f'{r["inprocess_cpu_ms"]:6.2f} {lock_cols}')
    if args.out is not None:
        draw(results, args.out)
        print(f'figure: {args.out}')
    if args.json:
        print(json.dumps({'bench': 'scaling', 'duration_s': args.duration, 'rows': [
            {k: round(v, 3) if isinstance(v, float) else v for k, v in r.items()}
            for r in results]}))


def draw(results: list[dict[str, Any]], out: Path) -> None:
    """ms/tick against vehicles and against bus load, in-process and lockstep."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    panels = [(axis, xlabel) for axis, xlabel in (
        ('vehicles', 'vehicles on the road'),
        ('bus load', 'frames per tick offered (x short_kinematic)'),
        ('clients', 'client nodes (5 default + extra ECUs)'))
        if any(r['axis'] == axis for r in results)]
    fig, axes = plt.subplots(1, len(panels), figsize=(4.5 * len(panels), 3.6), dpi=100,
                             squeeze=False)
    for ax, (axis, xlabel) in zip(axes[0], panels, strict=True):
        rows = [r for r in results if r['axis'] == axis]
        x = [float(r['point'].rstrip('x')) for r in rows]
        ax.plot(x, [r['inprocess_ms'] for r in rows], 'o-', color='C0', label='in-process')
        if all('inprocess_cpu_ms' in r for r in rows):
            ax.plot(x, [r['inprocess_cpu_ms'] for r in rows], 'o--', color='C0', alpha=0.6,
                    label='in-process, CPU')
        for key, label in (('lockstep_ms', 'lockstep'), ('lockstep_cpu_ms', 'lockstep, CPU')):
            if any(key in r for r in rows):
                ax.plot([xi for xi, r in zip(x, rows, strict=True) if key in r],
                        [r[key] for r in rows if key in r],
                        's-' if key == 'lockstep_ms' else 's--', color='C1',
                        alpha=1.0 if key == 'lockstep_ms' else 0.6, label=label)
        ax.axhline(20.0, color='0.6', ls='--', lw=0.8, label='real time (20 ms/tick)')
        ax.set_xscale('log')
        ax.minorticks_off()
        ax.set_xticks(x, [r['point'] for r in rows])
        ax.set_xlabel(xlabel)
        ax.set_ylabel('ms per tick (wall; dashed: CPU)')
        ax.set_ylim(bottom=0)
        ax.legend(fontsize=8)
    fig.suptitle('bench/scaling.py (shared 2-core machine)', fontsize=9)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, metadata={'Software': None})
    plt.close(fig)


if __name__ == '__main__':
    main()
