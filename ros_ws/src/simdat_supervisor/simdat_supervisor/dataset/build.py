"""Build a benchmark suite: every planned run on Dask, its files, the manifest and datasheet.

The runs go through the sweep's Dask executor (sweep/grid.py ``run_on_dask``), in process
(``inprocess`` mode: the same step functions as lockstep, byte-identical recordings). Each task
records one run into ``DIR/runs/<run_id>/``, adds ``frames.log`` (the candump ``simdat export``
writes) and ``labels.parquet`` (sim-eval's labels), and removes the rosbag2 folder: its
SHA-256 stays in the run's manifest and in ``suite.json``, and ``simdat dataset verify``
regenerates it. The format is documented in simdat_ids/evaluation/suite.py (the reader).
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import shutil
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence, TextIO

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from simdat_ids.attacks.attacker_client import ATTACK_NAMES
from simdat_ids.evaluation.sim_eval import attack_windows
from simdat_ids.evaluation.sim_run import read_run
from simdat_ids.evaluation.suite import (
    ATTACKER,
    BUILD_INFO,
    CANDUMP_FILE,
    DATASHEET,
    FORMAT,
    FORMAT_VERSION,
    LABELS_FILE,
    NO_ATTACK,
    RUNS_FOLDER,
    SCENARIOS_FOLDER,
    SUITE_MANIFEST,
    canonical_json,
    document_sha256,
    file_sha256,
)
from simdat_supervisor.can.export import export_frames
from simdat_supervisor.dataset.datasheet import datasheet_text
from simdat_supervisor.dataset.suites import SuitePlan, SuiteRunPlan, plan_suite
from simdat_supervisor.errors import ConfigError, SimdatError
from simdat_supervisor.recording.manifest import MANIFEST_NAME
from simdat_supervisor.recording.recorder import BAG_FOLDER
from simdat_supervisor.sweep.grid import SweepPoint, run_on_dask
from simdat_vehicle.outputs import write_text_atomic

BUILD_KEY = 'dataset'


class SuiteBuildError(SimdatError):
    """Runs of a suite failed; the message names the first and how many."""


@dataclass(frozen=True)
class BuiltSuite:
    """A finished build: folder, number of runs, total size [bytes] and wall time [s]."""
    out_dir: Path
    runs: int
    bytes: int
    wall_s: float


def _labels_table(run_dir: Path) -> tuple[pa.Table, int, int]:
    """labels.parquet of a recorded run (from its bag, as sim-eval reads it)."""
    run = read_run(run_dir)
    frames = pq.read_table(run_dir / 'parquet' / 'can_frames.parquet',
                           columns=['frame_index', 'bus_time_ns', 'arbitration_id'])
    n = len(run.frames)
    if frames.num_rows != n:
        raise SimdatError(f'{run_dir}: can_frames.parquet has {frames.num_rows} rows, the '
                          f'bag {n} frames')
    state_of = {s.tick: s.attack for s in run.attack_states}
    attack = [ATTACK_NAMES.get(state_of.get(int(t), 0), NO_ATTACK)
              for t in run.frame_tick.tolist()]
    label = run.sender == ATTACKER
    table = pa.table({
        'frame_index': frames.column('frame_index'),
        'bus_time_ns': frames.column('bus_time_ns'),
        'arbitration_id': frames.column('arbitration_id'),
        'queued_tick': pa.array(run.frame_tick.tolist(), pa.uint64()),
        'sender': pa.array([str(s) for s in run.sender.tolist()], pa.string()),
        'label': pa.array(np.asarray(label, bool)),
        'attack': pa.array(attack, pa.string()),
    })
    return table, n, int(np.count_nonzero(label))


def _entry(path: Path) -> dict[str, Any]:
    return {'bytes': path.stat().st_size, 'sha256': file_sha256(path)}


def build_run(point: SweepPoint, out_dir: str) -> dict[str, Any]:
    """The Dask task: record one run into ``out_dir/runs/<run_id>``; its manifest entry."""
    from simdat_supervisor.cli.export import delivered_frames
    from simdat_supervisor.experiments.recorded_run import record
    run_dir = point.config.output_dir
    if run_dir.exists():  # a retry after a crash: the half-written folder is this task's own
        shutil.rmtree(run_dir)
    recorded = record(point.config)
    export_frames(delivered_frames(run_dir), run_dir / CANDUMP_FILE, 'candump')
    table, frames, positives = _labels_table(run_dir)
    pq.write_table(table, run_dir / LABELS_FILE, compression='snappy')
    windows = [{'attack': w.attack, 'onset_ns': w.onset_ns, 'end_ns': w.end_ns,
                'suspended_ecu': w.suspended_ecu} for w in attack_windows(read_run(run_dir))]
    manifest = json.loads((run_dir / MANIFEST_NAME).read_text(encoding='utf-8'))
    shutil.rmtree(run_dir / BAG_FOLDER)
    files = {str(p.relative_to(run_dir)): _entry(p)
             for p in sorted(run_dir.rglob('*')) if p.is_file()}
    return {'recording_sha256': recorded.recording_sha256, 'ticks': int(manifest['ticks']),
            'tick_period_ns': int(manifest['tick_period_ns']), 'frames': frames,
            'positives': positives, 'windows': windows, 'files': files}


def run_entry(plan: SuiteRunPlan, result: dict[str, Any]) -> dict[str, Any]:
    """A run's object in suite.json: its grid values, digests and the task's result."""
    return {'run_id': plan.run_id, 'preset': plan.preset, 'vehicle': plan.vehicle,
            'attack': plan.attack, 'variant': plan.variant, 'weather': plan.weather,
            'rain_mm_h': plan.rain_mm_h, 'seed': plan.seed, 'clients': list(plan.clients),
            'scenario_sha256': plan.scenario_sha256, **result}


def write_scenarios(plans: Sequence[SuiteRunPlan], folder: Path) -> None:
    """Every run's scenario file (its name and text enter the recording)."""
    folder.mkdir(parents=True, exist_ok=True)
    for p in plans:
        (folder / f'{p.run_id}.yaml').write_text(p.scenario_text, encoding='utf-8')


