"""Periodicity by clock offset: each periodic id's frames on a slot grid tracked over time.

After Cho & Shin, "Fingerprinting Electronic Control Units for Vehicle Intrusion Detection"
(USENIX Security 2016): a periodic ECU sends on its own clock, so its frames sit on a grid
t = phase + k * T with a small jitter, and the grid drifts slowly (clock skew). Instead of
judging each inter-arrival on its own (a late frame then an early one: two alerts for one
jitter), every frame is judged by its offset from the nearest slot of its id's grid:

- ``T`` per id: from training, the least-squares slope of time over slot number;
- the phase is tracked block by block (``fit.offset_block_s``): after each block it moves by
  the mean offset of the block's frames within a quarter period of the grid, one per slot
  (the nearest: a second frame in a slot, an attacker's or an event-triggered send of a
  cyclic+event id, does not pull the grid off the genuine frames), so skew and a slowly
  moving schedule are followed, while frames an attacker adds at other times average out (or
  lie beyond a quarter period and do not count);
- early and late tolerances per id: the tail of the training offsets (rules/thresholds.py),
  floored by the median tolerance of the ids with many frames (arbitration delay is the
  bus's, and a slow id has few training frames); an id
  whose tolerances reach half a period has no usable grid and is not checked;
- when a block holds frames of an id but none within a quarter period, the grid is acquired
  again on the next block (the ECU's schedule jumped);
- two frames of an id closer than a period less both tolerances share a slot: the one with
  more bytes outside their trained states is flagged, on a tie the one farther from the grid
  (unless the id did that in training);
- clock drift (Cho & Shin's accumulated offset, by blocks): the grid's phase step of each
  block is 0 on average for the ECU the period was trained on (the period includes its
  skew) with a trained sigma per id; a two-sided CUSUM of the steps in sigma (allowance
  ``DRIFT_K``, each block clipped to ``DRIFT_CLIP``, decision interval ``DRIFT_H`` for an
  in-control run length of ``DRIFT_ARL_BLOCKS``) alarms when an id's frames come from a
  clock of another skew, e.g. a masquerading ECU that keeps the period and stays on the
  grid the tracker follows; while it alarms every frame of the id is alerted (hysteresis:
  the CUSUM is capped at ``DRIFT_H + DRIFT_CLIP``, so the alarm ends a few blocks after the
  drift does).

- jitter tracking (``fit.jitter_tracking``): an id's release jitter is not the same from one
  capture to the next (the same ECU, another day: ROAD's 0x498 keeps +/-1.3 ms in two benign
  starts and +/-6 ms in a third), so the tolerances follow it: each id keeps the absolute
  offsets of its last ``JITTER_WINDOW`` grid frames (the frames that move the grid), and its
  early and late tolerances are the trained ones times the ratio of their median to the
  median of training, when that ratio exceeds 1 (never narrower than trained). An attacker's
  frames more than a quarter period off the grid do not enter it, and a minority of frames
  within it does not move a median. A frame is judged with the tolerances of the moment it
  is judged (an acquiring id's frames with its acquisition block's).

A frame an attacker adds between two genuine ones lands off the grid and is flagged, while the
genuine frames keep their slots and stay quiet; an ECU running on another clock drifts off the
grid. Frames of ids never seen in training are flagged as unknown, as the inter-arrival rule
does. The grids are tracked by a ``GridTracker``, fed once over a whole log offline and once
per tick in the loop (same alerts; an acquiring id's frames are judged when its block closes).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from simdat_ids.detection.alerts import (
    RULE_PERIODICITY,
    SEVERITY_HIGH,
    SEVERITY_LOW,
    SEVERITY_MEDIUM,
    AlertBuilder,
    AlertColumns,
)
from simdat_ids.detection.frames import last_index_per_key, previous_same_key
from simdat_ids.detection.profile import Profile
from simdat_ids.rules.features import Features, codes
from simdat_ids.rules.periodicity import MIN_TOLERANCE_S
from simdat_ids.rules.thresholds import tail_threshold

POOL_MIN_FRAMES = 200  # ids with this many training frames set the bus-wide floor

# Clock drift (module doc), chosen without data: a two-sided CUSUM (Page, Biometrika 1954) on
# each block's phase step in units of the id's training sigma, with the allowance for a drift
# of one sigma per block, each block's contribution clipped (a schedule step, a frame pair,
# is not a drift) and the decision interval for an in-control average run length of 1e5
# blocks per id (~14 h at 0.5 s blocks; Siegmund's approximation).
DRIFT_K = 0.5
DRIFT_CLIP = 3.0
DRIFT_ARL_BLOCKS = 1e5
DRIFT_MIN_BLOCKS = 10  # training blocks an id needs for its step sigma (else not checked)
DRIFT_MIN_SIGMA_S = 1e-6  # the timestamp resolution of a candump log


def cusum_interval(k: float, arl: float) -> float:
    """Decision interval h of a one-sided CUSUM with allowance ``k`` [sigma] whose in-control
    average run length is ``arl`` (Siegmund: ARL = (exp(2kb) - 2kb - 1) / (2k^2), b = h +
    1.166), by bisection."""
    lo, hi = 0.0, 100.0
    for _ in range(100):
        h = 0.5 * (lo + hi)
        b = 2 * k * (h + 1.166)
        if (math.exp(b) - b - 1) / (2 * k * k) < arl:
            lo = h
        else:
            hi = h
    return 0.5 * (lo + hi)


DRIFT_H = cusum_interval(DRIFT_K, DRIFT_ARL_BLOCKS)

# Jitter tracking (module doc), chosen without data: the offsets a median is taken over (a
# window of 32 frames is 0.3-3 s of a 10-100 ms id; the median of 32 has a relative standard
# error of ~0.2) and the fewest a ratio is taken from (a 200 ms id's acquisition block).
JITTER_WINDOW = 32
JITTER_MIN_FRAMES = 5


@dataclass(frozen=True, eq=False)
class ClockOffsetModel:
    """Per known id key (sorted): period [s], offset tolerances [s], checked or not; the
    tracking block [s]. The grid phases are acquired on the data checked (its first block)."""

    keys: np.ndarray
    period_s: np.ndarray
    early_tol_s: np.ndarray
    late_tol_s: np.ndarray
    periodic: np.ndarray
    block_s: float
    one_per_slot: np.ndarray  # per id: training never had two frames within one slot
    # per id: mean and sigma of its grid's phase step per block in training, less the
    # block's common mode [s] (NaN: drift unchecked)
    step_mean_s: np.ndarray | None = None
    step_sigma_s: np.ndarray | None = None
    # per id: how far the mean step differed between training captures [s] (their ECUs'
    # skews move a little from capture to capture); added to the CUSUM's allowance
    step_spread_s: np.ndarray | None = None
    # per id: median absolute offset of its grid frames in training [s] (None: the
    # tolerances are fixed; fit.jitter_tracking)
    offset_scale_s: np.ndarray | None = None


def block_offsets(t: np.ndarray, c: np.ndarray, phase: np.ndarray, period_s: np.ndarray,
                  steps: np.ndarray | None = None, moved: np.ndarray | None = None
                  ) -> np.ndarray:
    """One tracking block: offsets [s] of its frames (relative times ``t`` [s], id codes
    ``c``, all >= 0) from the grids; ``phase`` [s] (per id, NaN = not acquired) is moved to
    the grids after the block, in place. Ids without a phase acquire it from this block.
    ``steps`` (per id, optional) receives how far each locked id's grid moved [s] (NaN where
    it was acquired, lost or had no frame); ``moved`` (per frame, optional) which frames moved
    it (``grid_frames``)."""
    k = period_s.shape[0]
    period = period_s[c]
    new = np.isnan(phase[c])
    acquired = np.bincount(c[new], None, k) > 0
    if new.any():
        ang = 2 * np.pi * (t[new] / period[new])
        cs = np.bincount(c[new], np.cos(ang), k)
        sn = np.bincount(c[new], np.sin(ang), k)
        got = np.bincount(c[new], None, k) > 0
        phase[got] = np.arctan2(sn[got], cs[got]) / (2 * np.pi) * period_s[got]
    r = slot_offsets(t, c, phase, period_s)
    ok = grid_frames(t, c, r, period)
    if moved is not None:
        moved[:] = ok
    total = np.bincount(c[ok], r[ok], k)
    count = np.bincount(c[ok], None, k)
    upd = count > 0
    step = np.full(k, np.nan)
    step[upd] = total[upd] / count[upd]
    phase[upd] += step[upd]
    if steps is not None:
        steps[:] = np.where(acquired, np.nan, step)
    # Keep the reference slot near the block's end: a period error then never adds up.
    phase[upd] += period_s[upd] * np.rint((t[-1] - phase[upd]) / period_s[upd])
    # A block whose frames of an id all missed the grid: the ECU's schedule jumped (a
    # restart); lock again on the next block.
    seen = np.bincount(c, None, k) > 0
    phase[seen & ~upd] = np.nan
    return r


def grid_frames(t: np.ndarray, c: np.ndarray, r: np.ndarray, period: np.ndarray
                ) -> np.ndarray:
    """The frames of a block that move the grid (times ``t`` [s], id codes ``c``, offsets ``r``
    [s], their id's period [s]).

    The grid follows every frame within a quarter period of it (a schedule that moves by more
    than the alert tolerance is followed, not alerted on forever), one per slot: a frame an
    attacker puts at random times has a zero-mean offset there, and a second frame in a slot
    does not pull the grid off the genuine one."""
    return (np.abs(r) <= period / 4) & nearest_in_slot(t, c, r, period)


def nearest_in_slot(t: np.ndarray, c: np.ndarray, r: np.ndarray, period: np.ndarray
                    ) -> np.ndarray:
    """Per frame (relative times ``t`` [s], id codes ``c``, offsets ``r`` [s], its id's period
    [s]): whether it is the frame nearest to its slot among the frames of its id in that slot
    (one genuine frame per slot: an extra one, injected or event-triggered, must not move
    the grid; ties go to the earlier frame)."""
    slot = np.rint((t - r) / period).astype(np.int64)
    # Most blocks have no slot with two frames of an id: one sort of a combined key says so.
    pair_key = np.sort(c.astype(np.int64) * (np.int64(1) << 40) + slot)
    if not (pair_key[1:] == pair_key[:-1]).any():
        return np.ones(t.shape[0], bool)
    order = np.lexsort((np.arange(t.shape[0]), np.abs(r), slot, c))
    first = np.ones(t.shape[0], bool)
    sc, ss = c[order], slot[order]
    first[1:] = (sc[1:] != sc[:-1]) | (ss[1:] != ss[:-1])
    out = np.zeros(t.shape[0], bool)
    out[order[first]] = True
    return out


def slot_offsets(t: np.ndarray, c: np.ndarray, phase: np.ndarray, period_s: np.ndarray
                 ) -> np.ndarray:
    """Offsets [s] of frames at relative times ``t`` [s] (id codes ``c``) from the nearest
    slot of their id's grid (``phase`` [s], ``period_s`` [s] per id)."""
    period = period_s[c]
    d = t - phase[c]
    return d - period * np.rint(d / period)


def relative_s(time_ns: np.ndarray, base_ns: int) -> np.ndarray:
    """Times [s] relative to the first checked frame (float seconds keep sub-microsecond
    precision over days of traffic)."""
    return (time_ns - base_ns) * 1e-9


def grid_offsets(time_ns: np.ndarray, code: np.ndarray, period_s: np.ndarray, block_s: float,
                 steps: list[np.ndarray] | None = None, moved: np.ndarray | None = None
                 ) -> np.ndarray:
    """Offset of every frame from its id's tracked grid [s] (NaN where ``code`` < 0).

    ``time_ns`` must be non-decreasing. Each id acquires its grid in its first block from the
    circular mean of that block's frames (and again after a block that missed it).
    ``steps`` (optional) receives, per block, how far each id's grid moved [s] (NaN: no step);
    ``moved`` (per frame, optional, False where ``code`` < 0) which frames moved it.
    """
    n = time_ns.shape[0]
    k = period_s.shape[0]
    out = np.full(n, np.nan)
    sel = np.nonzero(code >= 0)[0]
    if sel.shape[0] == 0:
        return out
    rel = relative_s(time_ns[sel], int(time_ns[sel[0]]))
    c_all = code[sel]
    phase = np.full(k, np.nan)
    block = np.floor(rel / block_s).astype(np.int64)
    edges = np.flatnonzero(np.diff(block)) + 1
    starts = np.concatenate([[0], edges])
    stops = np.concatenate([edges, [sel.shape[0]]])
    for a, b in zip(starts.tolist(), stops.tolist(), strict=True):
        step = None if steps is None else np.full(k, np.nan)
        ok = None if moved is None else np.zeros(b - a, bool)
        out[sel[a:b]] = block_offsets(rel[a:b], c_all[a:b], phase, period_s, step, ok)
        if steps is not None and step is not None:
            steps.append(step)
        if moved is not None and ok is not None:
            moved[sel[a:b]] = ok
    return out


def _period(t_ns: np.ndarray) -> float:
    """Period of one id's training frames [s]: the slope of a least-squares line through
    (slot, time), slots numbered by the span over frame count (or by the median gap when
    frames were missing or doubled: the count then disagrees with the median)."""
    t = (t_ns - t_ns[0]) * 1e-9
    median = float(np.median(np.diff(t)))
    mean = float(t[-1] / (t.shape[0] - 1))
    guess = mean if abs(mean - median) <= 0.1 * median else median
    if guess <= 0:
        return median
    slot = np.rint(t / guess)
    if np.unique(slot).shape[0] < 2:
        return guess
    return float(np.polyfit(slot, t, 1)[0])


def calibrate(feat: Features, profile: Profile, drift: bool = False) -> ClockOffsetModel:
    """Period, phase and offset tolerances per id from benign training frames; with
    ``drift`` also the phase-step statistics of the drift check (which only a training set
    of several captures can validate: detection/training.py)."""
    fit = profile.fit
    keys = np.unique(feat.key)
    code = codes(feat.key, keys)
    n = keys.shape[0]
    period = np.ones(n)
    periodic = np.zeros(n, bool)
    order = np.argsort(code, kind='stable')
    bounds = np.searchsorted(code[order], np.arange(n + 1))
    for c in range(n):
        rows = order[bounds[c] : bounds[c + 1]]
        if rows.shape[0] < max(profile.min_frames, 3):
            continue
        gaps = np.diff(feat.time_ns[rows]) * 1e-9
        p = _period(feat.time_ns[rows])
        jitter = float(np.median(np.abs(gaps - np.median(gaps))))
        period[c] = p
        periodic[c] = p > 0 and jitter <= profile.aperiodic_jitter_fraction * p
    half = period / 2
    checked = np.where(periodic[code], code, -1)
    steps: list[np.ndarray] = []
    moved = np.zeros(feat.time_ns.shape[0], bool)
    offsets = grid_offsets(feat.time_ns, checked, period, fit.offset_block_s, steps, moved)
    p_fa, frac, conf = fit.false_alarm_per_frame, fit.tail_fraction, fit.tail_confidence
    own_early = np.zeros(n)
    own_late = np.zeros(n)
    for c in np.nonzero(periodic)[0].tolist():
        r = offsets[order[bounds[c] : bounds[c + 1]]]
        own_early[c] = tail_threshold(np.maximum(-r, 0.0), p_fa, frac, MIN_TOLERANCE_S, conf)
        own_late[c] = tail_threshold(np.maximum(r, 0.0), p_fa, frac, MIN_TOLERANCE_S, conf)
    # Arbitration delay is a property of the bus, not of one id: the median tolerance of the
    # ids with many training frames floors every id's own (a 100 ms id has tens of frames).
    counts = np.diff(bounds)
    rich = periodic & (counts >= POOL_MIN_FRAMES)
    bus_early = float(np.median(own_early[rich])) if rich.any() else MIN_TOLERANCE_S
    bus_late = float(np.median(own_late[rich])) if rich.any() else MIN_TOLERANCE_S
    early = np.where(periodic, np.maximum(own_early, bus_early), 0.0)
    late = np.where(periodic, np.maximum(own_late, bus_late), 0.0)
    periodic &= (early < half) & (late < half)
    one = np.zeros(n, bool)
    for c in np.nonzero(periodic)[0].tolist():
        gaps = np.diff(feat.time_ns[order[bounds[c] : bounds[c + 1]]]) * 1e-9
        one[c] = bool(gaps.min() >= period[c] - early[c] - late[c])
    mean, sigma = step_statistics(steps, periodic) if drift else (None, None)
    scale = offset_scales(offsets, moved, code, periodic) if fit.jitter_tracking else None
    return ClockOffsetModel(keys, period, early, late, periodic, fit.offset_block_s, one,
                            mean, sigma, offset_scale_s=scale)


def offset_scales(offsets: np.ndarray, moved: np.ndarray, code: np.ndarray,
                  periodic: np.ndarray) -> np.ndarray:
    """Per id: the median absolute offset [s] of its training frames that moved its grid
    (jitter tracking's reference; NaN for an unchecked id or one with too few such frames,
    whose tolerances then stay fixed)."""
    n = periodic.shape[0]
    out = np.full(n, np.nan)
    use = moved & (code >= 0)
    c, r = code[use], np.abs(offsets[use])
    order = np.argsort(c, kind='stable')
    c, r = c[order], r[order]
    bounds = np.searchsorted(c, np.arange(n + 1))
    for i in np.nonzero(periodic)[0].tolist():
        part = r[bounds[i] : bounds[i + 1]]
        if part.shape[0] >= JITTER_MIN_FRAMES:
            out[i] = max(float(np.median(part)), DRIFT_MIN_SIGMA_S)
    return out


def common_mode_removed(step: np.ndarray, sigma: np.ndarray) -> np.ndarray:
    """One block's phase steps [s] per id less their median over the ids the drift check
    covers (``sigma`` finite): the log's own clock (a capture host's, disciplined by NTP)
    moves every id's grid alike, an ECU on another clock moves only its own ids."""
    use = np.isfinite(step) & np.isfinite(sigma)
    if not use.any():
        return step
    return step - float(np.median(step[use]))


def step_statistics(steps: list[np.ndarray], periodic: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Per id: the mean and standard deviation [s] of its grid's phase steps over the
    training blocks, common mode removed (NaN with fewer than DRIFT_MIN_BLOCKS steps or for
    an unchecked id). The mean is what the period estimate left (a slow id with a missed or
    doubled frame in training), the sigma the noise the CUSUM is scaled by."""
    n = periodic.shape[0]
    if not steps:
        return np.full(n, np.nan), np.full(n, np.nan)
    table = np.vstack(steps)
    every = np.where(periodic, 1.0, np.nan)
    table = np.vstack([common_mode_removed(row, every) for row in table])
    count = np.isfinite(table).sum(axis=0)
    mean = np.full(n, np.nan)
    sigma = np.full(n, np.nan)
    ok = periodic & (count >= DRIFT_MIN_BLOCKS)
    if ok.any():
        mean[ok] = np.nanmean(table[:, ok], axis=0)
        sigma[ok] = np.maximum(np.nanstd(table[:, ok], axis=0, ddof=1), DRIFT_MIN_SIGMA_S)
    return mean, sigma


@dataclass(frozen=True, eq=False)
class GridAlerts:
    """Alerts the grid tracker decided: per alerted frame its reference (stream-wide frame
    index), bus time [ns] and id; ``columns.frame_index`` indexes these three arrays."""

    ref: np.ndarray
    time_ns: np.ndarray
    arbitration_id: np.ndarray
    columns: AlertColumns


class GridTracker:
    """The slot grids of one stream of frames, fed in order: offline one feed over a whole
    log, in the loop one feed per tick; ``finish`` closes the last block.

    A frame's offset is known when it arrives if its id's grid is locked at the start of its
    block; an id that acquires its grid in a block (from the whole block's frames) has its
    frames judged when the block closes, i.e. when the first checked frame of a later block
    arrives (or at ``finish``). Either way the alerts are those of one pass over the stream.
    """

    def __init__(self, model: ClockOffsetModel) -> None:
        self.model = model
        k = model.keys.shape[0]
        self._base_ns: int | None = None
        self._phase = np.full(k, np.nan)
        self._block: int | None = None  # number of the open block
        self._open: list[tuple[np.ndarray, np.ndarray]] = []  # its frames: (t [s], code)
        # Frames of the ids acquiring in the open block: (ref, code, env ns, ns, id, novelty).
        self._waiting: list[tuple[np.ndarray, ...]] = []
        # The last judged frame of each id: reference, offset [s], envelope time [ns], bus
        # time [ns], id, whether it was off the grid or alerted as the second in a slot.
        self._last_ref = np.full(k, -1, np.int64)
        self._last_r = np.zeros(k)
        self._last_env = np.zeros(k, np.int64)
        self._last_ns = np.zeros(k, np.int64)
        self._last_id = np.zeros(k, np.int64)
        self._last_off = np.zeros(k, bool)
        self._last_extra = np.zeros(k, bool)
        self._last_novel = np.zeros(k, np.int64)
        # Clock drift: the two one-sided CUSUMs of each id's phase steps [sigma] and the
        # score a frame judged now is alerted with (0: no drift alarm).
        sigma, mean = model.step_sigma_s, model.step_mean_s
        self._sigma = np.full(k, np.nan) if sigma is None or mean is None else sigma
        self._mean = np.zeros(k) if mean is None else mean
        spread = np.zeros(k) if model.step_spread_s is None else model.step_spread_s
        self._allow = DRIFT_K + np.nan_to_num(spread / self._sigma)
        self._cusum_up = np.zeros(k)
        self._cusum_down = np.zeros(k)
        self._drift = np.zeros(k)
        # The tolerances frames are judged with now, and (jitter tracking) each id's absolute
        # offsets of its last JITTER_WINDOW grid frames [s].
        self._early = model.early_tol_s.copy()
        self._late = model.late_tol_s.copy()
        self._recent = [np.zeros(0) for _ in range(k)]

    def feed(self, ref: np.ndarray, code: np.ndarray, env_ns: np.ndarray, time_ns: np.ndarray,
             arbitration_id: np.ndarray, novelty: np.ndarray | None = None) -> GridAlerts:
        """Frames of checked ids in stream order: references, id codes, monotone envelope
        times [ns] (``Features.time_ns``), bus times [ns], ids and how many bytes of each lie
        outside their trained states (None: 0); the alerts now decided."""
        judged: list[tuple[np.ndarray, ...]] = []
        if novelty is None:
            novelty = np.zeros(ref.shape[0], np.int64)
        if ref.shape[0]:
            if self._base_ns is None:
                self._base_ns = int(env_ns[0])
            rel = relative_s(env_ns, self._base_ns)
            block = np.floor(rel / self.model.block_s).astype(np.int64)
            edges = (np.flatnonzero(np.diff(block)) + 1).tolist()
            for a, b in zip([0, *edges], [*edges, ref.shape[0]], strict=True):
                if self._block is not None and int(block[a]) != self._block:
                    judged.extend(self._close())
                self._block = int(block[a])
                t, c = rel[a:b], code[a:b]
                self._open.append((t, c))
                wait = np.isnan(self._phase[c])
                if wait.any():
                    self._waiting.append(tuple(x[a:b][wait] for x in (
                        ref, code, env_ns, time_ns, arbitration_id, novelty)))
                now = ~wait
                if now.any():
                    r = slot_offsets(t[now], c[now], self._phase, self.model.period_s)
                    judged.append((ref[a:b][now], c[now], r, env_ns[a:b][now],
                                   time_ns[a:b][now], arbitration_id[a:b][now],
                                   novelty[a:b][now], self._drift[c[now]],
                                   self._early[c[now]], self._late[c[now]]))
        return self._judge(judged)

    def finish(self) -> GridAlerts:
        """Close the open block (end of the stream): the alerts that waited for it."""
        return self._judge(self._close())

    def _close(self) -> list[tuple[np.ndarray, ...]]:
        if not self._open:
            return []
        t = np.concatenate([p[0] for p in self._open])
        c = np.concatenate([p[1] for p in self._open])
        acquiring = np.isnan(self._phase)[c]
        step = np.full(self._phase.shape[0], np.nan)
        # Which frames moved the grids: only fit.jitter_tracking needs them.
        moved = np.zeros(t.shape[0], bool) if self.model.offset_scale_s is not None else None
        r = block_offsets(t, c, self._phase, self.model.period_s, step, moved)
        self._track_drift(step)
        if moved is not None:
            self._track_jitter(c[moved], np.abs(r[moved]))
        waiting = self._waiting
        self._open, self._waiting, self._block = [], [], None
        if not waiting:
            return []
        ref, code, env, ns, ids, nov = (np.concatenate([w[i] for w in waiting])
                                        for i in range(6))
        return [(ref, code, r[acquiring], env, ns, ids, nov, np.zeros(ref.shape[0]),
                 self._early[code], self._late[code])]

    def _track_jitter(self, c: np.ndarray, size_s: np.ndarray) -> None:
        # c, size_s: the block's grid frames in stream order (module doc: jitter tracking).
        m = self.model
        scales = m.offset_scale_s
        if scales is None:
            return
        order = np.argsort(c, kind='stable')
        c, size_s = c[order], size_s[order]
        ids, first = np.unique(c, return_index=True)
        for i, a, b in zip(ids.tolist(), first.tolist(), [*first[1:].tolist(), c.shape[0]],
                           strict=True):
            recent = np.concatenate([self._recent[i], size_s[a:b]])[-JITTER_WINDOW:]
            self._recent[i] = recent
            scale = scales[i]
            if recent.shape[0] < JITTER_MIN_FRAMES or not np.isfinite(scale):
                continue
            factor = max(1.0, float(np.median(recent)) / float(scale))
            self._early[i] = m.early_tol_s[i] * factor
            self._late[i] = m.late_tol_s[i] * factor

    def _track_drift(self, step: np.ndarray) -> None:
        # A grid acquired or lost starts its CUSUMs afresh; an id without frames keeps them.
        lost = np.isnan(self._phase)
        z = (common_mode_removed(step, self._sigma) - self._mean) / self._sigma
        ok = np.isfinite(z)
        z = np.clip(z[ok], -DRIFT_CLIP, DRIFT_CLIP)
        allow = self._allow[ok]
        cap = DRIFT_H + DRIFT_CLIP  # the alarm ends within a few blocks after the drift
        self._cusum_up[ok] = np.minimum(np.maximum(self._cusum_up[ok] + z - allow, 0.0), cap)
        self._cusum_down[ok] = np.minimum(np.maximum(self._cusum_down[ok] - z - allow, 0.0),
                                          cap)
        self._cusum_up[lost] = 0.0
        self._cusum_down[lost] = 0.0
        score = np.maximum(self._cusum_up, self._cusum_down)
        self._drift = np.where(score >= DRIFT_H, score, 0.0)

    def _judge(self, parts: list[tuple[np.ndarray, ...]]) -> GridAlerts:
        m = self.model
        out = AlertBuilder(RULE_PERIODICITY)
        if not parts:
            e = np.zeros(0, np.int64)
            return GridAlerts(e, e, e, out.build())
        ref, c, r, env, ns, ids, nov, drift, tol_e, tol_l = (
            np.concatenate([p[i] for p in parts]) for i in range(10))
        if len(parts) > 1:
            order = np.argsort(ref, kind='stable')
            ref, c, r, env, ns, ids, nov, drift, tol_e, tol_l = (
                x[order] for x in (ref, c, r, env, ns, ids, nov, drift, tol_e, tol_l))
        n = ref.shape[0]
        early = np.nonzero(r < -tol_e)[0]
        late = np.nonzero(r > tol_l)[0]
        out.add(early, -r[early], tol_e[early], SEVERITY_MEDIUM, 'early vs clock grid [s]')
        out.add(late, r[late], tol_l[late], SEVERITY_LOW, 'late vs clock grid [s]')
        drifting = np.nonzero(drift > 0)[0]
        out.add(drifting, drift[drifting], DRIFT_H, SEVERITY_MEDIUM,
                'clock drift vs trained grid [CUSUM sigma]')
        off = np.zeros(n, bool)
        off[early] = True
        off[late] = True
        # Two frames closer than a period less both tolerances cannot both sit on their own
        # slots: the one with more bytes outside their trained states is the extra, on a tie
        # the one farther from the grid (ids that did this in training are spared): an
        # injected frame can sit closer to the slot than the genuine one it shadows, its
        # payload rarely fits the id's states as well. The previous frame is one of these
        # or the id's last one judged before.
        prev = previous_same_key(c)
        carried = (prev < 0) & (self._last_ref[c] >= 0)
        pc = np.maximum(prev, 0)
        prev_r = np.where(carried, self._last_r[c], r[pc])
        prev_env = np.where(carried, self._last_env[c], env[pc])
        prev_nov = np.where(carried, self._last_novel[c], nov[pc])
        width = m.period_s[c] - tol_e - tol_l
        pair = ((prev >= 0) | carried) & m.one_per_slot[c] & ((env - prev_env) * 1e-9 < width)
        self_extra = pair & ((nov > prev_nov)
                             | ((nov == prev_nov) & (np.abs(r) >= np.abs(prev_r))))
        prev_extra = pair & ~self_extra
        extra = self_extra.copy()
        extra[pc[prev_extra & ~carried]] = True
        extra &= ~off
        # An id's frame judged in an earlier feed, alerted now (once, unless off the grid).
        back = np.unique(c[prev_extra & carried])
        back = back[~self._last_off[back] & ~self._last_extra[back]]
        b_ref, b_r = self._last_ref[back], self._last_r[back]
        b_ns, b_id = self._last_ns[back], self._last_id[back]
        last = last_index_per_key(c)
        lc = c[last]
        self._last_ref[lc] = ref[last]
        self._last_r[lc] = r[last]
        self._last_env[lc] = env[last]
        self._last_ns[lc] = ns[last]
        self._last_id[lc] = ids[last]
        self._last_off[lc] = off[last]
        self._last_extra[lc] = extra[last]
        self._last_novel[lc] = nov[last]
        rows = np.nonzero(extra)[0]
        out.add(np.concatenate([rows, n + np.arange(back.shape[0])]),
                np.abs(np.concatenate([r[rows], b_r])), 0.0, SEVERITY_MEDIUM,
                'second frame in one clock slot [s]')
        return GridAlerts(np.concatenate([ref, b_ref]), np.concatenate([ns, b_ns]),
                          np.concatenate([ids, b_id]), out.build())


def grid_tracker_alerts(tracker: GridTracker, feat: Features, first_row: int,
                        index_offset: int, finish: bool, novelty: np.ndarray | None = None
                        ) -> tuple[AlertColumns, list[GridAlerts]]:
    """Feed rows ``first_row:`` of ``feat`` (stream frame index = row - first_row +
    ``index_offset``) to ``tracker``: the unknown-id alerts of those rows (by row) and the
    grid alerts decided now (by reference); ``finish`` closes the last block; ``novelty``
    (per row of ``feat``, None: 0) counts each frame's bytes outside their trained states."""
    model = tracker.model
    out = AlertBuilder(RULE_PERIODICITY)
    code = codes(feat.key[first_row:], model.keys)
    unknown = np.nonzero(code < 0)[0]
    out.add(unknown + first_row, np.ones(unknown.shape[0]), 0.0, SEVERITY_HIGH, 'unknown id')
    sel = np.nonzero((code >= 0) & model.periodic[np.maximum(code, 0)])[0]
    rows = sel + first_row
    batch = feat.batch
    got = [tracker.feed(sel + index_offset, code[sel], feat.time_ns[rows], batch.time_ns[rows],
                        batch.arbitration_id[rows].astype(np.int64),
                        None if novelty is None else novelty[rows])]
    if finish:
        got.append(tracker.finish())
    return out.build(), got


def check(feat: Features, model: ClockOffsetModel, novelty: np.ndarray | None = None
          ) -> AlertColumns:
    """Unknown ids, and frames off their id's grid (one pass of a ``GridTracker``);
    ``novelty`` as in ``grid_tracker_alerts``."""
    unknown, grids = grid_tracker_alerts(GridTracker(model), feat, 0, 0, finish=True,
                                         novelty=novelty)
    out = AlertBuilder(RULE_PERIODICITY)
    out.add(unknown.frame_index, unknown.residual, unknown.threshold, SEVERITY_HIGH,
            'unknown id')
    for grid in grids:
        cols = grid.columns
        for code, detail in enumerate(cols.details):
            sel = np.nonzero(cols.detail_code == code)[0]
            out.add(grid.ref[cols.frame_index[sel]], cols.residual[sel], cols.threshold[sel],
                    int(cols.severity[sel[0]]), detail)
    return out.build()
