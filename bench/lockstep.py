"""Lockstep cost, side by side in one run: ms per tick, real-time factor, the supervisor's
per-phase tick cost and the CPU time of every process, for the graph in separate processes
(idle, under stress-ng) and for the same step functions in-process.

    . tools/env.sh && python bench/lockstep.py [--duration 10] [--scenario FILE] [--json]
        [--configs inprocess,lockstep,stock,stress] [--repeat N] [--tree DIR ...]

'stock' is the same lockstep graph with rclpy's SingleThreadedExecutor in every node
(SIMDAT_EXECUTOR=single) instead of simdat_vehicle/ros/lean_executor.py's LeanExecutor.
'awake' is the idle lockstep graph with the supervisor's ``cpu_wake_latency_us:=0`` (idle CPUs
poll instead of halting while the run lasts: run/cpu_wake.py; needs root, else the row is the
idle one and the supervisor's log says so); an older tree is not asked for it. 'nice' and
'stress_nice' run every node at niceness -10 (``simdat run --nice -10``: the graph is served
before the host's other work, stress-ng's included; needs root, else the graph's log says so).


``--tree DIR`` also runs this script against another built checkout (its tools/env.sh, its
packages, its tests/scenarios/<same file name>) in a subprocess first, so an old tree and this
one are measured in one command, e.g. ``--tree /work/wt/before``. Figures an old tree cannot
give (its supervisor prints no phases) are shown as '-'.

Columns: ms/tick and RTF are wall time over the committed ticks; ``cpu ms/tick`` is the CPU
time (user + system) of all the run's processes together per tick, between the supervisor's
first and last progress line (lockstep) or over the run (in-process): on a shared machine it
moves much less with the load than the wall time. The phases (lockstep.tick_phases) are the
supervisor's wall ms per tick: backend step, send the requests, write the last commit while
the clients compute, wait for the rest of the acks, commit. ``--json`` prints one JSON line
(``measure_configurations``'s dict, or {'trees': [...]} with --tree). Prints figures only;
the recordings of every row of one tree must be byte-identical (checked and printed).
``measure(config, domain_id=N)`` is one lockstep run's figures (bench/scaling.py uses it).
``start-up + end of run`` (in-process rows) is execute_run's wall time outside the tick
loop per tick: the ms/tick minus the phases (recorder and tables set up and closed, manifest).
``exit after summary`` is the wall time from the supervisor's last log line after its summary
(``committed N ticks``) to its process exit, as the runner sees it (0.2 s polling).
"""

from __future__ import annotations

import argparse
import inspect
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections import deque
from pathlib import Path
from typing import Any

from simdat_supervisor.lockstep.engine import InProcessTransport
from simdat_supervisor.recording.manifest import file_sha256
from simdat_supervisor.run.clients import client_specs, default_clients
from simdat_supervisor.run.graph_runner import LockstepGraph
from simdat_supervisor.run.session import (
    RunConfig,
    client_params,
    execute_run,
    load_run_scenario,
)
from simdat_vehicle.scenario.config import load_scenario

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / 'tests' / 'scenarios' / 'short_kinematic.yaml'
CONFIGURATIONS = ('inprocess', 'lockstep', 'awake', 'nice', 'stress', 'stress_nice', 'stock',
                  'events')
LABELS = {'inprocess': 'inprocess (no DDS)', 'lockstep': 'lockstep, idle',
          'awake': 'lockstep, idle, CPUs polling',
          'nice': 'lockstep, idle, nodes at nice -10',
          'stress': 'lockstep, stress-ng --cpu 2',
          'stress_nice': 'lockstep, stress-ng --cpu 2, nodes at nice -10',
          'stock': 'lockstep, rclpy executor',
          'events': 'lockstep, EventsExecutor clients'}
# What each lockstep configuration sets in the nodes' environment (lean_executor.py).
EXECUTOR_ENV = {'stock': {'SIMDAT_EXECUTOR': 'single'},
                'events': {'SIMDAT_EXECUTOR': 'events'}}
