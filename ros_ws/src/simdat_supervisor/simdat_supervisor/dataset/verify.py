"""Verify a suite: its files against suite.json, then regenerated runs against their hashes.

In order, stopping at the first mismatch (one line naming it): the datasheet against the one
suite.json generates; the stored files of the selected runs and their scenarios against their
sizes and SHA-256; the suite definition embedded in suite.json against its digest, and each
selected run's planned scenario against its ``scenario_sha256``; then every selected run is
recorded again (on Dask, in a temporary folder) and its recording hash, tick and frame counts,
attack windows and every file's SHA-256 are compared with the manifest.
"""

from __future__ import annotations

import shutil
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence, TextIO

from simdat_ids.evaluation.suite import (
    DATASHEET,
    RUNS_FOLDER,
    SCENARIOS_FOLDER,
    SUITE_MANIFEST,
    Suite,
    canonical_json,
    check_files,
    load_suite,
)
from simdat_supervisor.dataset.build import (
    finish_document,
    run_plans,
    scenario_files,
    suite_document,
)
from simdat_supervisor.dataset.datasheet import datasheet_text
from simdat_supervisor.dataset.suites import plan_suite, spec_of
from simdat_supervisor.errors import ConfigError, SimdatError

COMPARED = ('recording_sha256', 'ticks', 'tick_period_ns', 'frames', 'positives', 'windows')
"""Keys of a run's manifest entry compared with the regenerated run (then its files)."""


class SuiteMismatch(SimdatError):
    """A suite file or regenerated run differs from suite.json (the message names the first)."""


@dataclass(frozen=True)
class Verified:
    """What verify checked: runs regenerated and files compared, wall time [s]."""
    runs: tuple[str, ...]
    files: int
    wall_s: float


