"""Parameter sweeps: a grid of independent deterministic runs on Dask distributed.

A sweep file names a base scenario and a grid; every combination of the grid's values is one
run (``seed`` is the run seed, any other key a dotted path into the scenario YAML, list items
by index: ``weather.rain_mm_h``, ``attacks.0.range_m``)::

    name: ghost_rain
    scenario: ghost_target     # a packaged scenario name, or a YAML path relative to this file
    duration_s: 4.0            # optional: the scenario's duration otherwise
    mode: inprocess            # inprocess (default) or lockstep (own ROS_DOMAIN_ID per run)
    clients: [...]             # optional: as `simdat run` otherwise
    grid:
      seed: [1, 2]
      weather.rain_mm_h: [0.0, 8.0]

Output folder: ``scenarios/`` (each run's scenario), ``runs/`` (the run folders),
``dataset/<table>/<param>=<value>/.../part-0.parquet`` (one hive-partitioned Parquet dataset
per table, partitioned by the sweep parameters), ``manifests/``, ``hashes.json`` (recording and
stream SHA-256 of every run: byte-identical when the sweep is rerun) and ``runs.csv`` (status,
attempts, wall time). A failed task is retried once and then reported, never dropped.
"""

from __future__ import annotations

import copy
import csv
import hashlib
import itertools
import json
import logging
import math
import os
import shutil
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Literal, Sequence, TextIO, TypeVar

import yaml
from pydantic import Field, field_validator

from simdat_supervisor.errors import ConfigError, SimdatError
from simdat_supervisor.recording.manifest import MANIFEST_NAME
from simdat_supervisor.recording.tables import PARQUET_FOLDER
from simdat_supervisor.run.session import RunConfig
from simdat_vehicle.errors import VehicleError
from simdat_vehicle.scenario.config import MAX_DURATION_S, load_scenario
from simdat_vehicle.schema import (
    ConfigModel,
    Items,
    KeyedValueError,
    load_mapping,
    validate_config,
)

MAX_SWEEP_RUNS = 10_000
"""Most runs one sweep may plan (the product of the grid's value counts)."""
TASK_RETRIES = 1
LOCKSTEP_DOMAIN_BASE = 120   # lockstep runs get ROS_DOMAIN_ID 120 + index mod 100
PARTITION_SEPARATOR = '_'    # 'weather.rain_mm_h' -> partition column 'weather_rain_mm_h'


def packaged_scenarios_dir() -> Path:
    """The folder of the scenarios shipped with simdat_ids."""
    from simdat_ids.demo import SCENARIOS_DIR
    return Path(SCENARIOS_DIR)


@dataclass(frozen=True)
class SweepPoint:
    """One run of the grid: its id, its parameter values (grid order) and its config."""
    index: int
    run_id: str
    params: tuple[tuple[str, Any], ...]
    config: RunConfig

    @property
    def partition(self) -> Path:
        """The Hive partition path of the point (key=value folders)."""
        return Path(*(f'{partition_column(k)}={v}' for k, v in self.params))


@dataclass(frozen=True)
class SweepPlan:
    """A validated sweep: name, file, mode, seeds and the grid points."""
    name: str
    path: Path
    scenario_path: Path
    mode: str
    duration_s: float | None
    clients: tuple[str, ...] | None
    grid: tuple[tuple[str, tuple[Any, ...]], ...]


@dataclass(frozen=True)
class PointResult:
    """One finished point: run id, recording hash and its manifest; what it cost.

    The costs are for benchmarks only (bench/sweep.py), never part of a recording: ``cpu_s``
    the task's process CPU time [s], ``worker_cpu_s`` the CPU time its worker process had
    spent before the task began [s] (start-up and earlier tasks), ``worker`` its process id.
    """
    run_id: str
    recording_sha256: str
    streams: dict[str, str]
    wall_s: float
    cpu_s: float = 0.0
    worker_cpu_s: float = 0.0
    worker: int = 0


@dataclass(frozen=True)
class SweepReport:
    """What a sweep did: output folder, runs done and failed, wall time [s], the finished
    points' results (with their costs) by run id, and the driver's CPU time by phase."""
    out_dir: Path
    done: tuple[str, ...]
    failed: dict[str, str]     # run id -> one-line error (after the retry)
    wall_s: float
    results: dict[str, PointResult] = field(default_factory=dict)
    driver_cpu: dict[str, float] = field(default_factory=dict)
    """This process's CPU time [s] by phase: plan, start, wait, close (benchmarks only)."""

    @property
    def runs_per_minute(self) -> float:
        """Runs finished per wall-clock minute."""
        return 60.0 * len(self.done) / self.wall_s if self.wall_s > 0 else math.inf


