"""Score the IDS on a simulated run against its ground truth.

Labels: a delivered frame is positive iff its ``sender`` is 'attacker'; its attack type is
the attacker's ``attack`` in the tick the frame was queued. Onset of an attack type = start of
its first active tick. Alerts are those recorded on /simdat/ids/state (the lockstep IDS), or,
for a run without the IDS client (or ``offline=True``), those of the offline Detector on the
recorded frames. An alert marks the frame with its (bus time, CAN id).

Suspension injects nothing, so its per-frame scores are over the *silenced ids*: positives
are the ids the suspended client sent before the onset, a true positive is one alerted in
the attack window (frames missing / late frame) and the latency is the first such alert.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, cast

import numpy as np

from simdat_ids.detection.detector import Detector
from simdat_ids.detection.ids_client import ids_config, to_ids_alert
from simdat_ids.detection.ids_state import IdsAlert
from simdat_ids.detection.model import Model
from simdat_ids.detection.profile import Profile, load_profile
from simdat_ids.evaluation.run_tally import (
    ANY_RULE,
    AttackTimeline,
    RunTally,
    alert_columns,
    frame_finder,
    summarize_recorded,
)
from simdat_ids.evaluation.scoring import Score
from simdat_ids.evaluation.sim_run import SimRun, read_header, read_run
from simdat_ids.rules.secoc_rule import SecOcContext


@dataclass(frozen=True)
class AttackWindow:
    """One attack in a run: its type and first and last frame on the bus [ns]."""
    attack: str
    onset_ns: int
    end_ns: int  # end of the last active tick
    suspended_ecu: str = ''


@dataclass(frozen=True)
class DetectionSummary:
    """Per attack type and rule (plus 'any'): per-frame TPR, FPR, precision, latency."""

    run: str
    scenario: str
    seed: int
    frames_scored: int
    attacker_frames: int
    alerts: int
    source: str  # 'recorded' (lockstep IDS) or 'offline' (Detector on the frames)
    windows: tuple[AttackWindow, ...]
    scores: dict[str, tuple[Score, ...]] = field(default_factory=dict)  # attack -> per rule

    def score_of(self, attack: str, rule: str = ANY_RULE) -> Score:
        """The score of one rule (any rule by default) on one attack."""
        for s in self.scores[attack]:
            if s.name == rule:
                return s
        raise KeyError(f'{attack}/{rule}')

    @property
    def benign_fpr(self) -> float:
        """FPR of any rule over the benign frames of the run."""
        first = next(iter(self.scores.values()))
        return first[-1].fpr

    def lines(self) -> list[str]:
        """The summary as printed lines."""
        head = (f'IDS ({self.source}) on {self.scenario}, seed {self.seed}: '
                f'{self.frames_scored} frames scored, {self.attacker_frames} injected, '
                f'{self.alerts} alerts')
        out = [head, f'{"attack":<14} {"rule":<12} {"TPR":>7} {"FPR":>8} {"precision":>9} '
                     f'{"latency_s":>9} {"P":>6} {"TP":>6} {"FP":>6}']
        for attack, scores in self.scores.items():
            for s in scores:
                out.append(f'{attack:<14} {s.name:<12} {_fmt(s.tpr, ".4f"):>7} '
                           f'{_fmt(s.fpr, ".5f"):>8} {_fmt(s.precision, ".4f"):>9} '
                           f'{_fmt(s.latency_s, ".4f"):>9} {s.positives:>6} '
                           f'{s.true_positives:>6} {s.false_positives:>6}')
        return out


def _fmt(x: float, spec: str) -> str:
    return '-' if math.isnan(x) else format(x, spec)


def attack_windows(run: SimRun) -> tuple[AttackWindow, ...]:
    """The attacks of a run, from the attacker's frames."""
    return AttackTimeline.of(run.attack_states).windows(run.tick_period_ns)


def offline_alerts(run: SimRun, profile: Profile, model: Model, secoc_key: bytes
                   ) -> tuple[IdsAlert, ...]:
    """The offline detector's alerts on a run's frames (to compare with the recorded IDS)."""
    context = SecOcContext(run.seed, secoc_key, run.tick_period_ns, profile.secoc_window_ticks)
    alerts = Detector(profile, model, context).detect(run.frames)
    ticks = run.frames.time_ns // run.tick_period_ns
    return tuple(to_ids_alert(a, int(ticks[a.frame_index])) for a in alerts)


def _frame_finder(time_ns: np.ndarray, arbitration_id: np.ndarray
                  ) -> Callable[[int, int], int | None]:
    """index(bus time [ns], id) -> the last frame with both, or None (run_tally)."""
    return cast(Callable[[int, int], 'int | None'], frame_finder(time_ns, arbitration_id))


def _frame_attacks(run: SimRun) -> np.ndarray:
    """Per frame, the attacker's ``attack`` in the tick the frame was queued (0: none); a
    tick recorded twice takes its last state, as a dict would."""
    return AttackTimeline.of(run.attack_states).frame_attacks(run.frame_tick)


def summarize(run: SimRun, alerts: tuple[IdsAlert, ...], source: str,
              scored_until_ns: int | None = None) -> DetectionSummary:
    """Per-frame figures of the alerts against the run's ground truth, per attack and rule
    (``run_tally.RunTally`` over all frames as one chunk)."""
    timeline = AttackTimeline.of(run.attack_states)
    windows = timeline.windows(run.tick_period_ns)
    tally = RunTally(windows, timeline, *alert_columns(alerts), scored_until_ns)
    frames = run.frames
    tally.add(frames.time_ns, frames.arbitration_id, run.sender, run.frame_tick)
    return DetectionSummary(str(run.path), run.scenario_name, run.seed, tally.frames_scored,
                            tally.attacker_frames, len(alerts), source, windows,
                            tally.scores())


def summarize_run(run_dir: Path, *, offline: bool = False, model: Model | None = None,
                  profile: Profile | None = None) -> DetectionSummary:
    """Score a run folder; recorded alerts unless ``offline`` or the IDS did not run."""
    if not offline:
        # The recorded alerts, tallied over chunks of frames: a long run's columns are never
        # all held (issue 14); frames out of bus order are scored whole below.
        header = read_header(run_dir)
        if 'ids' in header.clients:
            summary = summarize_recorded(run_dir)
            if summary is not None:
                return summary
    run = read_run(run_dir)
    if run.has_ids and not offline:
        last_tick = max((t for t, _, _ in run.ids_states), default=0)
        # The IDS reads at tick k what crossed the bus in k-1: the last tick is never read.
        return summarize(run, run.alerts, 'recorded', last_tick * run.tick_period_ns)
    config = ids_config(None)
    profile = profile or load_profile(config.profile_path)
    model = model or Model.load(config.model_path)
    return summarize(run, offline_alerts(run, profile, model, config.secoc_key), 'offline')
