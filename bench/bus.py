"""Throughput of the forensic bus at full load, against a real 500 kbit/s bus.

Closed loop: 50 IDs at 1 ms periods, each sender keeps a backlog of 20 frames per ID (one
20 ms tick's worth), so the bus is saturated in every window; delivered frames are replaced
at the next tick. Payloads carry a rolling counter, so frame lengths are not all cache hits.
Prints figures; asserts nothing (timings belong here, not in tests).

    . tools/env.sh && python bench/bus.py   (wall and CPU time; a JSON line at the end)
"""

from __future__ import annotations

import json
import time
from collections import Counter
from typing import Callable

from simdat_supervisor.can.bits import data_frame_bits
from simdat_supervisor.can.forensic_bus import ForensicBus
from simdat_vehicle.can.frame import CanFrame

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


def run(payload: Callable[[int, int], bytes], label: str, ticks: int = 500) -> dict[str, float]:
    data_frame_bits.cache_clear()

    def _frame(can_id: int, n: int, release_ns: int) -> CanFrame:
        return CanFrame(can_id, payload(can_id, n), sender='bench', queued_time_ns=release_ns)

    print(f'-- {label}')
    bus = ForensicBus(500_000)
    sent = Counter[int]()
    bus.submit(_frame(i, n, n * PERIOD_NS) for i in IDS for n in range(BACKLOG))
    for i in IDS:
        sent[i] = BACKLOG
    frames = 0
    bits = 0
    busy_ns = 0
    bus_s = 0.0
    started, started_cpu = time.perf_counter(), time.process_time()
    for tick in range(ticks):
        t0 = time.perf_counter()
        window = bus.advance((tick + 1) * TICK_NS)
        bus_s += time.perf_counter() - t0
        frames += len(window.frames)
        bits += window.bits
        busy_ns += window.busy_ns
        refill = Counter(f.arbitration_id for f in window.frames)
        release_ns = (tick + 1) * TICK_NS
        new = []
        for can_id in IDS:
            for _ in range(refill[can_id]):
                new.append(_frame(can_id, sent[can_id], release_ns))
                sent[can_id] += 1
        t0 = time.perf_counter()
        bus.submit(new)
        bus_s += time.perf_counter() - t0
    wall_s = time.perf_counter() - started
    cpu_s = time.process_time() - started_cpu
    sim_s = ticks * TICK_NS / 1e9
    print(f'simulated {sim_s:.1f} s of a saturated 500 kbit/s bus: {frames} frames, {bits} bits, '
          f'load {busy_ns / (ticks * TICK_NS):.4f}, pending at end {bus.pending_count}')
    print(f'real bus: {frames / sim_s:,.0f} frames/s')
    print(f'forensic bus (submit + advance): {bus_s:.3f} s wall, {frames / bus_s:,.0f} '
          f'simulated frames/s, {sim_s / bus_s:.1f}x real time')
    print(f'incl. building the frames in this script: {wall_s:.3f} s wall, '
          f'{frames / wall_s:,.0f} frames/s, {sim_s / wall_s:.1f}x real time; '
          f'{cpu_s:.3f} s CPU, {sim_s / cpu_s:.1f}x real time in CPU time (shared machine)')
    return {'bus_x_real_time': round(sim_s / bus_s, 1),
            'incl_building_x_real_time': round(sim_s / wall_s, 1),
            'incl_building_x_real_time_cpu': round(sim_s / cpu_s, 1)}


def main() -> None:
    figures = {'distinct': run(_distinct, 'every payload distinct (no content-cache hits)'),
               'steady': run(_steady, 'steady signals + alive counter (content cache hits)')}
    print(json.dumps({'bench': 'bus', **figures}))


if __name__ == '__main__':
    main()
