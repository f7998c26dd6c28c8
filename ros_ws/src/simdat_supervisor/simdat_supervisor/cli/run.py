"""`simdat run`: a scenario in lockstep (one process per node) or inprocess mode.

``--interconnect live`` bridges the bus to a python-can bus (default SocketCAN vcan0; e.g.
``--can-interface udp_multicast --can-channel 239.74.163.2 --can-option port=43113``).
Live runs are not reproducible by design: outside traffic and host timing enter the graph.
"""

from __future__ import annotations

import argparse
import gc
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Any

from simdat_ids.demo import DEMO_SCENARIO_PATH
from simdat_ids.evaluation.sim_eval import summarize_run
from simdat_supervisor.can.bus_client import open_bridge
from simdat_supervisor.can.live_bus import DEFAULT_CHANNEL, DEFAULT_INTERFACE
from simdat_supervisor.errors import EXIT_INTERRUPTED, ConfigError, SimdatError, StallError
from simdat_supervisor.lockstep.engine import Commit, InProcessTransport
from simdat_supervisor.recording.integrity import load_signing_key, sign_manifest
from simdat_supervisor.recording.manifest import read_manifest
from simdat_supervisor.run.clients import CLIENTS, DEFAULT_CLIENTS, client_specs, default_clients
from simdat_supervisor.run.cpu_wake import NOT_REQUESTED
from simdat_supervisor.run.graph_runner import LockstepGraph, default_domain_id
from simdat_supervisor.run.progress import Progress
from simdat_supervisor.run.session import (
    INTERCONNECTS,
    MODES,
    RunConfig,
    client_params,
    execute_run,
    load_run_scenario,
    planned_ticks,
)
from simdat_vehicle.outputs import check_outputs
from simdat_vehicle.scenario.config import load_scenario


def add_subparser(subparsers: Any) -> None:
    """Register simdat run."""
    parser = subparsers.add_parser('run', help='run a scenario and record it',
                                   description=__doc__)
    parser.add_argument('--scenario', type=Path, default=DEMO_SCENARIO_PATH,
                        help='scenario YAML (default: the demo, the default highway drive '
                        'with an RPM masquerade)')
    parser.add_argument('--seed', type=int, default=42, help='run seed (default 42)')
    parser.add_argument('--mode', choices=MODES, default='lockstep')
    parser.add_argument('--interconnect', choices=INTERCONNECTS, default='forensic',
                        help='forensic (simulated, deterministic) or live (python-can bridge)')
    parser.add_argument('--can-interface', default=DEFAULT_INTERFACE, metavar='NAME',
                        help=f'live: python-can interface (default {DEFAULT_INTERFACE})')
    parser.add_argument('--can-channel', default=DEFAULT_CHANNEL, metavar='CHANNEL',
                        help=f'live: python-can channel (default {DEFAULT_CHANNEL})')
    parser.add_argument('--can-option', action='append', default=[], metavar='KEY=VALUE',
                        help='live: python-can bus kwarg, repeatable (e.g. port=43113)')
    parser.add_argument('--duration', type=float, default=None, metavar='S',
                        help='simulated seconds (default: the scenario\'s)')
    parser.add_argument('--tick-period', type=float, default=None, metavar='S',
                        help='logical step in s (default: the scenario\'s, 20 ms)')
    parser.add_argument('--out', type=Path, default=None, metavar='DIR',
                        help='run folder (default: runs/<scenario>-seed<seed>-<mode>[-N])')
    parser.add_argument('--clients', default=None,
                        help=f'comma-separated active clients (known: {",".join(CLIENTS)}; '
                        f'default: {",".join(DEFAULT_CLIENTS)}, plus attacker when the '
                        'scenario has attacks)')
    parser.add_argument('--stall-timeout', type=float, default=5.0, metavar='S')
    parser.add_argument('--stall-policy', choices=('wait', 'abort'), default='wait')
    parser.add_argument('--domain-id', type=int, default=None,
                        help='ROS_DOMAIN_ID of the graph (default: $ROS_DOMAIN_ID or per pid)')
    parser.add_argument('--quiet', action='store_true', help='do not stream node logs')
    parser.add_argument('--cpu-wake-latency-us', type=int, default=NOT_REQUESTED, metavar='US',
                        help='lockstep: while the run lasts, CPUs wake within US microseconds '
                        '(PM QoS via /dev/cpu_dma_latency, needs root; 0: idle CPUs poll, the '
                        'fastest wake-ups on a VM; default: leave the system as it is)')
    parser.add_argument('--nice', type=int, default=None, metavar='N',
                        help='lockstep: run every node at niceness N (-20..19; below 0 the graph '
                        'is served before other work of the host, needs root or CAP_SYS_NICE; '
                        'wall time only, the recording is the same)')
    parser.add_argument('--sign-key', type=Path, default=None, metavar='KEY.pem',
                        help='sign the manifest with this Ed25519 private key (PEM)')
    parser.add_argument('--report', nargs='?', const='', default=None, metavar='FILE',
                        help='at the end, write the run\'s report (`simdat report`) to FILE.png '
                        'or FILE.html (default: RUN.report.png next to the run folder)')
    parser.set_defaults(handler=run)