def partition_column(key: str) -> str:
    """The Parquet partition column of a scenario key (dots are not allowed in column names)."""
    return key.replace('.', PARTITION_SEPARATOR)


def _fail(path: Path, key: str, reason: str) -> ConfigError:
    return ConfigError(f'{path}: {key}: {reason}')


Scalar = bool | int | float | str
"""A grid value: a boolean, an integer, a finite number or a string."""


class SweepFile(ConfigModel):
    """A sweep file (see the module docstring); grid keys are checked against the scenario."""

    name: str = Field(min_length=1, max_length=100, pattern=r'^[^/\\\s]+$')
    """A word without / or spaces (it names the output folder)."""
    scenario: str = Field(min_length=1)
    """A packaged scenario name, or a YAML path relative to the sweep file."""
    duration_s: float | None = Field(None, gt=0.0, le=MAX_DURATION_S)
    mode: Literal['inprocess', 'lockstep'] = 'inprocess'
    """inprocess or lockstep: a sweep task is deterministic (no async)."""
    clients: Items[str] | None = Field(None, min_length=1)
    grid: dict[str, Items[Scalar]] = Field(min_length=1)
    """Parameter -> non-empty list of distinct values; ``seed`` or a dotted scenario path."""

    @field_validator('grid')
    @classmethod
    def _axes(cls, grid: dict[str, tuple[Scalar, ...]]) -> dict[str, tuple[Scalar, ...]]:
        runs = 1
        for key, values in grid.items():
            if not key:
                raise ValueError('parameter names are non-empty strings')
            if not values:
                raise KeyedValueError(key, 'must be a non-empty list of values')
            if len(set(map(repr, values))) != len(values):
                raise KeyedValueError(key, 'values repeat')
            if key == 'seed' and not all(
                    isinstance(v, int) and not isinstance(v, bool) and 0 <= v < 2 ** 63
                    for v in values):
                raise KeyedValueError(key, 'seeds are integers in [0, 2^63)')
            runs *= len(values)
        if runs > MAX_SWEEP_RUNS:
            raise ValueError(f'{runs} runs, more than the limit of {MAX_SWEEP_RUNS} per sweep')
        return grid


def load_sweep(path: Path) -> SweepPlan:
    """Read and validate a sweep file; errors name the file and the key."""
    doc = load_mapping(path, error=ConfigError)
    sweep = validate_config(SweepFile, doc, path, error=ConfigError)
    scenario_path = _scenario_path(path, sweep.scenario)
    base = load_mapping(scenario_path, error=ConfigError)
    axes = []
    for key, values in sweep.grid.items():
        if key != 'seed':
            try:
                set_path(copy.deepcopy(base), key, values[0])
            except KeyError as err:
                raise _fail(path, f'grid.{key}', f'no such entry in {scenario_path.name}: '
                            f'{err.args[0]}') from err
        axes.append((key, tuple(values)))
    return SweepPlan(sweep.name, path, scenario_path, sweep.mode, sweep.duration_s,
                     sweep.clients, tuple(axes))


def _scenario_path(path: Path, value: Any) -> Path:
    if not isinstance(value, str) or not value:
        raise _fail(path, 'scenario', 'must be a scenario name or a YAML path')
    relative = path.parent / value
    if relative.is_file():
        return relative.resolve()
    packaged = packaged_scenarios_dir() / f'{value}.yaml'
    if packaged.is_file():
        return packaged
    raise _fail(path, 'scenario', f'{value!r} is neither a file next to the sweep nor a '
                f'packaged scenario in {packaged_scenarios_dir()}')


def set_path(doc: Any, dotted: str, value: Any) -> Any:
    """Set ``doc[a][b][0]...`` for ``a.b.0``; KeyError names the first missing part."""
    parts = dotted.split('.')
    node = doc
    for i, part in enumerate(parts):
        last = i == len(parts) - 1
        if isinstance(node, list):
            if not part.isdigit() or int(part) >= len(node):
                raise KeyError('.'.join(parts[:i + 1]))
            index: Any = int(part)
        elif isinstance(node, dict) and part in node:
            index = part
        else:
            raise KeyError('.'.join(parts[:i + 1]))
        if last:
            node[index] = value
        else:
            node = node[index]
    return doc