SUPERVISOR_PARAMS = {'awake': {'cpu_wake_latency_us': 0}}
NICE = {'nice': -10, 'stress_nice': -10}
"""Niceness of every node process (``simdat run --nice``; needs root, else the row runs at
the inherited priority and the graph's log says so)."""
STRESSED = ('stress', 'stress_nice')
OLD_TREE_CONFIGURATIONS = ('inprocess', 'lockstep', 'stress', 'events')
"""What a tree older than the lean executor knows; other configurations are not asked of it."""
_CLK_TCK = os.sysconf('SC_CLK_TCK')
TAIL_LINES = 15  # of the graph's log, printed when a run fails


def _cpu_s(pid: int) -> float:
    """User + system CPU seconds of a live process (all its threads); 0 if it is gone."""
    try:
        fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / _CLK_TCK   # utime, stime (fields 14, 15)


class _CpuSampler:
    """CPU time of every graph process between the supervisor's first and last progress line."""

    def __init__(self) -> None:
        self.graph: LockstepGraph | None = None
        self.first: tuple[int, dict[str, float]] | None = None
        self.last: tuple[int, dict[str, float]] | None = None
        self.committed_at: float | None = None   # the log line right after the summary
        self.tail: deque[str] = deque(maxlen=TAIL_LINES)  # the graph's last log lines

    def _sample(self) -> dict[str, float]:
        graph = self.graph
        assert graph is not None
        return {name: _cpu_s(graph.pid(name)) for name in sorted(graph._procs)}

    def log(self, line: str) -> None:
        """The graph's log callback: samples at the supervisor's progress lines."""
        if os.environ.get('SIMDAT_BENCH_LOG'):
            print(line, file=sys.stderr, flush=True)
        self.tail.append(line)
        if line.startswith('[supervisor] ') and ': committed ' in line:
            self.committed_at = time.monotonic()
        if not line.startswith('[supervisor] lockstep: ') or self.graph is None:
            return
        done, total = line.rsplit('(', 1)[1].split(' ')[0].split('/')
        if self.first is None:
            self.first = (int(done), self._sample())
        elif done == total:
            self.last = (int(done), self._sample())

    def per_tick_ms(self) -> dict[str, float] | None:
        """CPU ms per tick of every process and their 'total', or None if not sampled."""
        if self.first is None or self.last is None or self.last[0] <= self.first[0]:
            return None
        ticks = self.last[0] - self.first[0]
        out = {name: 1000.0 * (self.last[1][name] - self.first[1][name]) / ticks
               for name in self.first[1]}
        out['total'] = sum(out.values())
        return out


def measure(config: RunConfig, *, domain_id: int = 211,
            env: dict[str, str] | None = None) -> dict[str, Any] | None:
    """One lockstep run of ``config`` (the graph in separate processes) and its figures.

    Returns the supervisor's summary (``run_dir``, ``ticks``, ``simulated_s``, ``wall_s`` [s],
    ``recording_sha256``, and from this tree on ``phases_ms``: the supervisor's wall ms per
    tick of backend, send, wait, write, commit) plus ``cpu_ms_per_tick``: CPU ms per tick of
    every process and their ``total``; None if the run aborted on a stall. ``domain_id``: the
    graph's ROS_DOMAIN_ID (<= 232, one per concurrent graph); ``env``: extra environment of
    the nodes. bench/scaling.py calls it as ``measure(config, domain_id=N)``.
    """
    return lockstep(config, domain_id, env or {})


def lockstep(config: RunConfig, domain_id: int, env: dict[str, str],
             supervisor_params: dict[str, Any] | None = None,
             nice: int | None = None) -> dict[str, Any] | None:
    """One lockstep run: its summary plus 'cpu_ms_per_tick', or None if it aborted on a stall."""
    sampler = _CpuSampler()
    extra = {'nice': nice} if nice is not None else {}   # an older tree's runner has no nice
    with LockstepGraph(config, domain_id=domain_id, env=env, log=sampler.log,
                       supervisor_params=supervisor_params or {}, **extra) as graph:
        sampler.graph = graph
        graph.start_clients()
        graph.start_supervisor()
        result = graph.wait_supervisor(900.0)
        exited_at = time.monotonic()
    if result.returncode == 3:
        return None
    if result.returncode != 0 or result.summary is None:
        last = '\n'.join(f'  {line}' for line in sampler.tail)
        raise SystemExit(f'error: lockstep run failed with code {result.returncode}; the '
                         f"graph's last {len(sampler.tail)} log lines:\n{last}")
    exit_s = exited_at - sampler.committed_at if sampler.committed_at is not None else None
    return {**result.summary, 'cpu_ms_per_tick': sampler.per_tick_ms(),
            'exit_after_summary_s': exit_s}