def default_run_dir(scenario: Path, seed: int, mode: str) -> Path:
    """runs/<scenario>-seed<seed>-<mode>, numbered if that exists."""
    base = Path('runs') / f'{scenario.stem}-seed{seed}-{mode}'
    candidate, n = base, 1
    while candidate.exists():
        n += 1
        candidate = base.with_name(f'{base.name}-{n}')
    return candidate


def config_from_args(args: argparse.Namespace) -> RunConfig:
    """The run configuration from the command line, validated before anything starts."""
    if args.clients is None:
        clients = default_clients(load_scenario(args.scenario))
    else:
        clients = tuple(c.strip() for c in args.clients.split(',') if c.strip())
    out = args.out if args.out is not None else default_run_dir(args.scenario, args.seed,
                                                                  args.mode)
    check_outputs([('--out', out)], [('--scenario', args.scenario)])
    config = RunConfig(scenario_path=args.scenario, output_dir=out, seed=args.seed,
                       mode=args.mode, interconnect=args.interconnect,
                       duration_s=args.duration, tick_period_s=args.tick_period,
                       clients=clients,
                       stall_timeout_s=args.stall_timeout,
                       stall_policy=args.stall_policy, can_interface=args.can_interface,
                       can_channel=args.can_channel,
                       can_options=','.join(args.can_option)).validated()
    warnings: list[str] = []
    load_run_scenario(config, warnings)  # a bad scenario fails here, before any process starts
    for line in warnings:
        print(f'warning: {line}', file=sys.stderr)
    return config


def run_inprocess(config: RunConfig) -> dict[str, Any]:
    """Run every client core in this process (no DDS); returns the run summary."""
    specs = client_specs(config.clients)
    scenario = load_run_scenario(config)
    params = client_params(config)
    cores: dict[str, Any] = {}
    try:
        for spec in specs:
            cores[spec.name] = spec.factory(scenario, **params.get(spec.name, {}))
        transport = InProcessTransport(cores)
        _, ticks = planned_ticks(config, scenario)
        progress = Progress(ticks, 'inprocess')

        def on_commit(commit: Commit) -> None:
            progress.update(commit.world.tick + 1)

        start = time.monotonic()  # wall time for the summary only
        outcome = execute_run(config, transport, on_commit, scenario=scenario)
    finally:
        for core in cores.values():  # the Live Mode bus holds a socket
            close = getattr(core, 'close', None)
            if close is not None:
                close()
    return {'run_dir': str(outcome.run_dir), 'ticks': outcome.ticks_committed,
            'ticks_planned': outcome.ticks_planned, 'simulated_s': outcome.simulated_s,
            'wall_s': time.monotonic() - start, 'recording_sha256': outcome.recording_sha256,
            'interrupted': outcome.interrupted}


def run_lockstep(config: RunConfig, domain_id: int, quiet: bool,
                 cpu_wake_latency_us: int = NOT_REQUESTED,
                 nice: int | None = None) -> dict[str, Any]:
    """Run the graph, one process per node, on ROS_DOMAIN_ID domain_id; returns the run summary."""
    def log(line: str) -> None:
        print(line, file=sys.stderr, flush=True)

    if config.interconnect == 'live':  # fail here, in one line, before any node starts
        open_bridge(config.can_interface, config.can_channel, config.can_options).close()
    print(f'{config.mode} graph on ROS_DOMAIN_ID={domain_id}: supervisor + '
          f'{", ".join(sorted(config.clients))}', file=sys.stderr)
    # Ctrl-C or `kill -INT` stops the graph even when the runner was started with SIGINT
    # ignored (a background job of a non-interactive shell inherits SIG_IGN). Handlers can only
    # be set in the main thread (a sweep worker runs this in another one).
    main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGINT, signal.default_int_handler) if main_thread else None
    try:
        wake = ({} if cpu_wake_latency_us == NOT_REQUESTED
                else {'cpu_wake_latency_us': cpu_wake_latency_us})
        with LockstepGraph(config, domain_id=domain_id, log=None if quiet else log,
                           supervisor_params=wake, nice=nice) as graph:
            graph.start_clients()
            graph.start_supervisor()
            try:
                result = graph.wait_supervisor()
            except KeyboardInterrupt:   # Ctrl-C: the supervisor stops at a tick boundary
                result = graph.interrupt()
                if result.summary is None:
                    raise
    finally:
        if main_thread:
            signal.signal(signal.SIGINT, previous)
    if result.returncode == 130 and result.summary is not None:
        result.summary['interrupted'] = result.summary.get('interrupted') or 'SIGINT'
        return result.summary
    if result.returncode == 3:
        raise StallError('the supervisor aborted on a stall; the recording in '
                         f'{config.output_dir} holds every committed tick')
    if result.returncode != 0 or result.summary is None:
        raise SimdatError(f'the supervisor exited with code {result.returncode} '
                          '(see its log above)')
    return result.summary


