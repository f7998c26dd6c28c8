"""``simdat ids benchmark``: plug-in detectors x attack types on a suite of runs and on ROAD.

Every detector is a plug-in (:mod:`simdat_ids.plugins.interface`), built afresh for each
data set, fitted on its training part only, then fed tick by tick exactly as the lockstep
IDS is (frames grouped by the tick the bus delivered them in), and scored by
:mod:`simdat_ids.evaluation.external` (the same labels, metrics and curves as
``simdat ids score``):

- **suite** (``simdat dataset build``'s format, or any folder of run folders): per vehicle
  preset (each has its own CAN ids) the benign runs in run-id order alternate between
  training and test, the first training; the detector is fitted on the training ones and
  scored on every other run of the preset. A table row pools the runs of one attack type
  (frame counts summed; latency = mean over the runs with a detection; ROC/PR AUC of the
  pooled per-frame scores of the scored frames; 'none' = the benign test runs).
- **ROAD**: per capture, fitted on its benign start (the frames before the injection
  onset), scored from the onset on, as ``simdat ids eval`` does. The built-in rules use
  ``road_profile.yaml`` there (ROAD's DBC-less profile), the simulated profile on runs.

Scores for the curves: a detector's ``last_scores`` (one per fed frame) when it sets them,
else 1 for an alerted frame and 0 otherwise (a one-point ROC).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from simdat_ids.detection.frames import FrameBatch
from simdat_ids.errors import InputError
from simdat_ids.evaluation.external import Curves, ExternalAlerts, curves, score_log, score_run
from simdat_ids.evaluation.scoring import Score
from simdat_ids.evaluation.sim_run import SimRun
from simdat_ids.plugins.interface import IdsDetector
from simdat_ids.plugins.loading import fed_ticks
from simdat_vehicle.protocol.step import DEFAULT_TICK_PERIOD_NS

DEFAULT_DETECTORS = ('rules', 'interval', 'entropy')
"""The built-in rules and the two published baselines."""
ROAD_PREFIX = 'ROAD '


def detector_alerts(detector: IdsDetector, frames: FrameBatch, seed: int,
                    tick_period_ns: int, name: str) -> ExternalAlerts:
    """Reset the detector, feed it the frames tick by tick (then ``flush`` if it has one);
    per frame its flag and score. An alert with ``frame`` -1 flags the frame of its bus time
    and id if there is one (an earlier frame), else nothing (an alert on no frame)."""
    detector.reset(seed, tick_period_ns)
    n = len(frames)
    flag = np.zeros(n, bool)
    score = np.zeros(n)
    own_scores = True
    offset = 0
    by_time_id: dict[tuple[int, int], int] | None = None
    late: list[Any] = []
    for tick, batch in fed_ticks(frames, tick_period_ns):
        alerts = list(detector.feed(batch, tick))
        rows = [a.frame for a in alerts if 0 <= a.frame < len(batch)]
        flag[offset + np.asarray(rows, np.int64)] = True
        late += [a for a in alerts if not 0 <= a.frame < len(batch)]
        last = getattr(detector, 'last_scores', None)
        if last is not None and np.shape(last) == (len(batch),):
            score[offset:offset + len(batch)] = np.asarray(last, np.float64)
        elif len(batch):
            own_scores = False
        offset += len(batch)
    flush = getattr(detector, 'flush', None)
    if callable(flush):
        late += list(flush())
    if late:
        by_time_id = {(int(t), int(i)): k for k, (t, i) in enumerate(
            zip(frames.time_ns.tolist(), frames.arbitration_id.tolist(), strict=True))}
        for a in late:
            k = by_time_id.get((int(a.time_ns), int(a.arbitration_id)))
            if k is not None:
                flag[k] = True
    if not own_scores:
        score = flag.astype(np.float64)
    return ExternalAlerts(name, np.arange(n, dtype=np.int64), flag, score, True)


@dataclass
class _Pool:
    """One (detector, attack type) cell: summed counts, latencies, pooled scores."""

    runs: int = 0
    positives: int = 0
    negatives: int = 0
    true_positives: int = 0
    false_positives: int = 0
    latencies: list[float] = field(default_factory=list)
    scores: list[np.ndarray] = field(default_factory=list)
    labels: list[np.ndarray] = field(default_factory=list)

    def add(self, s: Score, scores: np.ndarray | None, labels: np.ndarray | None) -> None:
        self.runs += 1
        self.positives += s.positives
        self.negatives += s.negatives
        self.true_positives += s.true_positives
        self.false_positives += s.false_positives
        if math.isfinite(s.latency_s):
            self.latencies.append(s.latency_s)
        if scores is not None and labels is not None:
            self.scores.append(scores)
            self.labels.append(labels)


@dataclass(frozen=True)
class BenchmarkRow:
    """One table row: a detector on one attack type (pooled over its runs) [s for latency]."""

    detector: str
    attack: str
    runs: int
    score: Score
    curves: Curves | None

    def to_json(self) -> dict[str, Any]:
        """JSON-ready (NaN as null)."""
        def clean(x: float | None) -> float | None:
            return None if x is None or math.isnan(x) else x
        s, c = self.score, self.curves
        return {'detector': self.detector, 'attack': self.attack, 'runs': self.runs,
                'positives': s.positives, 'negatives': s.negatives,
                'true_positives': s.true_positives, 'false_positives': s.false_positives,
                'tpr': clean(s.tpr), 'fpr': clean(s.fpr), 'precision': clean(s.precision),
                'latency_s': clean(s.latency_s),
                'roc_auc': None if c is None else clean(c.roc_auc),
                'pr_auc': None if c is None else clean(c.pr_auc)}


def _rows(detector: str, pools: dict[str, _Pool]) -> list[BenchmarkRow]:
    out = []
    for attack in sorted(pools):
        p = pools[attack]
        latency = float(np.mean(p.latencies)) if p.latencies else math.nan
        s = Score(attack, p.positives, p.negatives, p.true_positives, p.false_positives,
                  latency)
        c = None
        if p.scores:
            y = np.concatenate(p.labels)
            if y.any() and not y.all():
                c = curves(np.concatenate(p.scores), y)
        out.append(BenchmarkRow(detector, attack, p.runs, s, c))
    return out


Factory = Callable[[], IdsDetector]


def suite_rows(name: str, factory: Factory, groups: Sequence[SuiteGroup], gap_s: float
               ) -> list[BenchmarkRow]:
    """One detector on a suite: per preset fitted afresh on its benign training runs, scored
    on its test runs; rows pool the presets' runs per attack type."""
    pools: dict[str, _Pool] = {}
    for group in groups:
        _score_group(name, factory, group, gap_s, pools)
    return _rows(name, pools)


