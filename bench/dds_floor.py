"""The floor of the lockstep tick protocol on this machine: the graph's calls, and no work.

    . tools/env.sh && python bench/dds_floor.py [--ticks 1000] [--servers 1,5] [--json]
        [--no-awake]

What a lockstep tick cannot go below with rclpy and the RMW here, whatever the models cost:
one caller process calls a service in each of N server processes per tick (std_srvs/Trigger:
an empty request and a two-field response) and waits for every response, as the supervisor
does with its 5 clients; each server answers at once. Both sides spin ``LeanExecutor`` (the
graph's executor: a cached wait set, a ``spin_once`` loop), one node per process, the RMW and
its transports as the graph gets them. Per row: wall ms per tick (median over the ticks after
a warm-up of 100) and the CPU ms per tick of every process together (``/proc``), which on a 2-core
machine bounds the wall time of a graph that also computes. ``--servers 0`` is not a row: the
caller alone makes no call.

Compare with ``bench/lockstep.py`` (the real graph, same scenario shape: 5 clients). Prints
figures and, with ``--json``, one JSON line; asserts nothing.

Each server count is measured twice, one row after the other: with the system's CPU idle
states, and ``awake``: with a CPU wake-up latency request of 0 us held by this process
(run/cpu_wake.py, what the supervisor's ``cpu_wake_latency_us:=0`` does; needs root, else the
row says it was not held). ``--no-awake`` measures the first only.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from simdat_supervisor.run.cpu_wake import NOT_REQUESTED, CpuWakeLatency

WARMUP_TICKS = 100
READY_TIMEOUT_S = 30.0


def _serve(name: str) -> int:
    """A server process: one node answering ``/dds_floor/NAME`` until shut down."""
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from std_srvs.srv import Trigger

    from simdat_vehicle.ros.lean_executor import LeanExecutor

    rclpy.init()
    node = rclpy.create_node(f'dds_floor_{name}')

    def answer(_request: Any, response: Any) -> Any:
        response.success = True
        return response

    node.create_service(Trigger, f'/dds_floor/{name}', answer)
    executor = LeanExecutor()
    executor.add_node(node)
    try:
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.25)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def _cpu_s(pid: int) -> float:
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def measure(servers: int, ticks: int) -> dict[str, Any]:
    """One row: ``servers`` server processes, ``ticks`` ticks of one call to each."""
    import rclpy
    from std_srvs.srv import Trigger

    from simdat_vehicle.ros.lean_executor import LeanExecutor

    names = [f's{i}' for i in range(servers)]
    procs = [subprocess.Popen([sys.executable, __file__, '--serve', n]) for n in names]
    rclpy.init()
    node = rclpy.create_node('dds_floor_caller')
    executor = LeanExecutor()
    executor.add_node(node)
    clients = [node.create_client(Trigger, f'/dds_floor/{n}') for n in names]
    try:
        deadline = time.monotonic() + READY_TIMEOUT_S
        while not all(c.service_is_ready() for c in clients):
            if time.monotonic() > deadline:
                raise SystemExit(f'error: servers not ready within {READY_TIMEOUT_S} s')
            executor.spin_once(timeout_sec=0.05)
        request = Trigger.Request()
        wall: list[float] = []
        cpu0 = 0.0
        for k in range(WARMUP_TICKS + ticks):
            if k == WARMUP_TICKS:
                cpu0 = time.process_time() + sum(_cpu_s(p.pid) for p in procs)
                start = time.perf_counter()
            t0 = time.perf_counter()
            futures = [c.call_async(request) for c in clients]
            while not all(f.done() for f in futures):
                executor.spin_once(timeout_sec=1.0)
            if k >= WARMUP_TICKS:
                wall.append(time.perf_counter() - t0)
        total_s = time.perf_counter() - start
        cpu_s = time.process_time() + sum(_cpu_s(p.pid) for p in procs) - cpu0
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
        for p in procs:
            p.terminate()
        for p in procs:
            p.wait(timeout=10)
    return {'servers': servers, 'ticks': ticks, 'awake': False,
            'ms_per_tick_median': 1000 * statistics.median(wall),
            'ms_per_tick_mean': 1000 * total_s / ticks,
            'cpu_ms_per_tick': 1000 * cpu_s / ticks}


def main(argv: list[str] | None = None) -> int:
    """Print one row per server count."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--ticks', type=int, default=1000)
    parser.add_argument('--servers', default='1,5', help='comma-separated server counts')
    parser.add_argument('--json', action='store_true')
    parser.add_argument('--no-awake', action='store_true',
                        help='skip the rows with the CPU wake-up latency request')
    parser.add_argument('--serve', help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.serve:
        return _serve(args.serve)
    counts = [int(x) for x in args.servers.split(',')]
    if args.ticks < 1 or any(n < 1 for n in counts):
        parser.error('--ticks and every --servers count must be >= 1')
    rows = []
    print(f'{os.cpu_count()} cores; load average {" ".join(f"{x:.1f}" for x in os.getloadavg())};'
          f' RMW {os.environ.get("RMW_IMPLEMENTATION", "default")}')
    print(f'{"servers":>7} {"CPU idle states":<28} {"ms/tick median":>14} {"ms/tick mean":>12}'
          f' {"cpu ms/tick":>11}')
    for n in counts:
        for awake in (False,) if args.no_awake else (False, True):
            with CpuWakeLatency(0 if awake else NOT_REQUESTED) as wake:
                row = {**measure(n, args.ticks), 'awake': wake.held}
            rows.append(row)
            state = 'polling (latency 0 us)' if row['awake'] else (
                "the system's" if not awake else 'not held: ' + wake.status.split(': ')[-1])
            print(f'{n:>7} {state:<28.28} {row["ms_per_tick_median"]:>14.3f}'
                  f' {row["ms_per_tick_mean"]:>12.3f} {row["cpu_ms_per_tick"]:>11.3f}')
    if args.json:
        print(json.dumps({'rows': rows}))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
