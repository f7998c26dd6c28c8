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
from typing import Callable

import numpy as np

from simdat_ids.attacks.attacker_client import ATTACK_NAMES
from simdat_ids.detection.alerts import RULE_NAMES
from simdat_ids.detection.detector import Detector
from simdat_ids.detection.ids_client import ids_config, to_ids_alert
from simdat_ids.detection.ids_state import IdsAlert
from simdat_ids.detection.model import Model
from simdat_ids.detection.profile import Profile, load_profile
from simdat_ids.evaluation.scoring import Score, score
from simdat_ids.evaluation.sim_run import SimRun, read_run
from simdat_ids.rules.secoc_rule import SecOcContext

ANY_RULE = 'any'
# An alert up to this long after a suspension ends still counts (the outage is seen late).
SUSPENSION_GRACE_NS = 500_000_000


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
    first: dict[int, int] = {}
    last: dict[int, int] = {}
    ecu: dict[int, str] = {}
    for s in run.attack_states:
        if s.active:
            first.setdefault(s.attack, s.tick)
            last[s.attack] = s.tick
            if s.suspended_ecu:
                ecu.setdefault(s.attack, s.suspended_ecu)
    period = run.tick_period_ns
    return tuple(AttackWindow(ATTACK_NAMES.get(code, str(code)), first[code] * period,
                              (last[code] + 1) * period, ecu.get(code, ''))
                 for code in sorted(first, key=lambda c: (first[c], c)))


def offline_alerts(run: SimRun, profile: Profile, model: Model, secoc_key: bytes
                   ) -> tuple[IdsAlert, ...]:
    """The offline detector's alerts on a run's frames (to compare with the recorded IDS)."""
    context = SecOcContext(run.seed, secoc_key, run.tick_period_ns, profile.secoc_window_ticks)
    alerts = Detector(profile, model, context).detect(run.frames)
    ticks = run.frames.time_ns // run.tick_period_ns
    return tuple(to_ids_alert(a, int(ticks[a.frame_index])) for a in alerts)


def _frame_finder(time_ns: np.ndarray, arbitration_id: np.ndarray
                  ) -> Callable[[int, int], int | None]:
    """index(bus time [ns], id) -> the last frame with both, or None.

    Binary search instead of a dict of ~900 000 tuples (a 30-min run). Frames in bus order
    have nondecreasing times, so the columns are searched in place (no sorted copies, which
    were ~30 MB at the end of a 30-min run, issue 14); other orders are sorted first.
    """
    t = time_ns.astype(np.int64, copy=False)
    ids = arbitration_id
    order: np.ndarray | None = None
    if len(t) > 1 and bool((t[1:] < t[:-1]).any()):
        order = np.lexsort((np.arange(len(t)), ids, t))
        t, ids = t[order], ids[order]

    def find(bus_time_ns: int, can_id: int) -> int | None:
        lo = int(np.searchsorted(t, bus_time_ns, 'left'))
        hi = int(np.searchsorted(t, bus_time_ns, 'right'))
        if lo == hi:
            return None
        same = np.flatnonzero(ids[lo:hi] == can_id)
        if not len(same):
            return None
        if order is None:
            return lo + int(same[-1])   # the last of equal times and id: bus order
        return int(order[lo + int(same[-1])])   # sorted by index within equal (time, id)

    return find


def _frame_attacks(run: SimRun) -> np.ndarray:
    """Per frame, the attacker's ``attack`` in the tick the frame was queued (0: none).

    Vectorised (a 30-min run has ~900 000 frames: a list of Python ints per frame was ~45 MB
    at the run's end); a tick recorded twice takes its last state, as a dict would.
    """
    n = len(run.frame_tick)
    if not run.attack_states or not n:
        return np.zeros(n, np.int64)
    ticks = np.fromiter((s.tick for s in run.attack_states), np.int64, len(run.attack_states))
    codes = np.fromiter((s.attack for s in run.attack_states), np.int64,
                        len(run.attack_states))
    order = np.argsort(ticks, kind='stable')
    ticks, codes = ticks[order], codes[order]
    last = np.append(ticks[1:] != ticks[:-1], True)   # the last state of each tick
    ticks, codes = ticks[last], codes[last]
    at = np.minimum(np.searchsorted(ticks, run.frame_tick), len(ticks) - 1)
    return np.where(ticks[at] == run.frame_tick, codes[at], 0)


