"""Cost of the in-loop (streaming) IDS per frame and per tick (issue 14 target: <= 20 us/frame).

Two workloads, each fed tick by tick to a fresh ``StreamingDetector`` (frames are prepared
first, outside the timing; SecOC verification included where the run has it), on its
per-frame path (the default, ``detection/frame_stream.py``) and, with ``--compare``, on the
vectorised context path too (``per_frame=False``, the path before issue 14's per-frame work):

- sim: the frames the IDS client was handed per tick in an in-process run of a scenario
  (default: the demo drive, 30 s), with the scenario's profile and model (simdat_profile.yaml,
  sim_model.json);
- road: each shared ROAD capture cut into 20 ms slices, with road_profile.yaml and the
  shipped road_model.json (clock-offset periodicity); skipped when /work/shared/data is absent.

The ``client:`` row is the lockstep IDS client itself (``IdsClient.step``, the glue included:
frames to a batch, the rules, the silence monitor, alerts to the recorded IdsState) on the
requests of the same run, per tick. ``--tree DIR`` first runs this script on another
checkout's packages (its ros_ws/src first on the path; the frames are the same, recordings
being byte-identical) and prints its table too: before / after in one command.

``--rules`` adds the CPU time per tick spent in each rule's per-frame entry point (sim
workload). ``--offline`` adds the offline throughput of ``bench/ids.py`` (frames/s of one
``Detector.detect_columns`` over each ROAD capture, both rule sets) measured in the same run.
Best of ``--repeats`` passes, wall time and (the machine is shared) CPU time of this process;
us/tick counts ticks that delivered frames. Prints a table and, with ``--json``, one JSON line.
Run: bash -c '. tools/env.sh && python bench/ids_stream.py [--json] [--compare] [--offline]
[--scenario F] [--tree /work/wt/s5start]'
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from common import shared_data

from simdat_ids.detection.detector import Detector, StreamingDetector
from simdat_ids.detection.frames import FrameBatch
from simdat_ids.detection.ids_client import IdsClient
from simdat_ids.detection.ids_state import IdsState
from simdat_ids.detection.model import Model
from simdat_ids.detection.profile import load_profile
from simdat_ids.evaluation.log_reader import read_log
from simdat_ids.rules.secoc_rule import SecOcContext
from simdat_supervisor.lockstep.engine import InProcessTransport
from simdat_supervisor.run.clients import client_specs, default_clients
from simdat_supervisor.run.session import RunConfig, execute_run, load_run_scenario
from simdat_vehicle.protocol.step import StepRequest, StepResult

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / 'ros_ws/src/simdat_ids/simdat_ids/config'
TICK_NS = 20_000_000
SEED = 7  # the sim workload's run seed


class _Tap:
    """The IDS client of the run, keeping the frames it was handed per tick."""

    def __init__(self, client: IdsClient) -> None:
        self.client = client
        self.batches: list[FrameBatch] = []
        self.requests: list[StepRequest] = []

    def step(self, request: StepRequest) -> StepResult[IdsState]:
        self.batches.append(FrameBatch.from_frames(request.rx_frames))
        self.requests.append(request)
        return self.client.step(request)

    def __getattr__(self, name: str) -> Any:
        return getattr(self.client, name)


def sim_ticks(scenario: Path) -> tuple[Detector, list[FrameBatch], _Tap]:
    """The IDS client's rules (as a Detector), its per-tick frames from an in-process run and
    the tap holding the client and its requests."""
    with tempfile.TemporaryDirectory() as tmp:
        config = RunConfig(scenario_path=scenario, output_dir=Path(tmp) / 'run', seed=SEED,
                           mode='inprocess')
        config = replace(config, clients=default_clients(load_run_scenario(config)))
        config = config.validated()
        loaded = load_run_scenario(config)
        cores: dict[str, Any] = {s.name: s.factory(loaded) for s in client_specs(config.clients)}
        tap = _Tap(cores['ids'])
        cores['ids'] = tap
        execute_run(config, InProcessTransport(cores))
    rules = tap.client.detector  # the built-in rules' plug-in, as the run left it
    context = SecOcContext(config.seed, rules.secoc_key, rules.tick_period_ns,
                           rules.profile.secoc_window_ticks)
    return Detector(rules.profile, rules.model, context), tap.batches, tap


def measure_client(tap: _Tap, seed: int, repeats: int) -> dict[str, float]:
    """Best-of-``repeats`` cost of the IDS client's ``step`` on the run's requests, reset
    before each pass."""
    requests = tap.requests
    frames = sum(len(r.rx_frames) for r in requests)
    best = cpu = float('inf')
    for _ in range(repeats):
        tap.client.reset(seed, requests[0].tick_period_ns)
        t0, c0 = time.perf_counter(), time.process_time()
        for request in requests:
            tap.client.step(request)
        best = min(best, time.perf_counter() - t0)
        cpu = min(cpu, time.process_time() - c0)
    busy = max(sum(1 for r in requests if r.rx_frames), 1)
    return {'frames': frames, 'ticks': len(requests), 'frames_per_tick': frames / busy,
            'us_per_frame': best / frames * 1e6, 'us_per_tick': best / busy * 1e6,
            'cpu_us_per_frame': cpu / frames * 1e6, 'cpu_us_per_tick': cpu / busy * 1e6}


def _tree_rows(tree: Path, argv: list[str]) -> dict[str, Any]:
    """This script's JSON line on ``tree``'s packages, in a subprocess."""
    env = dict(os.environ)
    src = tree.resolve() / 'ros_ws' / 'src'
    paths = [str(src / pkg) for pkg in ('simdat_ids', 'simdat_vehicle', 'simdat_supervisor')]
    env['PYTHONPATH'] = os.pathsep.join([*paths, env.get('PYTHONPATH', '')])
    result = subprocess.run([sys.executable, __file__, *argv, '--json'], env=env, check=True,
                            capture_output=True, text=True)
    return dict(json.loads(result.stdout.strip().splitlines()[-1]))


def _print_rows(rows: dict[str, dict[str, float]], title: str) -> None:
    print(title)
    print(f'{"workload":<49} {"frames":>7} {"ticks":>6} {"frames/tick":>11} {"us/frame":>9}'
          f' {"us/tick":>9} {"cpu us/frame":>12}')
    for name, r in rows.items():
        print(f'{name:<49} {r["frames"]:>7} {r["ticks"]:>6} {r["frames_per_tick"]:>11.1f}'
              f' {r["us_per_frame"]:>9.1f} {r["us_per_tick"]:>9.1f}'
              f' {r["cpu_us_per_frame"]:>12.1f}')


def road_ticks(log: Path) -> list[FrameBatch]:
    """A capture cut into consecutive 20 ms slices of its own time."""
    batch, _ = read_log(log)
    t = batch.time_ns - batch.time_ns[0]
    edges = np.searchsorted(t, np.arange(0, int(t[-1]) + TICK_NS, TICK_NS), side='left')
    edges = np.append(edges, len(batch))
    return [batch.take(slice(int(a), int(b))) for a, b in zip(edges[:-1], edges[1:],
                                                              strict=True)]


def measure(detector: Detector, ticks: list[FrameBatch], repeats: int,
            per_frame: bool = True) -> dict[str, float]:
    """Best-of-``repeats`` cost of feeding ``ticks`` to a fresh streaming detector."""
    frames = sum(len(b) for b in ticks)
    best = cpu = float('inf')
    for _ in range(repeats):
        # A fresh detector per pass (the SecOC verifier remembers freshness values).
        stream = StreamingDetector(Detector(detector.profile, detector.model, detector.secoc),
                                   per_frame=per_frame)
        t0, c0 = time.perf_counter(), time.process_time()
        for batch in ticks:
            stream.feed_batch(batch)
        best = min(best, time.perf_counter() - t0)
        cpu = min(cpu, time.process_time() - c0)
    busy = max(sum(1 for b in ticks if len(b)), 1)
    return {'frames': frames, 'ticks': len(ticks), 'frames_per_tick': frames / busy,
            'us_per_frame': best / frames * 1e6, 'us_per_tick': best / busy * 1e6,
            'cpu_us_per_frame': cpu / frames * 1e6}


class _RuleTimes:
    """CPU time [s] spent in each rule's entry point while installed (bench only)."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = {}
        self._undo: list[tuple[Any, str, Any]] = []

    def wrap(self, owner: Any, attr: str, label: str, static: bool = False) -> None:
        original = getattr(owner, attr)

        def timed(*args: Any, **kwargs: Any) -> Any:
            c0 = time.process_time()
            try:
                return original(*args, **kwargs)
            finally:
                self.seconds[label] = self.seconds.get(label, 0.0) + time.process_time() - c0

        self._undo.append((owner, attr, owner.__dict__[attr]))
        setattr(owner, attr, staticmethod(timed) if static else timed)

    def restore(self) -> None:
        for owner, attr, original in reversed(self._undo):
            setattr(owner, attr, original)