def plan_points(plan: SweepPlan, out_dir: Path) -> list[SweepPoint]:
    """Write every run's scenario under ``out_dir/scenarios`` and validate it; grid order."""
    from simdat_supervisor.experiments.recorded_run import default_clients
    base = load_mapping(plan.scenario_path, error=ConfigError)
    scenarios = out_dir / 'scenarios'
    scenarios.mkdir(parents=True, exist_ok=True)
    keys = [k for k, _ in plan.grid]
    points = []
    for index, combo in enumerate(itertools.product(*(v for _, v in plan.grid))):
        params = tuple(zip(keys, combo, strict=True))
        run_id = f'r{index:04d}'
        doc = copy.deepcopy(base)
        seed = 42
        for key, value in params:
            if key == 'seed':
                seed = int(value)
            else:
                set_path(doc, key, value)
        # The file name and text enter the recording (run_info): both depend only on the grid.
        scenario = scenarios / f'{plan.name}-{run_id}.yaml'
        scenario.write_text(yaml.safe_dump(doc, sort_keys=False), encoding='utf-8')
        try:
            clients = plan.clients or default_clients(scenario)
            config = RunConfig(scenario_path=scenario, output_dir=out_dir / 'runs' / run_id,
                               seed=seed, mode=plan.mode, duration_s=plan.duration_s,
                               clients=clients).validated()
            load_scenario(scenario)
        except (VehicleError, SimdatError) as err:
            described = ', '.join(f'{k}={v}' for k, v in params)
            raise ConfigError(f'{plan.path}: grid ({described}): {err}') from err
        points.append(SweepPoint(index, run_id, params, config))
    return points


def run_point(point: SweepPoint, out_dir: str) -> PointResult:
    """The task: one run, its tables into the partitioned dataset, its manifest collected."""
    from simdat_supervisor.experiments.recorded_run import record
    worker_cpu_s = time.process_time()
    out = Path(out_dir)
    run_dir = point.config.output_dir
    if run_dir.exists():  # a retry after a crash: the half-written folder is this task's own
        shutil.rmtree(run_dir)
    domain_id = LOCKSTEP_DOMAIN_BASE + point.index % 100
    recorded = record(point.config, domain_id=domain_id)
    for table in sorted((run_dir / PARQUET_FOLDER).glob('*.parquet')):
        target = out / 'dataset' / table.stem / point.partition / 'part-0.parquet'
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(table, target)
    manifests = out / 'manifests'
    manifests.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(run_dir / MANIFEST_NAME, manifests / f'{point.run_id}.json')
    return PointResult(point.run_id, recorded.recording_sha256, recorded.streams,
                       recorded.wall_s, time.process_time() - worker_cpu_s, worker_cpu_s,
                       os.getpid())


Task = Callable[[SweepPoint, str], PointResult]


def _one_line(err: BaseException) -> str:
    text = ' '.join(str(err).split()) or type(err).__name__
    return f'{type(err).__name__}: {text}'


def execute_sweep(plan: SweepPlan, out_dir: Path, scheduler: str | None = None,
                  workers: int = 2, task: Task = run_point,
                  stream: TextIO = sys.stderr, start_method: str | None = None) -> SweepReport:
    """Run every point on Dask (a LocalCluster unless ``scheduler``), gather, report
    (``start_method``: see ``run_on_dask``)."""
    if workers < 1:
        raise ConfigError(f'workers: {workers} must be at least 1')
    if out_dir.exists() and any(out_dir.iterdir()):
        raise ConfigError(f'out: {out_dir} exists and is not empty (sweeps are never '
                          'overwritten)')
    out_dir = out_dir.resolve()
    cpu = time.process_time()
    points = plan_points(plan, out_dir)
    costs = {'plan_cpu_s': time.process_time() - cpu}
    # The sweep digest in the keys keeps two sweeps on one scheduler apart.
    digest = hashlib.sha256(repr(plan).encode()).hexdigest()[:12]
    results, failed, wall_s = run_on_dask(points, str(out_dir), f'{plan.name}-{digest}',
                                          scheduler, workers, task, stream,
                                          label=f'sweep {plan.name}', costs=costs,
                                          start_method=start_method)
    _write_reports(out_dir, points, results, failed)
    done = tuple(p.run_id for p in points if p.run_id in results)
    return SweepReport(out_dir, done, dict(sorted(failed.items())), wall_s,
                       dict(sorted(results.items())), costs)


