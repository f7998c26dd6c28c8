"""Throughput of the forensic bus at full load, against a real 500 kbit/s bus.

Closed loop: 50 IDs at 1 ms periods, each sender keeps a backlog of 20 frames per ID (one
20 ms tick's worth), so the bus is saturated in every window; delivered frames are replaced
at the next tick, in delivery order. Two payload kinds: every payload distinct (each frame
length computed afresh) and steady signals with an alive counter (lengths from the content
cache). "Including frame building" adds building each frame (payload and object) in this
script, once with ``CanFrame(...)`` and once with ``make_frame(...)`` (the same arguments and
checks without type()'s call protocol; on a tree without it, ``CanFrame`` again). Each figure
is the best of ``--repeat`` runs after one warm-up run: on a shared machine the least
disturbed run is the closest to an idle one (say so next to wall-clock figures).
Prints figures; asserts nothing (timings belong here, not in tests).

    . tools/env.sh && python bench/bus.py [--repeat 5] [--ticks 500]   (JSON line at the end)
    . tools/env.sh && python bench/bus.py --tree /work/wt/before   (before / after, alternating)

``--tree DIR`` runs this same script on another checkout's forensic bus and CanFrame (its
ros_ws/src packages first on PYTHONPATH: pure Python, no build needed), alternating with this
checkout's, ``--repeat`` rounds each, and prints the best figures of each side by side.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Callable

from simdat_supervisor.can import bits as can_bits
from simdat_supervisor.can.forensic_bus import ForensicBus
from simdat_vehicle.can import frame as frame_module
from simdat_vehicle.can.frame import CanFrame

# the tree given by --tree may predate make_frame
make_frame: Callable[..., CanFrame] = getattr(frame_module, 'make_frame', CanFrame)

TICK_NS = 20_000_000
IDS = tuple(range(0x100, 0x100 + 50))
PERIOD_NS = 1_000_000
BACKLOG = TICK_NS // PERIOD_NS


def _distinct(can_id: int, n: int) -> bytes:
    """A payload never seen before: every frame length is computed afresh."""
    return bytes((n & 0xFF, (n >> 8) & 0xFF, 0x55, 0xAA, can_id & 0xFF, 0, 0, n % 15))


def _steady(can_id: int, n: int) -> bytes:
    """Steady signals and a 4-bit alive counter 0..14: lengths come from the content cache."""
    return bytes((0x12, can_id & 0xFF, 0x34, 0x56, n % 15, 0, 0, (can_id + n % 15) & 0xFF))


def run_once(payload: Callable[[int, int], bytes], ticks: int,
             build: Callable[..., CanFrame] = CanFrame) -> dict[str, float]:
    """One closed-loop run: simulated seconds, frames, bits, and wall/CPU seconds spent."""
    for cached in ('data_frame_bits', '_header_state'):  # a --tree's lru_caches: start cold
        getattr(getattr(can_bits, cached, None), 'cache_clear', lambda: None)()
    clock, cpu = time.perf_counter, time.process_time
    bus = ForensicBus(500_000)
    bus.submit(build(i, payload(i, n), sender='bench', queued_time_ns=n * PERIOD_NS)
               for i in IDS for n in range(BACKLOG))
    sent = dict.fromkeys(IDS, BACKLOG)
    frames = bits = busy_ns = 0
    bus_s = bus_cpu_s = 0.0
    started, started_cpu = clock(), cpu()
    for tick in range(ticks):
        t0, c0 = clock(), cpu()
        window = bus.advance((tick + 1) * TICK_NS)
        bus_s += clock() - t0
        bus_cpu_s += cpu() - c0
        frames += len(window.frames)
        bits += window.bits
        busy_ns += window.busy_ns
        # Refill what the bus delivered, in delivery order (each ID stays a FIFO).
        release_ns = (tick + 1) * TICK_NS
        new = []
        for delivered in window.frames:
            can_id = delivered.arbitration_id
            n = sent[can_id]
            sent[can_id] = n + 1
            new.append(build(can_id, payload(can_id, n), sender='bench',
                             queued_time_ns=release_ns))
        t0, c0 = clock(), cpu()
        bus.submit(new)
        bus_s += clock() - t0
        bus_cpu_s += cpu() - c0
    return {'sim_s': ticks * TICK_NS / 1e9, 'frames': frames, 'bits': bits,
            'load': busy_ns / (ticks * TICK_NS), 'pending': bus.pending_count,
            'bus_s': bus_s, 'bus_cpu_s': bus_cpu_s,
            'wall_s': clock() - started, 'cpu_s': cpu() - started_cpu}


def run(payload: Callable[[int, int], bytes], label: str, ticks: int = 500,
        repeat: int = 5) -> dict[str, float]:
    """Best of ``repeat`` runs of ``run_once``; prints them and returns x-real-time figures."""
    run_once(payload, ticks)  # warm-up, not counted: a process's first run pays its arenas
    runs, made = [], []
    for index in range(repeat):  # the two builders alternate which goes first
        for build, out in ((CanFrame, runs), (make_frame, made))[::1 if index % 2 else -1]:
            out.append(run_once(payload, ticks, build))
    first = runs[0]
    sim_s, frames = first['sim_s'], first['frames']

    def best(key: str, among: list[dict[str, float]] = runs) -> float:
        return min(r[key] for r in among)

    print(f'-- {label}')
    print(f'simulated {sim_s:.1f} s of a saturated 500 kbit/s bus: {frames} frames, '
          f'{first["bits"]} bits, load {first["load"]:.4f}, pending at end {first["pending"]}'
          f' (real bus: {frames / sim_s:,.0f} frames/s)')
    print(f'forensic bus (submit + advance), best of {repeat}: {best("bus_s"):.3f} s wall '
          f'= {sim_s / best("bus_s"):.1f}x real time; {best("bus_cpu_s"):.3f} s CPU '
          f'= {sim_s / best("bus_cpu_s"):.1f}x')
    print(f'incl. building the frames: {best("wall_s"):.3f} s wall = '
          f'{sim_s / best("wall_s"):.1f}x real time, {1e6 * best("wall_s") / frames:.2f} us '
          f'per frame; {best("cpu_s"):.3f} s CPU = {sim_s / best("cpu_s"):.1f}x '
          '(wall figures inflated on a shared machine)')
    wall_s, cpu_s = best('wall_s', made), best('cpu_s', made)
    print(f'incl. building them with make_frame: {wall_s:.3f} s wall = {sim_s / wall_s:.1f}x '
          f'real time, {1e6 * wall_s / frames:.2f} us per frame; {cpu_s:.3f} s CPU = '
          f'{sim_s / cpu_s:.1f}x')
    return {'bus_x_real_time': round(sim_s / best('bus_s'), 1),
            'bus_x_real_time_cpu': round(sim_s / best('bus_cpu_s'), 1),
            'incl_building_x_real_time': round(sim_s / best('wall_s'), 1),
            'incl_building_x_real_time_cpu': round(sim_s / best('cpu_s'), 1),
            'incl_make_frame_x_real_time': round(sim_s / wall_s, 1),
            'incl_make_frame_x_real_time_cpu': round(sim_s / cpu_s, 1)}


def _tree_figures(tree: Path | None, ticks: int) -> dict[str, dict[str, float]]:
    """One run of this script (repeat 1) in a subprocess, on ``tree``'s packages if given."""
    env = dict(os.environ)
    if tree is not None:
        src = tree.resolve() / 'ros_ws' / 'src'
        paths = [str(src / p) for p in ('simdat_supervisor', 'simdat_vehicle')]
        env['PYTHONPATH'] = os.pathsep.join([*paths, env.get('PYTHONPATH', '')])
    out = subprocess.run([sys.executable, __file__, '--repeat', '1', '--ticks', str(ticks)],
                         env=env, check=True, capture_output=True, text=True).stdout
    line = json.loads(out.strip().splitlines()[-1])
    return {k: line[k] for k in ('distinct', 'steady')}