def rule_breakdown(detector: Detector, ticks: list[FrameBatch]) -> dict[str, float]:
    """CPU microseconds per tick with frames spent in each rule's per-frame path (one pass;
    the timer calls, one pair per rule and frame, are included in the figures)."""
    from simdat_ids.rules.burst_stream import BurstStream
    from simdat_ids.rules.clock_offset import GridTracker
    from simdat_ids.rules.frame_view import FrameView
    from simdat_ids.rules.integrity_stream import IntegrityStream
    from simdat_ids.rules.kinematic_stream import KinematicStream
    from simdat_ids.rules.periodicity_stream import PeriodicityStream
    from simdat_ids.rules.range_stream import RangeStream
    from simdat_ids.rules.secoc_rule import SecOcChecker

    times = _RuleTimes()
    for owner, attr, label in ((PeriodicityStream, 'frame', 'periodicity'),
                               (GridTracker, 'feed', 'clock_offset'),
                               (RangeStream, 'frame', 'range'), (BurstStream, 'frame', 'burst'),
                               (KinematicStream, 'frame', 'kinematic'),
                               (KinematicStream, 'end_batch', 'kinematic_track'),
                               (IntegrityStream, 'frame', 'integrity'),
                               (SecOcChecker, 'check_frame', 'secoc'),
                               (FrameView, 'decode', 'decode')):
        times.wrap(owner, attr, label)
    try:
        stream = StreamingDetector(Detector(detector.profile, detector.model, detector.secoc))
        c0 = time.process_time()
        for batch in ticks:
            stream.feed_batch(batch)
        total = time.process_time() - c0
    finally:
        times.restore()
    busy = max(sum(1 for b in ticks if len(b)), 1)
    out = {k: v / busy * 1e6 for k, v in sorted(times.seconds.items())}
    out['other'] = (total - sum(times.seconds.values())) / busy * 1e6
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--scenario', type=Path, default=CONFIG / 'scenarios' / 'demo.yaml')
    parser.add_argument('--repeats', type=int, default=3)
    parser.add_argument('--json', action='store_true', help='also print one JSON line')
    parser.add_argument('--rules', action='store_true',
                        help='also print CPU us per tick spent in each rule (sim workload)')
    parser.add_argument('--compare', action='store_true',
                        help='also measure the vectorised context path (per_frame=False)')
    parser.add_argument('--offline', action='store_true',
                        help="also measure bench/ids.py's offline frames/s in this run")
    parser.add_argument('--tree', type=Path, action='append', default=[],
                        help='another checkout measured first, same options (before / after)')
    args = parser.parse_args(argv)
    sub = [*(['--compare'] if args.compare else []), '--scenario', str(args.scenario),
           '--repeats', str(args.repeats)]
    trees = {str(tree): _tree_rows(tree, sub) for tree in args.tree}
    paths = [('per_frame', True)] + ([('vectorised', False)] if args.compare else [])
    workloads: list[tuple[str, Detector, list[FrameBatch]]] = []
    detector, ticks, tap = sim_ticks(args.scenario)
    workloads.append((f'sim:{args.scenario.stem}', detector, ticks))
    breakdown = rule_breakdown(detector, ticks) if args.rules else {}
    road = shared_data('road')
    if (road / 'metadata.json').is_file():
        road_detector = Detector(load_profile(CONFIG / 'road_profile.yaml'),
                                 Model.load(CONFIG / 'road_model.json'))
        for log in sorted(road.glob('*_attack_1.log')):
            workloads.append((f'road:{log.stem}', road_detector, road_ticks(log)))
    else:
        print(f'ROAD data not found at {road}; sim only')
    rows: dict[str, dict[str, float]] = {}
    for name, det, parts in workloads:
        for label, per_frame in paths:
            key = name if label == 'per_frame' else f'{name} [{label}]'
            rows[key] = measure(det, parts, args.repeats, per_frame)
    rows[f'client:{args.scenario.stem}'] = measure_client(tap, SEED, args.repeats)
    offline: dict[str, Any] = {}
    if args.offline:
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        import ids as offline_bench

        offline = offline_bench.measure_all(road)
    for tree, doc in trees.items():
        _print_rows(doc['workloads'], tree)
    _print_rows(rows, str(ROOT))
    if breakdown:
        print(f'CPU us per tick by rule, sim:{args.scenario.stem} (one pass, timers included):')
        for name, us in breakdown.items():
            print(f'  {name:<14} {us:>8.1f}')
    if offline:
        print('offline (bench/ids.py, same run):')
        for name, r in offline.items():
            print(f'  {name:<40} {r["frames_per_s"]:>12,.0f} frames/s wall,'
                  f' {r["cpu_frames_per_s"]:>12,.0f} CPU')
    if args.json:
        print(json.dumps({'bench': 'ids_stream', 'repeats': args.repeats, 'workloads': rows,
                          'rules_cpu_us_per_tick': breakdown, 'offline': offline,
                          'trees': {t: d['workloads'] for t, d in trees.items()}},
                         sort_keys=True))
    return 0


if __name__ == '__main__':
    sys.exit(main())