def print_summary(config: RunConfig, summary: dict[str, Any]) -> None:
    """Print ticks, wall time, real-time factor, hashes and the detection figures of a run."""
    wall_s = summary['wall_s']
    rtf = summary['simulated_s'] / wall_s if wall_s > 0 else float('inf')
    processes = {'lockstep': 'one process per node',
                 'async': 'one process per node, wall-clock timers, no barrier'}.get(
                     config.mode, 'one process, no DDS')
    lines = [
        f'run:        {summary["run_dir"]}',
        f'mode:       {config.mode} ({len(config.clients)} clients, {processes}), '
        f'{config.interconnect} bus, seed {config.seed}',
        f'ticks:      {summary["ticks"]}/{summary["ticks_planned"]} '
        f'({summary["simulated_s"]:.2f} s simulated)',
        f'wall time:  {wall_s:.2f} s ({1000 * wall_s / max(1, summary["ticks"]):.2f} ms/tick)',
        f'RTF:        {rtf:.2f}',
        f'recording:  sha256 {summary["recording_sha256"]}',
    ]
    if config.mode == 'async':
        lines.append('            (async: NOT reproducible by design; host timing decides '
                     'what each step sees)')
    if config.interconnect == 'live':
        lines.insert(2, f'live bus:   {config.can_interface} {config.can_channel} '
                     '(not reproducible by design)')
    print('\n'.join(lines))
    manifest = read_manifest(Path(summary['run_dir']))
    print('streams:')
    for topic, digest in manifest['streams'].items():
        print(f'  {topic:32s} {digest}')
    if 'ids' in config.clients:
        print('detection (per frame, IDS in the loop):')
        for line in summarize_run(Path(summary['run_dir'])).lines():
            print(f'  {line}')


def run(args: argparse.Namespace) -> int:
    """Run and record a scenario in the chosen mode."""
    config = config_from_args(args)
    if not NOT_REQUESTED <= args.cpu_wake_latency_us <= 2 ** 31 - 1:
        raise ConfigError(f'--cpu-wake-latency-us: {args.cpu_wake_latency_us} is not in '
                          '[-1, 2147483647]')
    if args.nice is not None and not -20 <= args.nice <= 19:
        raise ConfigError(f'--nice: {args.nice} is not in [-20, 19]')
    if args.nice is not None and config.mode == 'inprocess':
        raise ConfigError('--nice: lockstep and async graphs only; run an in-process run '
                          'under your shell\'s nice')
    if args.sign_key is not None:
        load_signing_key(args.sign_key)   # a bad key fails now, not after the run
    if config.mode == 'inprocess':
        summary = run_inprocess(config)
        # The run's models, backend and recorder hold reference cycles: free them now, so
        # the end-of-run scoring below reuses their memory instead of adding to the peak.
        gc.collect()
    else:
        domain_id = args.domain_id if args.domain_id is not None else default_domain_id()
        summary = run_lockstep(config, domain_id, args.quiet, args.cpu_wake_latency_us,
                               args.nice)
    if args.sign_key is not None:
        key_id = sign_manifest(Path(summary['run_dir']), args.sign_key)
        print(f'signed:     ed25519 key sha256 {key_id}')
    print_summary(config, summary)
    if args.report is not None:
        from simdat_supervisor.cli.report import write_report  # matplotlib only when asked
        out = write_report(Path(summary['run_dir']), Path(args.report) if args.report else None)
        print(f'report:     {out}')
    if summary.get('interrupted'):
        print(f'interrupted ({summary["interrupted"]}): {summary["ticks"]} of '
              f'{summary["ticks_planned"]} ticks committed and recorded in '
              f'{summary["run_dir"]} (manifest complete: false)', file=sys.stderr)
        return EXIT_INTERRUPTED
    return 0