def summarize(run: SimRun, alerts: tuple[IdsAlert, ...], source: str,
              scored_until_ns: int | None = None) -> DetectionSummary:
    """Per-frame figures of the alerts against the run's ground truth, per attack and rule."""
    frames = run.frames
    n = len(frames)
    find = _frame_finder(frames.time_ns, frames.arbitration_id)
    rule_ids = sorted(RULE_NAMES)
    hit = np.zeros((len(rule_ids), n), bool)
    frame_alerts: list[IdsAlert] = []
    loose: list[IdsAlert] = []  # alerts about no frame (frames missing)
    for a in alerts:
        k = find(a.bus_time_ns, a.arbitration_id)
        if k is None:
            loose.append(a)
        else:
            hit[rule_ids.index(a.rule), k] = True
            frame_alerts.append(a)
    label = run.sender == 'attacker'
    scored = np.ones(n, bool) if scored_until_ns is None else frames.time_ns < scored_until_ns
    frame_attack = _frame_attacks(run)
    windows = attack_windows(run)
    names = {w.attack for w in windows}
    scores: dict[str, tuple[Score, ...]] = {}
    for window in windows or (AttackWindow('none', -1, -1),):
        code = next((c for c, name in ATTACK_NAMES.items() if name == window.attack), 0)
        onset = window.onset_ns if window.onset_ns >= 0 else None
        if window.attack == 'suspension':
            scores[window.attack] = _suspension(run, window, alerts, rule_ids)
            continue
        # Positives of this attack; other attacks' frames are neither positive nor negative.
        mine = label & (frame_attack == code) if len(names) > 1 else label
        mask = scored & (mine | ~label)
        per_rule = [score(RULE_NAMES[r], hit[i], mine, frames.time_ns, onset, mask)
                    for i, r in enumerate(rule_ids)]
        any_hit = np.asarray(hit.any(axis=0))
        per_rule.append(score(ANY_RULE, any_hit, mine, frames.time_ns, onset, mask))
        scores[window.attack] = tuple(per_rule)
    return DetectionSummary(str(run.path), run.scenario_name, run.seed, int(scored.sum()),
                            int(label.sum()), len(alerts), source, windows, scores)


def _suspension(run: SimRun, window: AttackWindow, alerts: tuple[IdsAlert, ...],
                rule_ids: list[int]) -> tuple[Score, ...]:
    before = run.frames.time_ns < window.onset_ns
    silenced = sorted({int(i) for i in run.frames.arbitration_id[
        before & (run.sender == window.suspended_ecu)].tolist()})
    in_window = [a for a in alerts
                 if window.onset_ns <= a.bus_time_ns < window.end_ns + SUSPENSION_GRACE_NS]
    out = []
    for name, rules in [(RULE_NAMES[r], {r}) for r in rule_ids] + [(ANY_RULE, set(rule_ids))]:
        mine = [a for a in in_window if a.rule in rules]
        caught = {a.arbitration_id for a in mine} & set(silenced)
        others = {a.arbitration_id for a in mine} - set(silenced)
        first = min((a.bus_time_ns for a in mine if a.arbitration_id in caught), default=None)
        latency = float('nan') if first is None else (first - window.onset_ns) * 1e-9
        n_ids = len({int(i) for i in run.frames.arbitration_id.tolist()})
        out.append(Score(name, len(silenced), max(0, n_ids - len(silenced)), len(caught),
                         len(others), latency))
    return tuple(out)


def summarize_run(run_dir: Path, *, offline: bool = False, model: Model | None = None,
                  profile: Profile | None = None) -> DetectionSummary:
    """Score a run folder; recorded alerts unless ``offline`` or the IDS did not run."""
    run = read_run(run_dir)
    if run.has_ids and not offline:
        last_tick = max((t for t, _, _ in run.ids_states), default=0)
        # The IDS reads at tick k what crossed the bus in k-1: the last tick is never read.
        return summarize(run, run.alerts, 'recorded', last_tick * run.tick_period_ns)
    config = ids_config(None)
    profile = profile or load_profile(config.profile_path)
    model = model or Model.load(config.model_path)
    return summarize(run, offline_alerts(run, profile, model, config.secoc_key), 'offline')