def select_runs(suite: Suite, subset: int | None, run_ids: Sequence[str] | None
                ) -> tuple[str, ...]:
    """The run ids to regenerate: the given ones, ``subset`` spread evenly, or all."""
    ids = [r.run_id for r in suite.runs]
    if run_ids:
        for run_id in run_ids:
            suite.run(run_id)  # names an unknown id
        return tuple(sorted(set(run_ids)))
    if subset is None or subset >= len(ids):
        return tuple(ids)
    if subset < 1:
        raise ConfigError(f'--subset: {subset} must be at least 1')
    # Evenly spread over the sorted ids, so a small subset covers presets and attacks.
    return tuple(ids[i * len(ids) // subset] for i in range(subset))


def _described(value: Any) -> str:
    text = str(value)
    return text if len(text) <= 40 else f'{text[:37]}...'


def compare_run(run_id: str, expected: dict[str, Any], got: dict[str, Any]) -> str | None:
    """The first difference of a regenerated run from its manifest entry, as one line."""
    for key in COMPARED:
        if expected.get(key) != got.get(key):
            return (f'{RUNS_FOLDER}/{run_id}: regenerated {key} {_described(got.get(key))} '
                    f'differs from the manifest\'s {_described(expected.get(key))}')
    want, have = expected['files'], got['files']
    for name in sorted(set(want) | set(have)):
        where = f'{RUNS_FOLDER}/{run_id}/{name}'
        if name not in have:
            return f'{where}: not regenerated'
        if name not in want:
            return f'{where}: regenerated but not in the manifest'
        if want[name]['sha256'] != have[name]['sha256']:
            return (f'{where}: regenerated sha256 {have[name]["sha256"][:16]}... differs from '
                    f'the manifest\'s {want[name]["sha256"][:16]}...')
    return None


def check_stored(suite: Suite, run_ids: Sequence[str]) -> tuple[str | None, int]:
    """The first stored file that differs from suite.json, and the number of files checked."""
    doc = suite.document
    body = {k: v for k, v in doc.items() if k != 'suite_sha256'}
    body['files'] = {k: v for k, v in doc['files'].items() if k != DATASHEET}
    text = datasheet_text(body).encode('utf-8')
    try:
        stored = (suite.path / DATASHEET).read_bytes()
    except FileNotFoundError:
        return f'{DATASHEET}: missing', 0
    if stored != text:
        return f'{DATASHEET}: differs from the datasheet {SUITE_MANIFEST} generates', 1
    problem = check_files(suite.path, suite.files)
    if problem is not None:
        return problem, 1
    count = len(suite.files)
    for run_id in run_ids:
        run = suite.run(run_id)
        problem = check_files(suite.path, run.files, f'{RUNS_FOLDER}/{run_id}')
        if problem is not None:
            return problem, count
        count += len(run.files)
    return None, count


def verify_suite(suite_dir: Path, subset: int | None = None,
                 run_ids: Sequence[str] | None = None, workers: int = 2,
                 scheduler: str | None = None, stream: TextIO = sys.stderr) -> Verified:
    """Check a suite and regenerate the selected runs; SuiteMismatch at the first difference."""
    suite = load_suite(suite_dir)
    selected = select_runs(suite, subset, run_ids)
    problem, files = check_stored(suite, selected)
    if problem is not None:
        raise SuiteMismatch(f'{suite_dir}: {problem}')
    doc = suite.document
    definition = doc.get('definition')
    if not isinstance(definition, dict):
        raise ConfigError(f'{suite_dir / SUITE_MANIFEST}: definition: missing or not an object')
    spec = spec_of(definition, suite_dir / SUITE_MANIFEST)
    if spec.digest != suite.definition_sha256:
        raise SuiteMismatch(f'{suite_dir}: {SUITE_MANIFEST}: definition does not match '
                            'definition_sha256')
    # A remote scheduler's workers write the regenerated runs: beside the suite (shared).
    where = None if scheduler is None else suite_dir.resolve().parent
    with tempfile.TemporaryDirectory(prefix='simdat-suite-verify-', dir=where) as scratch:
        plan = plan_suite(spec, Path(scratch))
        planned = {p.run_id: p for p in plan.runs}
        entries = {r['run_id']: r for r in doc['runs']}
        for run_id in selected:
            p = planned.get(run_id)
            if p is None:
                raise SuiteMismatch(f'{suite_dir}: {RUNS_FOLDER}/{run_id}: the suite definition '
                                    'no longer plans this run')
            if p.scenario_sha256 != entries[run_id]['scenario_sha256']:
                raise SuiteMismatch(
                    f'{suite_dir}: {SCENARIOS_FOLDER}/{run_id}.yaml: the planned scenario\'s '
                    f'digest {p.scenario_sha256[:16]}... differs from the manifest\'s '
                    f'{entries[run_id]["scenario_sha256"][:16]}... (a packaged scenario or '
                    'preset changed?)')
        out = Path(scratch) / 'regenerated'
        try:
            results, wall_s = run_plans(plan, [planned[i] for i in selected], out, workers,
                                        scheduler, stream, f'verify {suite.name}')
            scenario_entries = scenario_files(plan, out)
        finally:
            shutil.rmtree(out, ignore_errors=True)
    for run_id in selected:
        problem = compare_run(run_id, entries[run_id], results[run_id])
        if problem is not None:
            raise SuiteMismatch(f'{suite_dir}: {problem}')
    if len(selected) == len(suite.runs):
        # Every run regenerated: suite.json itself must come out byte for byte.
        regenerated = finish_document(suite_document(plan, results, scenario_entries),
                                      datasheet_text(suite_document(plan, results,
                                                                    scenario_entries)))
        if canonical_json(regenerated) != (suite_dir / SUITE_MANIFEST).read_text('utf-8'):
            key = next((k for k in sorted(regenerated) if regenerated[k] != doc.get(k)), '?')
            raise SuiteMismatch(f'{suite_dir}: {SUITE_MANIFEST}: the regenerated manifest '
                                f'differs (first at key {key!r})')
    return Verified(selected, files, wall_s)