def _inprocess(config: RunConfig) -> dict[str, Any]:
    """One in-process run (what `simdat run --mode inprocess` does), timed per phase."""
    scenario = load_run_scenario(config)
    params = client_params(config)
    cores = {spec.name: spec.factory(scenario, **params.get(spec.name, {}))
             for spec in client_specs(config.clients)}
    extra: dict[str, Any] = {}
    phases = None
    if 'phases' in inspect.signature(execute_run).parameters:   # an older tree has none
        from simdat_supervisor.lockstep.tick_phases import TickPhases
        phases = TickPhases(time.perf_counter)
        extra['phases'] = phases
    if 'scenario' in inspect.signature(execute_run).parameters:  # as `simdat run` passes it
        extra['scenario'] = scenario
    start, cpu_start = time.monotonic(), time.process_time()
    outcome = execute_run(config, InProcessTransport(cores), **extra)
    wall_s, cpu_s = time.monotonic() - start, time.process_time() - cpu_start
    for core in cores.values():
        close = getattr(core, 'close', None)
        if close is not None:
            close()
    ticks = max(1, outcome.ticks_committed)
    per_tick = phases.per_tick_ms() if phases is not None else None
    return {'run_dir': str(outcome.run_dir), 'ticks': outcome.ticks_committed,
            'simulated_s': outcome.simulated_s, 'wall_s': wall_s,
            'phases_ms': per_tick, 'cpu_ms_per_tick': {'total': 1000.0 * cpu_s / ticks},
            # execute_run's start-up and end of run (recorder, tables, manifest), per tick
            'outside_loop_ms_per_tick': (1000.0 * wall_s / ticks - sum(per_tick.values())
                                         if per_tick else None)}


