"""CPU of each client's step per tick, in-process: what the tick's `wait` phase is made of.

Each client core's ``step`` is timed with ``time.thread_time`` during ``execute_run`` of an
in-process run (the cores as ``simdat run --mode inprocess`` builds them); the figure per
client is the best of ``--repeat`` runs in one process (the first run also pays first-use
costs; on a shared machine the least disturbed run is the closest to an idle one).
Prints figures and a JSON line; asserts nothing.

    . tools/env.sh && python bench/client_steps.py [--scenario FILE] [--duration 10]
        [--repeat 4] [--tree DIR ...]

``--tree DIR`` runs this script first in another built checkout (its tools/env.sh and
packages, its copy of the scenario when the file lies inside this checkout), side by side.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import tempfile
import time
from pathlib import Path
from typing import Any

from simdat_supervisor.lockstep.engine import InProcessTransport
from simdat_supervisor.run.clients import client_specs
from simdat_supervisor.run.session import (
    RunConfig,
    client_params,
    execute_run,
    load_run_scenario,
)

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / 'tests' / 'scenarios' / 'short_kinematic.yaml'


def measure(scenario_path: Path, duration_s: float, repeat: int) -> dict[str, float]:
    """Best-of-``repeat`` step CPU [ms per tick] of every client, and the run's total."""
    best: dict[str, float] = {}
    with tempfile.TemporaryDirectory() as out:
        for k in range(repeat):
            config = RunConfig(scenario_path=scenario_path, output_dir=Path(out) / str(k),
                               mode='inprocess', duration_s=duration_s)
            scenario = load_run_scenario(config)
            params = client_params(config)
            cores = {spec.name: spec.factory(scenario, **params.get(spec.name, {}))
                     for spec in client_specs(config.clients)}
            spent = dict.fromkeys(cores, 0.0)
            for name, core in cores.items():
                def timed(*args: Any, _step: Any = core.step, _name: str = name,
                          _spent: dict[str, float] = spent) -> Any:
                    started = time.thread_time()
                    try:
                        return _step(*args)
                    finally:
                        _spent[_name] += time.thread_time() - started
                core.step = timed
            started = time.process_time()
            outcome = execute_run(config, InProcessTransport(cores), scenario=scenario)
            spent['run (process CPU)'] = time.process_time() - started
            ticks = max(1, outcome.ticks_committed)
            for name, seconds in spent.items():
                best[name] = min(best.get(name, float('inf')), 1000.0 * seconds / ticks)
            for core in cores.values():
                close = getattr(core, 'close', None)
                if close is not None:
                    close()
    return best


def _from_tree(tree: Path, args: argparse.Namespace) -> dict[str, float]:
    scenario = args.scenario.resolve()
    if scenario.is_relative_to(ROOT):
        scenario = tree / scenario.relative_to(ROOT)
    command = (f'. {tree}/tools/env.sh && python {Path(__file__).resolve()} --json '
               f'--scenario {scenario} --duration {args.duration} --repeat {args.repeat}')
    done = subprocess.run(['bash', '-c', command], capture_output=True, text=True, cwd=tree,
                          check=False)
    lines = [line for line in done.stdout.splitlines() if line.startswith('{')]
    if done.returncode != 0 or not lines:
        tail = '\n'.join(done.stderr.strip().splitlines()[-20:]) or 'no output'
        raise SystemExit(f'error: {tree}: bench failed (code {done.returncode}):\n{tail}')
    figures: dict[str, float] = json.loads(lines[-1])['ms_per_tick']
    return figures


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--scenario', type=Path, default=SCENARIO)
    parser.add_argument('--duration', type=float, default=10.0, help='simulated seconds')
    parser.add_argument('--repeat', type=int, default=4, help='best of N runs (default 4)')
    parser.add_argument('--tree', type=Path, action='append', default=[],
                        help='another built checkout, measured first')
    parser.add_argument('--json', action='store_true', help='print one JSON line at the end')
    args = parser.parse_args()
    results = {str(tree): _from_tree(tree, args) for tree in args.tree}
    results[str(ROOT)] = measure(args.scenario, args.duration, args.repeat)
    print(f'{args.scenario.name}, {args.duration:g} s simulated: step CPU ms/tick per client, '
          f'best of {args.repeat} (thread CPU; shared machine)')
    for tree, figures in results.items():
        cells = '  '.join(f'{name} {value:.3f}' for name, value in sorted(figures.items()))
        print(f'  {tree}: {cells}')
    if args.json:
        print(json.dumps({'bench': 'client_steps', 'scenario': str(args.scenario),
                          'ms_per_tick': results[str(ROOT)], 'trees': results}))


if __name__ == '__main__':
    main()