def points_of(plan: SuitePlan, plans: Sequence[SuiteRunPlan], out_dir: Path) -> list[SweepPoint]:
    """The sweep points of ``plans`` with their scenarios and run folders under ``out_dir``."""
    duration_s = plan.spec.definition.duration_s
    return [p.point(out_dir / SCENARIOS_FOLDER, out_dir / RUNS_FOLDER, duration_s, i)
            for i, p in enumerate(plans)]


def run_plans(plan: SuitePlan, plans: Sequence[SuiteRunPlan], out_dir: Path,
              workers: int, scheduler: str | None, stream: TextIO, label: str
              ) -> tuple[dict[str, dict[str, Any]], float]:
    """Record ``plans`` under ``out_dir`` on Dask; their results, or SuiteBuildError."""
    write_scenarios(plans, out_dir / SCENARIOS_FOLDER)
    points = points_of(plan, plans, out_dir)
    key = f'{BUILD_KEY}-{plan.spec.definition.name}-{plan.spec.digest[:12]}-{os.getpid()}'
    results, failed, wall_s = run_on_dask(points, str(out_dir), key, scheduler, workers,
                                          build_run, stream, label=label)
    if failed:
        first = min(failed)
        raise SuiteBuildError(f'{len(failed)} of {len(points)} runs failed; {first}: '
                              f'{failed[first]}')
    return results, wall_s


def scenario_files(plan: SuitePlan, out_dir: Path) -> dict[str, dict[str, Any]]:
    """suite.json entries of the scenario files written under ``out_dir`` (those that exist)."""
    paths = (out_dir / SCENARIOS_FOLDER / f'{p.run_id}.yaml' for p in plan.runs)
    return {f'{SCENARIOS_FOLDER}/{path.name}': _entry(path) for path in paths if path.is_file()}


def suite_document(plan: SuitePlan, results: dict[str, dict[str, Any]],
                   suite_files: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """suite.json without the datasheet's entry and the digest (see the reader's docstring)."""
    definition = plan.spec.definition
    return {
        'format': FORMAT, 'format_version': FORMAT_VERSION, 'suite': definition.name,
        'definition': plan.spec.document, 'definition_sha256': plan.spec.digest,
        'mode': 'inprocess',
        'duration_s': definition.duration_s,
        'runs': [run_entry(p, results[p.run_id]) for p in plan.runs],
        'unavailable': [{'preset': u.preset, 'attack': u.attack, 'reason': u.reason}
                        for u in plan.unavailable],
        'files': dict(sorted(suite_files.items())),
    }


def finish_document(doc: dict[str, Any], datasheet: str) -> dict[str, Any]:
    """Add the datasheet's entry and the document digest."""
    data = datasheet.encode('utf-8')
    files = dict(doc['files'])
    files[DATASHEET] = {'bytes': len(data), 'sha256': hashlib.sha256(data).hexdigest()}
    out = {**doc, 'files': dict(sorted(files.items()))}
    out['suite_sha256'] = document_sha256(out)
    return out


def build_suite(plan: SuitePlan, out_dir: Path, workers: int = 2, scheduler: str | None = None,
                stream: TextIO = sys.stderr) -> BuiltSuite:
    """Build every run of ``plan`` into ``out_dir`` (which must not exist or be empty)."""
    if out_dir.exists() and any(out_dir.iterdir()):
        raise ConfigError(f'--out: {out_dir} exists and is not empty (suites are never '
                          'overwritten)')
    out_dir = out_dir.resolve()
    out_dir.mkdir(parents=True, exist_ok=True)
    start = time.monotonic()  # wall time for build.json only
    results, _ = run_plans(plan, plan.runs, out_dir, workers, scheduler, stream,
                           f'dataset {plan.spec.definition.name}')
    doc = suite_document(plan, results, scenario_files(plan, out_dir))
    datasheet = datasheet_text(doc)
    final = finish_document(doc, datasheet)
    write_text_atomic(out_dir / DATASHEET, datasheet)
    write_text_atomic(out_dir / SUITE_MANIFEST, canonical_json(final))
    total = suite_bytes(final)
    wall_s = time.monotonic() - start
    write_text_atomic(out_dir / BUILD_INFO, json.dumps({
        'note': 'wall clock of this build; not hashed, not compared by simdat dataset verify',
        'suite': plan.spec.definition.name, 'runs': len(plan.runs), 'workers': workers,
        'scheduler': scheduler or 'LocalCluster', 'wall_s': round(wall_s, 3),
        'bytes': total, 'cpus': os.cpu_count(), 'load_average': list(os.getloadavg()),
        'python': platform.python_version()}, indent=1, sort_keys=True) + '\n')
    return BuiltSuite(out_dir, len(plan.runs), total, wall_s)


def suite_bytes(doc: dict[str, Any]) -> int:
    """Bytes of every hashed file of a suite (runs' files, scenarios, datasheet)."""
    return (sum(e['bytes'] for r in doc['runs'] for e in r['files'].values())
            + sum(e['bytes'] for e in doc['files'].values()))


def plan_for(spec: Any) -> SuitePlan:
    """The suite's plan, its candidate scenarios checked in a temporary folder."""
    with tempfile.TemporaryDirectory(prefix='simdat-suite-plan-') as scratch:
        return plan_suite(spec, Path(scratch))
