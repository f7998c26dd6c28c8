"""Per-frame scores of a simulated run, tallied chunk by chunk of its frames.

The figures ``sim_eval.summarize`` prints are sums (positives, negatives, true and false
positives per attack and rule) and minima (the first alerted positive's time), so they can be
taken over consecutive chunks of the frames without holding the run's frame columns: what a
30-min run's end-of-run scoring held was ~900 000 frames' columns, the per-tick IDS and
attacker states and the alerts (issue 14: the +48 MiB step at the end of a long run).
``summarize_recorded`` reads a run folder's recording twice, first the IDS and attacker
states (small: the alerts as three integer columns, the attack timeline as two), then the
frames in chunks; ``sim_eval.summarize`` is the same tally over one chunk, all frames.

An alert marks the last frame in bus order with its (bus time, CAN id); chunks are cut
only between different bus times, so that frame is always in the chunk holding the time.
"""

from __future__ import annotations

import sys
from array import array
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from simdat_ids.attacks.attacker_client import ATTACK_NAMES
from simdat_ids.detection.alerts import RULE_NAMES
from simdat_ids.evaluation import sim_run
from simdat_ids.evaluation.scoring import Score

if TYPE_CHECKING:  # sim_eval imports this module
    from simdat_ids.evaluation.sim_eval import AttackWindow, DetectionSummary

ANY_RULE = 'any'
# An alert up to this long after a suspension ends still counts (the outage is seen late).
SUSPENSION_GRACE_NS = 500_000_000
CHUNK_FRAMES = 1 << 16
"""Frames per chunk of ``summarize_recorded`` (a chunk's columns are ~3 MB)."""


class AttackTimeline:
    """The attacker's state per tick, as it was recorded, kept as columns: the attack
    windows and the attack of each frame's tick."""

    def __init__(self) -> None:
        self._first: dict[int, int] = {}
        self._last: dict[int, int] = {}
        self._ecu: dict[int, str] = {}
        self._ticks = array('q')
        self._codes = array('q')
        self._table: tuple[np.ndarray, np.ndarray] | None = None

    @staticmethod
    def of(states: Iterable[Any]) -> AttackTimeline:
        """The timeline of ``AttackState`` records (tick, attack, active, suspended_ecu)."""
        timeline = AttackTimeline()
        for s in states:
            timeline.add(s.tick, s.attack, s.active, s.suspended_ecu)
        return timeline

    def add(self, tick: int, attack: int, active: bool, suspended_ecu: str) -> None:
        """One recorded attacker state, in recording order."""
        if active:
            self._first.setdefault(attack, tick)
            self._last[attack] = tick
            if suspended_ecu:
                self._ecu.setdefault(attack, suspended_ecu)
        self._ticks.append(tick)
        self._codes.append(attack)
        self._table = None

    def windows(self, tick_period_ns: int) -> tuple[AttackWindow, ...]:
        """The attacks of the run (onset = start of the first active tick), by onset."""
        from simdat_ids.evaluation.sim_eval import AttackWindow

        first, last, ecu = self._first, self._last, self._ecu
        return tuple(AttackWindow(ATTACK_NAMES.get(code, str(code)), first[code] * tick_period_ns,
                                  (last[code] + 1) * tick_period_ns, ecu.get(code, ''))
                     for code in sorted(first, key=lambda c: (first[c], c)))

    def frame_attacks(self, frame_tick: np.ndarray) -> np.ndarray:
        """Per frame, the attack in the tick it was queued (0: none; a tick recorded twice
        takes its last state)."""
        n = len(frame_tick)
        if not len(self._ticks) or not n:
            return np.zeros(n, np.int64)
        if self._table is None:
            ticks = np.frombuffer(self._ticks, np.int64)
            codes = np.frombuffer(self._codes, np.int64)
            order = np.argsort(ticks, kind='stable')
            ticks, codes = ticks[order], codes[order]
            last = np.append(ticks[1:] != ticks[:-1], True)   # the last state of each tick
            self._table = (ticks[last], codes[last])
        ticks, codes = self._table
        at = np.minimum(np.searchsorted(ticks, frame_tick), len(ticks) - 1)
        return np.where(ticks[at] == frame_tick, codes[at], 0)


