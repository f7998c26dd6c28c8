"""Recording throughput, the recorder's share of tick time, and peak RSS vs run length.

1. Share (``--share``: this part alone, and a JSON line): a real in-process run (kinematic
   backend, 1 min simulated, all default clients); ``RunRecorder.record_tick`` and
   ``RunRecorder.close`` (the last Parquet row groups, the MCAP summary) are timed inside the
   run, wall and CPU (thread) time: the recorder's cost per tick is their sum over the ticks.
2. Throughput and RSS: one child process per length (1, 10, 60 min simulated) drives
   ``RunRecorder`` directly with the ticks of a real 10 s drive, cycled with renumbered ticks
   and shifted times (a full 60 min in-process run takes ~9 min of simulation compute that
   says nothing about the recorder). RSS is sampled every 10 % of the run: it must stay flat.
3. Chunk bound: the same 10 s drive cycled to 2 min simulated, recorded with a chunk ending
   every CHUNK_TICKS ticks (plus fsync) against size-only chunks: recorder time per tick, MCAP
   size, and the worst-case SIGKILL loss in ticks (the bound README states).
4. Encoders (issue 14), side by side in one run on the ticks of the same 10 s drive: CDR
   encoding alone and the whole ``record_tick`` (bag only, and bag + Parquet tables), with
   today's compiled plan (``MessageCatalog.serialize``) against the rosbags path it replaced
   (``serialize_rosbags``, the reference the equality tests compare with).
Prints figures; asserts nothing (timings belong here, not in tests).

    . tools/env.sh && python bench/recording.py [--chunks | --encoders | --share]
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from simdat_supervisor.can.forensic_bus import BusWindow
from simdat_supervisor.lockstep.engine import InProcessTransport
from simdat_supervisor.recording import recorder as recording
from simdat_supervisor.run.clients import DEFAULT_CLIENTS, client_specs
from simdat_supervisor.run.session import RunConfig, execute_run
from simdat_vehicle.protocol.cdr_codec import MessageCatalog
from simdat_vehicle.protocol.step import StepResult
from simdat_vehicle.scenario.config import load_scenario

SCENARIO = Path(__file__).with_name('recording_kinematic.yaml')
TICK_NS = 20_000_000
TICKS_PER_MIN = 3000
LENGTHS_MIN = (1, 10, 60)


def _run(duration_s: float, out: Path, hook: Any = None) -> None:
    config = RunConfig(scenario_path=SCENARIO, output_dir=out, mode='inprocess',
                       duration_s=duration_s)
    scenario = load_scenario(SCENARIO)
    transport = InProcessTransport({s.name: s.factory(scenario)
                                    for s in client_specs(DEFAULT_CLIENTS)})
    execute_run(config, transport, hook)


def share() -> dict[str, float]:
    """The recorder's share of a real 1-min run: wall and CPU time of ``record_tick`` and of
    ``close`` (the last Parquet row groups, the MCAP summary), per tick."""
    spent = {'wall': 0.0, 'cpu': 0.0, 'close_wall': 0.0, 'close_cpu': 0.0}
    original, original_close = recording.RunRecorder.record_tick, recording.RunRecorder.close

    def timed(self: Any, *args: Any) -> None:
        start, start_cpu = time.perf_counter(), time.thread_time()
        original(self, *args)
        spent['wall'] += time.perf_counter() - start
        spent['cpu'] += time.thread_time() - start_cpu

    def timed_close(self: Any) -> None:
        start, start_cpu = time.perf_counter(), time.thread_time()
        original_close(self)
        spent['close_wall'] += time.perf_counter() - start
        spent['close_cpu'] += time.thread_time() - start_cpu

    recording.RunRecorder.record_tick = timed  # type: ignore[method-assign]
    recording.RunRecorder.close = timed_close  # type: ignore[method-assign]
    try:
        with tempfile.TemporaryDirectory() as folder:
            start, start_cpu = time.perf_counter(), time.thread_time()
            _run(60.0, Path(folder) / 'run')
            total, total_cpu = time.perf_counter() - start, time.thread_time() - start_cpu
    finally:
        recording.RunRecorder.record_tick = original  # type: ignore[method-assign]
        recording.RunRecorder.close = original_close  # type: ignore[method-assign]
    per_tick = {key: value / TICKS_PER_MIN * 1e3 for key, value in spent.items()}
    whole, whole_cpu = (per_tick['wall'] + per_tick['close_wall'],
                        per_tick['cpu'] + per_tick['close_cpu'])
    print(f'real 1 min run: {total / TICKS_PER_MIN * 1e3:.2f} ms/tick wall '
          f'({total_cpu / TICKS_PER_MIN * 1e3:.2f} CPU); recorder record_tick + close '
          f'{whole:.3f} ms/tick wall, {whole_cpu:.3f} ms/tick CPU '
          f'(record_tick {per_tick["cpu"]:.3f}, close {per_tick["close_cpu"]:.3f} CPU) = '
          f'{100 * whole_cpu / (total_cpu / TICKS_PER_MIN * 1e3):.1f} % of the tick CPU time')
    return {'recorder_ms_per_tick': whole, 'recorder_cpu_ms_per_tick': whole_cpu,
            'record_tick_cpu_ms_per_tick': per_tick['cpu'],
            'close_cpu_ms_per_tick': per_tick['close_cpu'],
            'run_ms_per_tick': total / TICKS_PER_MIN * 1e3,
            'run_cpu_ms_per_tick': total_cpu / TICKS_PER_MIN * 1e3}


def _capture(folder: Path) -> list[tuple[Any, dict[str, StepResult[Any]], BusWindow]]:
    captured = []
    original = recording.RunRecorder.record_tick

    def keep(self: Any, world: Any, results: Any, window: Any, period: int) -> None:
        captured.append((world, dict(results), window))
        original(self, world, results, window, period)

    recording.RunRecorder.record_tick = keep  # type: ignore[method-assign]
    _run(10.0, folder / 'capture')
    recording.RunRecorder.record_tick = original  # type: ignore[method-assign]
    return captured


def _shift(tick: int, source: tuple[Any, dict[str, StepResult[Any]], BusWindow]
           ) -> tuple[Any, dict[str, StepResult[Any]], BusWindow]:
    world, results, window = source
    offset_ns = (tick - world.tick) * TICK_NS
    moved = {name: StepResult((), dataclasses.replace(r.state, tick=tick))
             for name, r in results.items()}
    frames = tuple(dataclasses.replace(f, tick=f.tick + tick - world.tick,
                                       queued_time_ns=f.queued_time_ns + offset_ns,
                                       bus_time_ns=f.bus_time_ns + offset_ns)
                   for f in window.frames)
    return (dataclasses.replace(world, tick=tick), moved,
            dataclasses.replace(window, start_ns=window.start_ns + offset_ns,
                                end_ns=window.end_ns + offset_ns, frames=frames))


def child(minutes: int) -> None:
    with tempfile.TemporaryDirectory() as name:
        folder = Path(name)
        captured = _capture(folder)
        recorder = recording.RunRecorder(folder / 'run', client_specs(DEFAULT_CLIENTS))
        ticks = minutes * TICKS_PER_MIN
        samples, messages = [], 0
        start = time.perf_counter()
        for tick in range(ticks):
            world, results, window = _shift(tick, captured[tick % len(captured)])
            recorder.record_tick(world, results, window, TICK_NS)
            messages += 2 + len(results) + len(window.frames)
            if (tick + 1) % (ticks // 10) == 0:
                with open('/proc/self/statm') as statm:
                    samples.append(int(statm.read().split()[1]) * 4096 // 2**20)
        recorder.close()
        wall = time.perf_counter() - start
        size = sum(p.stat().st_size for p in (folder / 'run').rglob('*') if p.is_file())
    print(json.dumps({'minutes': minutes, 'ticks': ticks, 'wall_s': wall, 'messages': messages,
                      'bytes': size, 'rss_mib': samples,
                      'peak_rss_mib': resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
                      // 1024}))


def bound(chunk_ticks: int, ticks: int, chunks: int) -> str:
    if chunk_ticks < 10 ** 9:
        return str(chunk_ticks)
    return f'~{ticks // max(1, chunks)} (size-bound: depends on message sizes)'


def chunk_cost() -> None:
    from simdat_supervisor.recording import rosbag2_writer
    pinned = rosbag2_writer.CHUNK_TICKS
    ticks = 2 * TICKS_PER_MIN
    with tempfile.TemporaryDirectory() as name:
        folder = Path(name)
        captured = _capture(folder)
        real_fsync = os.fsync
        for chunk_ticks, fsync in ((10 ** 9, True), (200, True), (100, True), (pinned, True),
                                   (pinned, False), (25, True), (10, True)):
            rosbag2_writer.CHUNK_TICKS = chunk_ticks
            rosbag2_writer.os.fsync = real_fsync if fsync else (lambda fd: None)
            out = folder / f'run-{chunk_ticks}-{fsync}'
            recorder = recording.RunRecorder(out, client_specs(DEFAULT_CLIENTS), tables=False)
            shifted = [_shift(t, captured[t % len(captured)]) for t in range(ticks)]
            start = time.perf_counter()
            for world, results, window in shifted:
                recorder.record_tick(world, results, window, TICK_NS)
            recorder.close()
            wall = time.perf_counter() - start
            mcap = out / 'rosbag2' / 'recording_0.mcap'
            from mcap.reader import make_reader
            with open(mcap, 'rb') as stream:
                summary = make_reader(stream).get_summary()
            chunks = len(summary.chunk_indexes) if summary is not None else 0
            label = 'size only (256 KiB)' if chunk_ticks == 10 ** 9 else f'{chunk_ticks} ticks'
            label += '' if fsync else ', no fsync'
            print(f'chunk end {label:>20}: {wall / ticks * 1e3:.3f} ms/tick (bag only), '
                  f'{mcap.stat().st_size / 1e6:.2f} MB, {chunks} chunks, '
                  f'SIGKILL loss < {bound(chunk_ticks, ticks, chunks)} ticks')
    rosbag2_writer.CHUNK_TICKS = pinned
    rosbag2_writer.os.fsync = real_fsync


class RosbagsCatalog(MessageCatalog):
    """The encoder before issue 14: rosbags message objects and ``serialize_cdr``."""

    def serialize(self, obj: Any, type_name: str, stamp_ns: int = 0) -> bytes:
        """CDR bytes through rosbags."""
        return self.serialize_rosbags(obj, type_name, stamp_ns)

    def serialize_clock(self, time_ns: int) -> bytes:
        """Clock CDR bytes through rosbags."""
        return self.serialize_clock_rosbags(time_ns)


def _encode_all(catalog: MessageCatalog, ticks: list[Any], specs: Any) -> None:
    for world, results, window in ticks:
        stamp_ns = world.tick * TICK_NS
        catalog.serialize(world, 'simdat_msgs/msg/WorldState', stamp_ns)
        for spec in specs:
            catalog.serialize(results[spec.name].state, spec.state_type, stamp_ns)
        for frame in window.frames:
            catalog.serialize(frame, 'simdat_msgs/msg/CanFrame')
        catalog.serialize_clock(stamp_ns + TICK_NS)


def encoders(repeats: int = 3) -> None:
    specs = client_specs(DEFAULT_CLIENTS)
    with tempfile.TemporaryDirectory() as name:
        folder = Path(name)
        ticks = _capture(folder)
        n = len(ticks)
        frames = sum(len(w.frames) for _, _, w in ticks) / n
        print(f'encoders on {n} ticks of a real 10 s drive (world + {len(specs)} states + '
              f'{frames:.1f} frames + clock per tick), best of {repeats}, wall and CPU time:')
        figures: dict[str, dict[str, float]] = {}
        for label, make in (('rosbags (before)', RosbagsCatalog),
                            ('compiled plan', MessageCatalog)):
            catalog = make()
            _encode_all(catalog, ticks[:50], specs)  # warm-up: plans are built on first use
            row = figures[label] = {}
            for part, tables in (('encode only', None), ('record_tick, bag only', False),
                                 ('record_tick, bag + tables', True)):
                best = best_cpu = math.inf
                for k in range(repeats):
                    recorder = None
                    if tables is not None:
                        recorder = recording.RunRecorder(folder / f'run-{label[:3]}-{part[-4:]}'
                                                         f'-{k}', specs, catalog, tables=tables)
                    start, start_cpu = time.perf_counter(), time.process_time()
                    if recorder is None:
                        _encode_all(catalog, ticks, specs)
                    else:
                        for world, results, window in ticks:
                            recorder.record_tick(world, results, window, TICK_NS)
                    best = min(best, time.perf_counter() - start)
                    best_cpu = min(best_cpu, time.process_time() - start_cpu)
                    if recorder is not None:
                        recorder.close()
                row[part] = best / n * 1e3
                row[part + ' (cpu)'] = best_cpu / n * 1e3
        for part in next(iter(figures.values())):
            before, after = (figures[label][part] for label in figures)
            print(f'  {part:>26}: rosbags {before:.3f} ms/tick, compiled plan {after:.3f} '
                  f'ms/tick ({before / after:.1f}x)')
        print(json.dumps({'encoders_ms_per_tick': figures}))


def main() -> None:
    if sys.argv[1:] == ['--chunks']:
        chunk_cost()
        return
    if sys.argv[1:] == ['--encoders']:
        encoders()
        return
    if sys.argv[1:] == ['--share']:
        print(json.dumps({'share': share()}))
        return
    encoders()
    share()
    chunk_cost()
    for minutes in LENGTHS_MIN:
        out = subprocess.run([sys.executable, __file__, '--child', str(minutes)], check=True,
                             capture_output=True, text=True).stdout.strip().splitlines()[-1]
        r = json.loads(out)
        print(f'{minutes:3d} min simulated ({r["ticks"]} ticks): '
              f'{r["messages"] / r["wall_s"]:,.0f} msg/s, '
              f'{r["bytes"] / r["wall_s"] / 1e6:.2f} MB/s written '
              f'({r["bytes"] / 1e6:.1f} MB), {r["wall_s"] / r["ticks"] * 1e3:.2f} ms/tick, '
              f'peak RSS {r["peak_rss_mib"]} MiB, RSS at 10..100 %: {r["rss_mib"]}')


if __name__ == '__main__':
    if len(sys.argv) == 3 and sys.argv[1] == '--child':
        child(int(sys.argv[2]))
    else:
        main()