def _score_group(name: str, factory: Factory, group: SuiteGroup, gap_s: float,
                 pools: dict[str, _Pool]) -> None:
    detector = factory()
    detector.fit([run.frames for run in group.train])
    for recorded in group.test:
        # Every frame is fed, so every frame is scored (score_run limits a run recorded with
        # the in-loop IDS to the ticks that IDS read).
        run = replace(recorded, clients=tuple(c for c in recorded.clients if c != 'ids'))
        alerts = detector_alerts(detector, run.frames, run.seed, run.tick_period_ns, name)
        result = score_run(alerts, run, gap_s)
        label = run.sender == 'attacker'
        for attack, s in result.frame_scores.items():
            with_curve = result.curves.get(attack) is not None
            pools.setdefault(attack, _Pool()).add(
                s, alerts.score if with_curve else None, label if with_curve else None)


def road_rows(name: str, factory: Factory, road_dir: Path, gap_s: float
              ) -> list[BenchmarkRow]:
    """One detector on every labelled ROAD capture: fitted on its benign start, scored from
    the injection onset on (one row per capture)."""
    from simdat_ids.evaluation.log_reader import read_log
    from simdat_ids.evaluation.scoring import road_captures, road_labels

    captures = [(log, attack) for log, attack in road_captures(road_dir) if attack is not None]
    if not captures:
        raise InputError(f'{road_dir}: no *.log attack captures that metadata.json describes')
    rows = []
    for log, attack in captures:
        batch, report = read_log(log)
        if len(batch) == 0:
            raise InputError(f'{log}: no frames')
        start_ns = report.first_time_ns if report.first_time_ns >= 0 else int(batch.time_ns[0])
        onset_ns = start_ns + round(attack.interval_s[0] * 1e9)
        detector = factory()
        detector.fit([batch.take(batch.time_ns < onset_ns)])
        alerts = detector_alerts(detector, batch, 0, DEFAULT_TICK_PERIOD_NS, name)
        result = score_log(alerts, batch, report.first_time_ns, attack, None, gap_s, str(log))
        s = result.frame_scores[attack.name]
        scored = batch.time_ns >= onset_ns
        label = road_labels(batch, attack, start_ns)
        pool = _Pool()
        pool.add(s, alerts.score[scored], label[scored])
        row = _rows(name, {ROAD_PREFIX + log.stem: pool})[0]
        rows.append(BenchmarkRow(row.detector, row.attack, row.runs, s, row.curves))
    return rows