def compare(tree: Path, ticks: int, rounds: int) -> None:
    """Alternate this checkout and ``tree``, best of ``rounds`` each, side by side."""
    best: dict[str, dict[str, dict[str, float]]] = {'before': {}, 'after': {}}
    for _ in range(rounds):
        for label, where in (('before', tree), ('after', None)):
            for kind, figures in _tree_figures(where, ticks).items():
                mine = best[label].setdefault(kind, {})
                for key, value in figures.items():
                    mine[key] = max(value, mine.get(key, 0.0))
    print(f'before = {tree}, after = this checkout; best of {rounds} alternating runs each '
          '(x real time; wall figures inflated on a shared machine)')
    for kind in ('distinct', 'steady'):
        for key in best['after'][kind]:
            print(f'{kind:>8s} {key:<30s} {best["before"][kind][key]:7.1f} -> '
                  f'{best["after"][kind][key]:7.1f}')
    print(json.dumps({'bench': 'bus', 'tree': str(tree), 'rounds': rounds, **best}))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--repeat', type=int, default=5, help='best of N runs (default 5)')
    parser.add_argument('--ticks', type=int, default=500, help='20 ms ticks per run')
    parser.add_argument('--tree', type=Path, default=None,
                        help='another checkout to compare with (before / after)')
    args = parser.parse_args()
    if args.tree is not None:
        compare(args.tree, args.ticks, args.repeat)
        return
    figures = {
        'distinct': run(_distinct, 'every payload distinct (no content-cache hits)',
                        args.ticks, args.repeat),
        'steady': run(_steady, 'steady signals + alive counter (content cache hits)',
                      args.ticks, args.repeat)}
    print(json.dumps({'bench': 'bus', 'repeat': args.repeat, **figures}))


if __name__ == '__main__':
    main()