def frame_finder(time_ns: np.ndarray, arbitration_id: np.ndarray) -> Any:
    """index(bus time [ns], id) -> the last frame with both, or None.

    Binary search in place for frames in bus order (nondecreasing times; no sorted copies);
    other orders are sorted first.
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


@dataclass
class _Tally:
    positives: int = 0
    negatives: int = 0
    tp: int = 0
    fp: int = 0
    first_ns: int | None = None

    def add(self, h: np.ndarray, y: np.ndarray, t: np.ndarray) -> None:
        hy = h & y
        tp = int(np.count_nonzero(hy))
        self.positives += int(y.sum())
        self.negatives += int((~y).sum())
        self.tp += tp
        self.fp += int(np.count_nonzero(h & ~y))
        if tp:
            first = int(t[hy].min())
            self.first_ns = first if self.first_ns is None else min(self.first_ns, first)

    def score(self, name: str, onset_ns: int | None) -> Score:
        latency = float('nan')
        if onset_ns is not None and self.tp:
            assert self.first_ns is not None
            latency = (self.first_ns - onset_ns) * 1e-9
        return Score(name, self.positives, self.negatives, self.tp, self.fp, latency)


@dataclass
class _Suspended:
    before: set[int] = field(default_factory=set)  # ids the suspended ECU sent before onset


class RunTally:
    """The per-frame figures of ``alerts`` (bus time [ns], CAN id, rule per alert) against
    a run's ground truth, fed its frames in bus order, chunk by chunk (``add``)."""

    def __init__(self, windows: tuple[AttackWindow, ...], timeline: AttackTimeline,
                 alert_time_ns: np.ndarray, alert_id: np.ndarray, alert_rule: np.ndarray,
                 scored_until_ns: int | None = None) -> None:
        from simdat_ids.evaluation.sim_eval import AttackWindow

        self.windows = windows
        self._timeline = timeline
        order = np.argsort(alert_time_ns, kind='stable')
        self._a_t = alert_time_ns[order]
        self._a_id = alert_id[order].tolist()
        self._a_rule = alert_rule[order].tolist()
        self._raw_alerts = (alert_time_ns, alert_id, alert_rule)
        self._until = scored_until_ns
        self.rule_ids = sorted(RULE_NAMES)
        names = {w.attack for w in windows}
        self._multi = len(names) > 1
        self._parts: list[tuple[AttackWindow, int, list[_Tally]]] = []
        self._suspended: dict[int, _Suspended] = {}
        for k, window in enumerate(windows or (AttackWindow('none', -1, -1),)):
            if window.attack == 'suspension':
                self._suspended[k] = _Suspended()
                continue
            code = next((c for c, name in ATTACK_NAMES.items() if name == window.attack), 0)
            self._parts.append((window, code, [_Tally() for _ in range(len(self.rule_ids) + 1)]))
        self.frames_scored = 0
        self.attacker_frames = 0
        self._ids: set[int] = set()

    def add(self, time_ns: np.ndarray, arbitration_id: np.ndarray, sender: np.ndarray,
            frame_tick: np.ndarray) -> None:
        """The next frames in bus order: bus time [ns], CAN id, sender (ground truth) and
        the tick each was queued in. A chunk must hold every frame of its bus times."""
        n = len(time_ns)
        if not n:
            return
        find = frame_finder(time_ns, arbitration_id)
        rule_ids = self.rule_ids
        hit = np.zeros((len(rule_ids), n), bool)
        lo = int(np.searchsorted(self._a_t, int(time_ns.min()), 'left'))
        hi = int(np.searchsorted(self._a_t, int(time_ns.max()), 'right'))
        a_t, a_id, a_rule = self._a_t[lo:hi].tolist(), self._a_id[lo:hi], self._a_rule[lo:hi]
        for t, can_id, rule in zip(a_t, a_id, a_rule, strict=True):
            k = find(t, can_id)
            if k is not None:
                hit[rule_ids.index(rule), k] = True
        label = sender == 'attacker'
        scored = (np.ones(n, bool) if self._until is None else time_ns < self._until)
        self.frames_scored += int(scored.sum())
        self.attacker_frames += int(label.sum())
        frame_attack = self._timeline.frame_attacks(frame_tick)
        any_hit = np.asarray(hit.any(axis=0))
        for _, code, tallies in self._parts:
            # Positives of this attack; other attacks' frames are neither positive nor negative.
            mine = label & (frame_attack == code) if self._multi else label
            mask = scored & (mine | ~label)
            y, t = mine[mask], time_ns[mask]
            for i, tally in enumerate(tallies[:-1]):
                tally.add(hit[i][mask], y, t)
            tallies[-1].add(any_hit[mask], y, t)
        for k, sus in self._suspended.items():
            window = self.windows[k]
            before = (time_ns < window.onset_ns) & (sender == window.suspended_ecu)
            sus.before.update(int(i) for i in arbitration_id[before].tolist())
        self._ids.update(int(i) for i in arbitration_id.tolist())

    def scores(self) -> dict[str, tuple[Score, ...]]:
        """Per attack (in window order), the score of each rule and of any rule."""
        out: dict[str, tuple[Score, ...]] = {}
        parts = iter(self._parts)
        for k, window in enumerate(self.windows or (None,)):
            if k in self._suspended:
                assert window is not None
                out[window.attack] = self._suspension(window, sorted(self._suspended[k].before))
                continue
            w, _, tallies = next(parts)
            onset = w.onset_ns if w.onset_ns >= 0 else None
            names = [RULE_NAMES[r] for r in self.rule_ids] + [ANY_RULE]
            out[w.attack] = tuple(t.score(name, onset) for name, t in zip(names, tallies,
                                                                          strict=True))
        return out

    def _suspension(self, window: AttackWindow, silenced: list[int]) -> tuple[Score, ...]:
        a_t, a_id, a_rule = (c.tolist() for c in self._raw_alerts)
        in_window = [(t, i, r) for t, i, r in zip(a_t, a_id, a_rule, strict=True)
                     if window.onset_ns <= t < window.end_ns + SUSPENSION_GRACE_NS]
        out = []
        rule_ids = self.rule_ids
        for name, rules in ([(RULE_NAMES[r], {r}) for r in rule_ids]
                            + [(ANY_RULE, set(rule_ids))]):
            mine = [a for a in in_window if a[2] in rules]
            caught = {a[1] for a in mine} & set(silenced)
            others = {a[1] for a in mine} - set(silenced)
            first = min((a[0] for a in mine if a[1] in caught), default=None)
            latency = float('nan') if first is None else (first - window.onset_ns) * 1e-9
            n_ids = len(self._ids)
            out.append(Score(name, len(silenced), max(0, n_ids - len(silenced)), len(caught),
                             len(others), latency))
        return tuple(out)