@dataclass(frozen=True)
class Benchmark:
    """The whole table and what each part was fitted on."""

    rows: tuple[BenchmarkRow, ...]
    suite: str
    train_runs: tuple[str, ...]  # run folders, relative to the suite
    test_runs: int
    road: str | None

    def to_json(self) -> dict[str, Any]:
        """One JSON document."""
        return {'suite': self.suite, 'train_runs': list(self.train_runs),
                'test_runs': self.test_runs, 'road': self.road,
                'rows': [r.to_json() for r in self.rows]}

    def markdown(self) -> list[str]:
        """The table as markdown lines."""
        def f(x: float | None, spec: str) -> str:
            return '–' if x is None or math.isnan(x) else format(x, spec)
        out = ['| detector | attack | runs | TPR | FPR | precision | latency [s] | ROC AUC | '
               'PR AUC |', '|---|---|---|---|---|---|---|---|---|']
        for r in self.rows:
            s, c = r.score, r.curves
            out.append(f'| {r.detector} | {r.attack} | {r.runs} | {f(s.tpr, ".4f")} | '
                       f'{f(s.fpr, ".5f")} | {f(s.precision, ".4f")} | '
                       f'{f(s.latency_s, ".3f")} | '
                       f'{f(None if c is None else c.roc_auc, ".4f")} | '
                       f'{f(None if c is None else c.pr_auc, ".4f")} |')
        return out



@dataclass(frozen=True, eq=False)
class SuiteGroup:
    """The runs of one vehicle preset (its own CAN ids): benign training runs, test runs."""

    preset: str
    train: tuple[SimRun, ...]
    test: tuple[SimRun, ...]


def run_folders(suite_dir: Path) -> list[Path]:
    """Every run folder under ``suite_dir`` (a manifest.json beside a rosbag2/), sorted by
    relative path (never file-system order)."""
    found = sorted(p.parent for p in suite_dir.rglob('manifest.json')
                   if (p.parent / 'rosbag2').is_dir())
    if not found:
        raise InputError(f'{suite_dir}: no suite.json and no run folders (manifest.json + '
                         'rosbag2/) in it')
    return found


def split(preset: str, runs: Sequence[tuple[str, bool, SimRun]]) -> SuiteGroup:
    """(id, benign, run) in id order -> the group: benign runs alternate train / test (the
    first one training), every attacked run is a test run."""
    benign = [r for _, is_benign, r in runs if is_benign]
    if not benign:
        raise InputError(f'preset {preset or "-"}: no benign run to fit the detectors on')
    train = benign[0::2]
    chosen = {id(r) for r in train}
    return SuiteGroup(preset, tuple(train),
                      tuple(r for _, _, r in runs if id(r) not in chosen))


def load_groups(suite_dir: Path) -> list[SuiteGroup]:
    """A suite (``suite.json``: :mod:`simdat_ids.evaluation.suite`) or a folder of run folders,
    grouped by vehicle preset (run folders: by the scenario's ``vehicle:``), presets sorted."""
    from simdat_ids.evaluation.sim_eval import attack_windows
    from simdat_ids.evaluation.suite import BENIGN, SUITE_MANIFEST, load_suite

    by_preset: dict[str, list[tuple[str, bool, SimRun]]] = {}
    if (suite_dir / SUITE_MANIFEST).exists():
        for run in load_suite(suite_dir).runs:
            by_preset.setdefault(run.preset, []).append(
                (run.run_id, run.attack == BENIGN, run.sim_run()))
    else:
        from simdat_ids.evaluation.sim_run import read_run

        for path in run_folders(suite_dir):
            sim = read_run(path)
            by_preset.setdefault(_vehicle(path), []).append(
                (str(path.relative_to(suite_dir)), not attack_windows(sim), sim))
    return [split(preset, sorted(runs, key=lambda r: r[0]))
            for preset, runs in sorted(by_preset.items())]


def _vehicle(run_dir: Path) -> str:
    import json

    import yaml

    try:
        doc = json.loads((run_dir / 'manifest.json').read_text())
        scenario = yaml.safe_load(str(doc.get('scenario', ''))) or {}
    except (OSError, ValueError, yaml.YAMLError):
        return ''
    return str(scenario.get('vehicle', '')) if isinstance(scenario, dict) else ''