def _stress() -> subprocess.Popen[bytes] | None:
    if shutil.which('stress-ng') is None:
        return None
    return subprocess.Popen(['stress-ng', '--cpu', '2', '--timeout', '900s', '--quiet'],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def _median_run(runs: list[dict[str, Any]]) -> dict[str, Any]:
    """The run of median wall time (its own phases and CPU figures, consistent with it)."""
    ordered = sorted(runs, key=lambda r: r['wall_s'])
    return ordered[(len(ordered) - 1) // 2]


def measure_configurations(scenario: Path = SCENARIO, duration_s: float = 10.0, *,
            configurations: tuple[str, ...] = ('inprocess', 'lockstep'),
            clients: tuple[str, ...] | None = None, seed: int = 42, repeat: int = 1,
            domain_id: int = 211) -> dict[str, Any]:
    """Measure one scenario in each configuration and return the figures as a dict.

    ``configurations``: any of 'inprocess', 'lockstep' (idle), 'awake' (idle, the
    supervisor holding cpu_wake_latency_us:=0), 'nice' (idle, every node at niceness -10),
    'stress' (lockstep under ``stress-ng --cpu 2``, skipped if stress-ng is missing),
    'stress_nice' (the same, every node at niceness -10), 'stock' (lockstep with rclpy's
    SingleThreadedExecutor in every node instead of LeanExecutor: SIMDAT_EXECUTOR=single),
    'events' (lockstep with rclpy's EventsExecutor in the clients; it has been seen to
    stall, so it aborts after 15 s).
    ``clients``: the active clients (default: what the scenario needs, as `simdat run`).
    ``repeat``: runs per configuration; the run of median wall time is reported.
    ``domain_id``: ROS_DOMAIN_ID of the first lockstep graph (the others count up from it).

    Returns ``{'scenario': file name, 'duration_s', 'clients': [...], 'repeat',
    'rows': [{'configuration', 'label', 'ticks', 'ms_per_tick', 'rtf', 'recording_sha256',
    'phases_ms': {backend, send, wait, write, commit} or None, 'cpu_ms_per_tick':
    {process name: ms, ..., 'total': ms} or None, 'stalled': bool}], 'identical': bool}``
    (``identical``: every row that ran recorded the same MCAP bytes). Times are wall
    milliseconds per committed tick; RTF = simulated s / wall s.
    """
    unknown = sorted(set(configurations) - set(CONFIGURATIONS))
    if unknown:
        raise ValueError(f'configurations: unknown {unknown} (known: {CONFIGURATIONS})')
    names = tuple(clients) if clients is not None else default_clients(load_scenario(scenario))
    work = Path(tempfile.mkdtemp(prefix='simdat-bench-'))
    rows: list[dict[str, Any]] = []
    next_domain = domain_id
    try:
        for configuration in configurations:
            runs: list[dict[str, Any]] = []
            stalled = False
            for attempt in range(repeat):
                config = RunConfig(
                    scenario_path=scenario, output_dir=work / f'{configuration}{attempt}',
                    seed=seed, duration_s=duration_s, clients=names,
                    stall_timeout_s=15.0 if configuration == 'events' else 60.0,
                    stall_policy='abort').validated()
                if configuration == 'inprocess':
                    runs.append(_inprocess(config))
                    continue
                stress = _stress() if configuration in STRESSED else None
                if configuration in STRESSED and stress is None:
                    break
                env = EXECUTOR_ENV.get(configuration, {})
                try:
                    summary = lockstep(config, next_domain, env,
                                       SUPERVISOR_PARAMS.get(configuration),
                                       NICE.get(configuration))
                finally:
                    next_domain += 1
                    if stress is not None:
                        stress.send_signal(signal.SIGINT)
                        stress.wait(timeout=30)
                if summary is None:
                    stalled = True
                    break
                runs.append(summary)
            if stalled or not runs:
                rows.append({'configuration': configuration, 'label': LABELS[configuration],
                             'stalled': stalled, 'skipped': not stalled})
                continue
            run = _median_run(runs)
            ticks = max(1, run['ticks'])
            rows.append({
                'configuration': configuration, 'label': LABELS[configuration],
                'ticks': run['ticks'], 'ms_per_tick': 1000.0 * run['wall_s'] / ticks,
                'rtf': run['simulated_s'] / run['wall_s'],
                'recording_sha256': file_sha256(
                    Path(run['run_dir']) / 'rosbag2' / 'recording_0.mcap'),
                'phases_ms': run.get('phases_ms'), 'cpu_ms_per_tick': run.get('cpu_ms_per_tick'),
                'exit_after_summary_s': run.get('exit_after_summary_s'),
                'outside_loop_ms_per_tick': run.get('outside_loop_ms_per_tick'),
                'stalled': False, 'skipped': False})
    finally:
        shutil.rmtree(work, ignore_errors=True)
    digests = {row['recording_sha256'] for row in rows if 'recording_sha256' in row}
    return {'scenario': scenario.name, 'duration_s': duration_s, 'clients': list(names),
            'repeat': repeat, 'rows': rows, 'identical': len(digests) == 1}


def _from_tree(tree: Path, args: argparse.Namespace, domain_id: int) -> dict[str, Any]:
    """This script run against another checkout's environment and packages."""
    scenario = tree / args.scenario.resolve().relative_to(ROOT) \
        if args.scenario.resolve().is_relative_to(ROOT) else args.scenario
    configs = ','.join(c for c in args.configs.split(',') if c in OLD_TREE_CONFIGURATIONS)
    command = (f'. {tree}/tools/env.sh && python {Path(__file__).resolve()} --json '
               f'--scenario {scenario} --duration {args.duration} --configs {configs} '
               f'--repeat {args.repeat} --domain-id {domain_id}')
    done = subprocess.run(['bash', '-c', command], capture_output=True, text=True,
                          cwd=tree, check=False)
    lines = [line for line in done.stdout.splitlines() if line.startswith('{')]
    if done.returncode != 0 or not lines:
        tail = '\n'.join(done.stderr.strip().splitlines()[-20:]) or 'no output'
        raise SystemExit(f'error: {tree}: bench failed (code {done.returncode}):\n{tail}')
    return json.loads(lines[-1])


def _print(tree: str, result: dict[str, Any]) -> None:
    print(f'{tree}: {result["scenario"]}, {result["duration_s"]:g} s simulated, '
          f'{len(result["clients"])} clients ({", ".join(result["clients"])}), median of '
          f'{result["repeat"]} run(s)')
    print(f'  {"configuration":30s} {"ms/tick":>8s} {"RTF":>6s} {"cpu ms/tick":>11s}  '
          f'{"backend":>7s} {"send":>6s} {"wait":>6s} {"write":>6s} {"commit":>6s}  sha256')
    for row in result['rows']:
        if row.get('skipped'):
            print(f'  {row["label"]:30s} skipped (stress-ng not installed)')
            continue
        if row['stalled']:
            print(f'  {row["label"]:30s} stalled: no acknowledgement (aborted)')
            continue
        cpu = row['cpu_ms_per_tick']
        phases = row['phases_ms']
        shown = ' '.join(f'{phases[p]:6.2f}' if phases else f'{"-":>6s}'
                         for p in ('backend', 'send', 'wait', 'write', 'commit'))
        print(f'  {row["label"]:30s} {row["ms_per_tick"]:8.2f} {row["rtf"]:6.2f} '
              f'{cpu["total"] if cpu else float("nan"):11.2f}  {shown}  '
              f'{row["recording_sha256"][:16]}')
        if cpu and len(cpu) > 2:
            print('  ' + ' ' * 30 + ' cpu ms/tick per process: ' + ', '.join(
                f'{name} {ms:.2f}' for name, ms in cpu.items() if name != 'total'))
        if row.get('outside_loop_ms_per_tick') is not None:
            print('  ' + ' ' * 30 + ' start-up + end of run (execute_run outside the tick '
                  f'loop): {row["outside_loop_ms_per_tick"]:.3f} ms/tick')
        if row.get('exit_after_summary_s') is not None:
            print('  ' + ' ' * 30 + ' supervisor exit after its summary: '
                  f'{row["exit_after_summary_s"]:.2f} s')
    print(f'  recordings byte-identical across the rows: {result["identical"]}')


def main(argv: list[str] | None = None) -> None:
    """The command line (see the module docstring)."""
    parser = argparse.ArgumentParser(description=(__doc__ or '').splitlines()[0])
    parser.add_argument('--duration', type=float, default=10.0, help='simulated seconds')
    parser.add_argument('--scenario', type=Path, default=SCENARIO)
    parser.add_argument('--configs', default='inprocess,lockstep,awake,stress',
                        help=f'comma-separated, of {",".join(CONFIGURATIONS)}')
    parser.add_argument('--repeat', type=int, default=1, help='runs per configuration '
                        '(the median is reported)')
    parser.add_argument('--domain-id', type=int, default=211)
    parser.add_argument('--tree', type=Path, action='append', default=[],
                        help='also measure another built checkout (first), e.g. /work/wt/before')
    parser.add_argument('--json', action='store_true', help='print one JSON line')
    args = parser.parse_args(argv)
    configurations = tuple(c for c in args.configs.split(',') if c)
    # ROS_DOMAIN_ID must stay <= 232: the other trees count down from --domain-id.
    results = [(str(tree), _from_tree(tree.resolve(), args, args.domain_id - 10 * (i + 1)))
               for i, tree in enumerate(args.tree)]
    results.append((str(ROOT), measure_configurations(
        args.scenario.resolve(), args.duration, configurations=configurations,
        repeat=args.repeat, domain_id=args.domain_id)))
    if args.json:
        print(json.dumps(results[0][1] if not args.tree else
                         {'trees': [{'tree': tree, **result} for tree, result in results]}))
        return
    print(f'{os.cpu_count()} cores; load average at the end '
          f'{" ".join(f"{x:.1f}" for x in os.getloadavg())} (a shared machine: wall times '
          'move with the other users, cpu ms/tick much less)')
    for tree, result in results:
        _print(tree, result)


if __name__ == '__main__':
    sys.exit(main())