R = TypeVar('R')


def run_on_dask(points: Sequence[SweepPoint], out_dir: str, key: str,
                scheduler: str | None, workers: int,
                task: Callable[[SweepPoint, str], R], stream: TextIO = sys.stderr,
                label: str = 'sweep', costs: dict[str, float] | None = None,
                start_method: str | None = None,
                ) -> tuple[dict[str, R], dict[str, str], float]:
    """``task(point, out_dir)`` for every point on Dask (a LocalCluster of ``workers``
    one-thread processes unless ``scheduler``), each retried once; progress on ``stream``.

    Returns (results by run id, one-line error by run id of the failed ones, wall time [s]);
    ``key`` keeps the task keys of two submissions on one scheduler apart. ``costs``, if
    given, receives this process's CPU time [s] starting the cluster (``start_cpu_s``),
    waiting for the tasks (``wait_cpu_s``) and closing it (``close_cpu_s``). ``start_method``:
    how a LocalCluster starts its workers (multiprocessing; default fork on Linux, else spawn).
    """
    import dask
    from distributed import Client, LocalCluster, as_completed
    if workers < 1:
        raise ConfigError(f'workers: {workers} must be at least 1')
    cluster = None
    start = time.monotonic()  # wall time for the report only
    cpu = time.process_time()  # the driver's CPU time per phase, for benchmarks only
    results: dict[str, R] = {}
    failed: dict[str, str] = {}
    try:
        if scheduler is None:
            # Forked workers start with this process's imports (the simulation stack): a
            # spawned one re-imports Python, Dask and the stack first, a serial cost of every
            # sweep that more workers do not shorten (bench/sweep.py). Spawn where fork is
            # not safe (macOS).
            method = start_method or ('fork' if sys.platform == 'linux' else 'spawn')
            with dask.config.set({'distributed.worker.multiprocessing-method': method}):
                cluster = LocalCluster(n_workers=workers, threads_per_worker=1,
                                       processes=True, dashboard_address=None,
                                       silence_logs=logging.ERROR)
            client = Client(cluster)
        else:
            client = Client(scheduler)
        if costs is not None:
            costs['start_cpu_s'] = time.process_time() - cpu
            cpu = time.process_time()
        try:
            futures = {client.submit(task, p, out_dir, retries=TASK_RETRIES, pure=False,
                                     key=f'simdat-{key}-{p.run_id}'): p
                       for p in points}
            for future in as_completed(futures):
                point = futures[future]
                try:
                    results[point.run_id] = future.result()
                except Exception as err:  # the task's error, after its retry
                    failed[point.run_id] = _one_line(err)
                stream.write(f'{label}: {len(results) + len(failed)}/{len(points)}'
                             f' runs ({len(results)} done, {len(failed)} failed)\n')
                stream.flush()
            if costs is not None:
                costs['wait_cpu_s'] = time.process_time() - cpu
                cpu = time.process_time()
        finally:
            client.close()
    finally:
        if cluster is not None:
            cluster.close()
    if costs is not None:
        costs['close_cpu_s'] = time.process_time() - cpu
    return results, failed, time.monotonic() - start


def _write_reports(out_dir: Path, points: list[SweepPoint], results: dict[str, PointResult],
                   failed: dict[str, str]) -> None:
    hashes = {p.run_id: {'params': {k: v for k, v in p.params},
                         'recording_sha256': results[p.run_id].recording_sha256,
                         'streams': results[p.run_id].streams}
              for p in points if p.run_id in results}
    (out_dir / 'hashes.json').write_text(json.dumps(hashes, indent=2, sort_keys=True) + '\n',
                                         encoding='utf-8')
    keys = [k for k, _ in points[0].params] if points else []
    with open(out_dir / 'runs.csv', 'w', newline='', encoding='utf-8') as stream:
        writer = csv.writer(stream, lineterminator='\n')
        writer.writerow(['run_id', *keys, 'status', 'recording_sha256', 'wall_s', 'error'])
        for p in points:
            values = [v for _, v in p.params]
            if p.run_id in results:
                r = results[p.run_id]
                writer.writerow([p.run_id, *values, 'done', r.recording_sha256,
                                 f'{r.wall_s:.3f}', ''])
            else:
                writer.writerow([p.run_id, *values, 'failed', '', '',
                                 failed.get(p.run_id, 'not run')])