def alert_columns(alerts: Sequence[Any]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Bus time [ns], CAN id and rule of each ``IdsAlert`` as int64 columns."""
    n = len(alerts)
    return (np.fromiter((a.bus_time_ns for a in alerts), np.int64, n),
            np.fromiter((a.arbitration_id for a in alerts), np.int64, n),
            np.fromiter((a.rule for a in alerts), np.int64, n))


def summarize_recorded(run_dir: Path, chunk_frames: int = CHUNK_FRAMES
                       ) -> DetectionSummary | None:
    """``sim_eval.summarize_run`` of a run's recorded alerts, in chunks of about
    ``chunk_frames`` frames; None when the recorded frames are not in bus-time order (the
    caller then scores the whole run read back)."""
    from simdat_ids.evaluation.sim_eval import DetectionSummary

    header = sim_run.read_header(run_dir)
    a_t, a_id, a_rule = array('q'), array('q'), array('q')
    timeline = AttackTimeline()
    last_tick = 0
    for topic, msg in sim_run.messages(header.mcaps, (sim_run.IDS_TOPIC,
                                                      sim_run.ATTACKER_TOPIC)):
        if topic == sim_run.IDS_TOPIC:
            last_tick = max(last_tick, int(msg.tick))
            for a in msg.alerts:
                a_t.append(int(a.bus_time_ns))
                a_id.append(int(a.arbitration_id))
                a_rule.append(int(a.rule))
        else:
            timeline.add(int(msg.tick), int(msg.attack), bool(msg.active),
                         str(msg.suspended_ecu))
    windows = timeline.windows(header.tick_period_ns)
    # The IDS reads at tick k what crossed the bus in k-1: the last tick is never read.
    tally = RunTally(windows, timeline, np.frombuffer(a_t, np.int64),
                     np.frombuffer(a_id, np.int64), np.frombuffer(a_rule, np.int64),
                     last_tick * header.tick_period_ns)
    chunk = _Chunk()
    prev_ns = -(1 << 63)
    for _, msg in sim_run.messages(header.mcaps, (sim_run.FRAMES_TOPIC,)):
        t = int(msg.bus_time_ns)
        if t < prev_ns:
            return None  # not in bus order: the chunks could split a (time, id)
        if t != prev_ns and len(chunk.times) >= chunk_frames:
            chunk = chunk.flush(tally)  # cut between two bus times only
        prev_ns = t
        chunk.times.append(t)
        chunk.ids.append(int(msg.arbitration_id))
        chunk.ticks.append(int(msg.tick))
        chunk.senders.append(sys.intern(str(msg.sender)))  # a handful of ECUs
    chunk.flush(tally)
    return DetectionSummary(str(Path(run_dir)), header.scenario_name, header.seed,
                            tally.frames_scored, tally.attacker_frames, len(a_t), 'recorded',
                            windows, tally.scores())


class _Chunk:
    """Frames read but not yet tallied, as typed columns."""

    def __init__(self) -> None:
        self.times = array('q')
        self.ids = array('q')
        self.ticks = array('q')
        self.senders: list[str] = []

    def flush(self, tally: RunTally) -> _Chunk:
        tally.add(np.frombuffer(self.times, np.int64), np.frombuffer(self.ids, np.int64),
                  np.array(self.senders, dtype=object), np.frombuffer(self.ticks, np.int64))
        return _Chunk()
