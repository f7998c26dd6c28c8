"""Engine coupling as a gear state over time (paper eq. 4 made sequential).

Choosing the best-fitting gear on every frame lets a masquerade through: 6500 rpm fits first
gear at 60 km/h, so a spoof that jumps there from fifth "fits". Here the gear is a state:

- **Hypotheses.** A set G of gears the car may be in, propagated frame to frame. A frame is
  consistent when its engine speed lies in the band of a gear of N(G), the gears within
  ``max_gear_step`` of G (gears move by one or two steps). G narrows within itself at once,
  but moves to another gear only after the engine stayed on that gear's line for
  ``min_gear_dwell_s`` (a ramp passing through lines does not move it).
  With a gear signal, only the reported gear counts (and, with a target-gear signal, a shift
  is only possible while actual and target differ).
- **Bands.** Gear g's band is its line omega_wheel x i_g x i_final +- eps, within idle ..
  redline (a line above redline is infeasible). Below idle the engine idles on a slipping
  clutch or converter. An automatic below its lock-up speed has a converter slip band up to
  max(line / min_speed_ratio, stall speed); so does one whose lock-up may be released
  (within ``release_hold_s`` of a braking or closed-throttle frame: Toyota's TCM opens it
  then), and its engine may then also run below the line, down to idle (the wheels drive it
  through the open converter).
- **Shifts take time.** Between the lines of G and N(G) the engine may be for at most
  ``shift_time_s`` (the inertia phase of a shift); longer is a violation. With a target-gear
  signal, only while a shift is announced (target != actual) or for ``settle_s`` after the
  reported gears changed (driveline shuffle), and not otherwise.
- **Rate limit.** Between consecutive engine-speed frames |d omega / dt| is bounded by peak
  torque / inertia, coupled or not.
- **A downshift needs a cause** (shift_cause.py, profiles with ``shift_cause`` and no gear
  signal): the engine above its tracked gear's band by more than the steady noise, with no
  pedal rise and the engine not low in its gear, is no shift: flagged at once.
- **Decoupled states** (clutch pressed, neutral/park, below ``min_speed_mps``, stale data)
  raise no coupling alert and reset G to "unknown".
- **Hold.** A violating frame does not move G: the attacker's gear is never adopted, so a
  spoof is flagged on every frame until the values fit the tracked state again.
- **Blame.** The side whose frame first broke the coupling (engine/gear frames or wheel
  frames) is the suspect; only its frames are alerted until the coupling holds again.

The filter is sequential; its state (``TrackerState``) is carried between the streaming
detector's feeds, so lockstep and offline runs give the same alerts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from simdat_ids.detection.profile import DecoupledState, EngineCoupling, Profile
from simdat_ids.detection.signals import decode
from simdat_ids.rules import shift_cause
from simdat_ids.rules.features import Features, as_of
from simdat_ids.rules.shift_cause import CauseInputs, Demand, PedalQueues, ShiftCauseModel
from simdat_ids.rules.signal_values import si_values

SIDE_ENGINE = 1
SIDE_WHEEL = 2
UNKNOWN = 0  # gear bitmask meaning "any gear"


@dataclass(frozen=True)
class TrackerState:
    """Between feeds: gear hypotheses (bitmask over gear index, 0 = unknown), the start of the
    running transit between gear lines [ns] (-1 = none) and the suspected side (0 = none)."""

    gears: int = UNKNOWN
    transit_start_ns: int = -1
    suspect: int = 0
    gear_key: int = -1  # last reported (actual, target) gear pair, -1 = none yet
    gear_changed_ns: int = -(1 << 62)  # when that pair last changed [ns]
    candidate: int = 0  # gears whose line the engine sits on, not yet adopted (bitmask)
    candidate_since_ns: int = 0
    pedal: tuple[PedalQueues, ...] = ()  # the shift cause's rise queues, per demand signal


@dataclass(frozen=True, eq=False)
class EngineEvents:
    """Every frame that carries a coupling signal, with the latest values there."""

    rows: np.ndarray
    time_ns: np.ndarray
    side: np.ndarray  # SIDE_ENGINE or SIDE_WHEEL
    omega_eng: np.ndarray  # [rad/s]
    omega_wheel: np.ndarray  # [rad/s]
    speed_mps: np.ndarray
    wheel_accel_radps2: np.ndarray  # |d omega_wheel / dt| from consecutive wheel frames
    coupled: np.ndarray  # bool: fresh, moving, not decoupled
    reported: np.ndarray  # gear index of the reported gear, -1 = none / invalid
    target: np.ndarray  # gear index of the target gear, -1 = none / invalid
    cause: CauseInputs | None = None  # pedal and selector, with a shift_cause profile
    released: np.ndarray | None = None  # bool: lock-up may be released (converter.release)


@dataclass(frozen=True, eq=False)
class EngineVerdicts:
    """Violations found by the tracker: rows, residual [rad/s], severity code, detail code."""

    rows: np.ndarray
    residual: np.ndarray
    medium: np.ndarray  # bool: the reported gear is the suspect (another gear fits)
    rate: np.ndarray  # bool: rate-limit violation (residual in rad/s^2)
    uncaused: np.ndarray | None = None  # bool: left its gear's line upwards with no cause


def _gear_index(eng: EngineCoupling, values: np.ndarray) -> np.ndarray:
    gears = np.array(sorted(eng.gear_ratios), np.int64)
    g = np.rint(values).astype(np.int64)
    pos = np.minimum(np.searchsorted(gears, g), gears.shape[0] - 1)
    return np.where(gears[pos] == g, pos, -1)


def _decoupled(feat: Features, profile: Profile, state: DecoupledState | None,
               events: np.ndarray, age_s: float) -> np.ndarray:
    if state is None:
        return np.zeros(events.shape[0], bool)
    rows, v = decode(feat.batch, profile.signals[state.signal])
    if rows.shape[0] == 0:
        return np.zeros(events.shape[0], bool)
    j, ok = as_of(rows, events, feat.time_ns, max(age_s, state.max_age_s))
    return ok & np.isin(v[j], np.array(state.values))


def engine_events(feat: Features, profile: Profile, eng: EngineCoupling) -> EngineEvents:
    """Vectorised preparation of the tracker's inputs."""
    spec = profile.signals
    target_signal = eng.target_gear
    engine_side = [decode(feat.batch, spec[eng.engine_speed])[0]]
    if eng.gear is not None:
        engine_side.append(decode(feat.batch, spec[eng.gear])[0])
    if target_signal is not None:
        engine_side.append(decode(feat.batch, spec[target_signal])[0])
    eng_rows = np.unique(np.concatenate(engine_side))
    wheel_rows = np.unique(np.concatenate(
        [decode(feat.batch, spec[w])[0] for w in eng.wheel_speeds]))
    rows = np.union1d(eng_rows, wheel_rows)
    side = np.where(np.isin(rows, eng_rows), SIDE_ENGINE, SIDE_WHEEL)
    fresh = np.ones(rows.shape[0], bool)

    def latest(name: str) -> np.ndarray:
        r, v = si_values(feat, profile, name)
        j, ok = as_of(r, rows, feat.time_ns, eng.max_age_s)
        fresh[:] &= ok
        return v[j] if v.shape[0] else np.zeros(rows.shape[0])

    omega_eng = latest(eng.engine_speed)
    speed = np.mean([latest(w) for w in eng.wheel_speeds], axis=0) if rows.shape[0] else (
        np.zeros(0))

    def gear_of(name: str | None) -> np.ndarray:
        if name is None:
            return np.full(rows.shape[0], -1, np.int64)
        r, v = decode(feat.batch, spec[name])
        if r.shape[0] == 0:
            return np.full(rows.shape[0], -1, np.int64)
        j, ok = as_of(r, rows, feat.time_ns, eng.max_age_s)
        return np.where(ok, _gear_index(eng, v[j]), -1)

    # |d omega_wheel / dt| over the last 2 x sample_skew_s (at least 20 ms) of the first wheel
    # signal, as of each event: the engine and wheel samples may be sample_skew_s apart.
    w_rows, w_v = si_values(feat, profile, eng.wheel_speeds[0])
    accel = np.zeros(rows.shape[0])
    if w_rows.shape[0] > 1 and eng.sample_skew_s > 0.0:
        w_t = feat.time_ns[w_rows]
        back_ns = int(round(max(2 * eng.sample_skew_s, 0.02) * 1e9))
        j0 = np.maximum(np.searchsorted(w_t, w_t - back_ns, side='right') - 1, 0)
        dt = (w_t - w_t[j0]) * 1e-9
        with np.errstate(divide='ignore', invalid='ignore'):
            a = np.where(dt > 0, np.abs(w_v - w_v[j0]) / np.where(dt > 0, dt, 1.0), 0.0)
        j, ok = as_of(w_rows, rows, feat.time_ns, eng.max_age_s)
        accel = np.where(ok, a[j], 0.0) / eng.tyre_radius_m
    decoupled = (_decoupled(feat, profile, eng.clutch, rows, eng.max_age_s)
                 | _decoupled(feat, profile, eng.neutral, rows, eng.max_age_s))
    coupled = fresh & (speed >= eng.min_speed_mps) & ~decoupled
    return EngineEvents(rows, feat.time_ns[rows], side, omega_eng, speed / eng.tyre_radius_m,
                        speed, accel, coupled, gear_of(eng.gear), gear_of(target_signal),
                        shift_cause.inputs(feat, profile, eng, rows),
                        _released(feat, profile, eng, rows))


def _released(feat: Features, profile: Profile, eng: EngineCoupling, events: np.ndarray
              ) -> np.ndarray | None:
    """Per event: a frame of a release signal holding a releasing value came within the
    converter's ``release_hold_s`` before it (the event's own frame included)."""
    conv = eng.converter
    if conv is None or not conv.release:
        return None
    parts = []
    for name, values in conv.release:
        rows, v = decode(feat.batch, profile.signals[name])
        parts.append(rows[np.isin(v, np.array(values))])
    hits = np.unique(np.concatenate(parts))
    if hits.shape[0] == 0:
        return np.zeros(events.shape[0], bool)
    j = np.searchsorted(hits, events, side='right') - 1
    hold_ns = int(round(conv.release_hold_s * 1e9))
    t = feat.time_ns
    return (j >= 0) & (t[events] - t[hits[np.maximum(j, 0)]] <= hold_ns)


def bands(eng: EngineCoupling, omega_wheel: np.ndarray, speed_mps: np.ndarray, tol: float,
          wheel_accel_radps2: np.ndarray | None = None, released: np.ndarray | None = None
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(E, n) lower and upper engine-speed bounds per gear [rad/s] and feasibility.

    The band is widened by how far the gear's line moves in ``sample_skew_s`` at the
    current wheel acceleration (the engine and wheel samples compared are not simultaneous).
    ``released`` (per event, optional): lock-up may be open (module doc).
    """
    ratios = np.array(eng.overall_ratios)
    line = omega_wheel[:, None] * ratios[None, :]
    slack = 0.0
    if wheel_accel_radps2 is not None and eng.sample_skew_s > 0.0:
        slack = wheel_accel_radps2[:, None] * ratios[None, :] * eng.sample_skew_s
    rel = eng.relative_tolerance
    lo = line * (1.0 - rel) - tol - slack
    hi = line * (1.0 + rel) + tol + slack
    idle = eng.idle_speed_radps
    below_idle = line < idle
    hi = np.where(below_idle, idle + tol, hi)  # the clutch/converter slips, the engine idles
    conv = eng.converter
    if conv is not None:
        slipping = (speed_mps < conv.lockup_min_speed_mps)[:, None]
        if released is not None:
            lo = np.where(released[:, None], np.minimum(lo, idle - tol), lo)
            slipping = slipping | released[:, None]
        slip_hi = np.maximum(line / conv.min_speed_ratio, conv.stall_speed_radps) + tol
        hi = np.where(slipping, np.maximum(hi, slip_hi), hi)
    feasible = line <= eng.max_speed_radps + tol
    return lo, np.minimum(hi, eng.max_speed_radps + tol), feasible


def _spread(mask: int, step: int, full: int) -> int:
    out = mask
    for _ in range(step):
        out |= (out << 1) | (out >> 1)
    return out & full


def band_row(eng: EngineCoupling, omega_wheel: float, speed_mps: float, tol: float,
             wheel_accel_radps2: float, ratios: tuple[float, ...] | None = None,
             released: bool = False) -> tuple[list[float], list[float], int]:
    """One event's row of ``bands`` in plain floats (the same operations, so the same
    floats): lower and upper bounds per gear [rad/s] and feasibility as a gear bitmask.
    ``ratios``: ``eng.overall_ratios``, if the caller keeps them."""
    skew = eng.sample_skew_s
    rel = eng.relative_tolerance
    down, up = 1.0 - rel, 1.0 + rel
    idle = eng.idle_speed_radps
    idle_hi = idle + tol
    cap = eng.max_speed_radps + tol
    conv = eng.converter
    released = released and conv is not None
    slipping = conv is not None and (speed_mps < conv.lockup_min_speed_mps or released)
    idle_lo = idle - tol
    lo: list[float] = []
    hi: list[float] = []
    feasible = 0
    bit = 1
    for ratio in (eng.overall_ratios if ratios is None else ratios):
        line = omega_wheel * ratio
        slack = wheel_accel_radps2 * ratio * skew if skew > 0.0 else 0.0
        low = line * down - tol - slack
        lo.append(min(low, idle_lo) if released else low)
        h = idle_hi if line < idle else line * up + tol + slack
        if slipping:
            assert conv is not None
            h = max(h, max(line / conv.min_speed_ratio, conv.stall_speed_radps) + tol)
        if line <= cap:
            feasible |= bit
        hi.append(min(h, cap))
        bit <<= 1
    return lo, hi, feasible


def fit_bits(w: float, lo: list[float], hi: list[float], feasible: int) -> int:
    """The gears (bitmask) whose band holds engine speed ``w`` [rad/s]."""
    bits = 0
    bit = 1
    for low, high in zip(lo, hi, strict=True):
        if low <= w <= high:
            bits |= bit
        bit <<= 1
    return bits & feasible


EventRow = tuple[int, int, int, float, float, bool, int, int, int, list[float], list[float],
                 'list[int] | None', 'list[float] | None', bool]
"""One engine event as the filter reads it (``EngineEvents`` plus its bands, as ``bands`` /
``band_row`` give them): row, time [ns], side, engine and wheel speed [rad/s], coupled,
reported and target gear index, the gears whose band holds the engine speed (bitmask), the
bands' lower and upper bounds per gear [rad/s]; with a shift cause, the latest demand samples
it pushes (times [ns] and SI values; None: the same sample times as the previous event's)
and whether the check applies."""


class GearFilter:
    """The gear state filter, carried between calls (the sequential heart of ``track``)."""

    def __init__(self, eng: EngineCoupling, tol: float, state: TrackerState,
                 cause: ShiftCauseModel | None = None) -> None:
        self.eng, self.tol, self.cause = eng, tol, cause
        self.gears, self.transit, self.suspect = state.gears, state.transit_start_ns, (
            state.suspect)
        self.gear_key, self.changed = state.gear_key, state.gear_changed_ns
        self.cand, self.cand_since = state.candidate, state.candidate_since_ns
        sc = eng.shift_cause
        self.demand = Demand(sc.window_s if sc is not None else 1.0, state.pedal,
                             len(sc.demand) if sc is not None else 0)

    def state(self) -> TrackerState:
        """The carried state."""
        return TrackerState(self.gears, self.transit, self.suspect, self.gear_key,
                            self.changed, self.cand, self.cand_since, self.demand.state())

    def run(self, events: list[EventRow], with_cause: bool,
            collect: list[tuple[bool, float, list[float]]] | None = None
            ) -> tuple[list[int], list[float], list[bool], list[bool]]:
        """Filter the events in order: the violations' rows, residuals [rad/s], whether
        another gear than the reported one fits (medium) and whether no cause explains the
        frame. ``with_cause``: judge the shift cause (the events carry its inputs)."""
        eng, tol, cause = self.eng, self.tol, self.cause
        n = len(eng.gear_ratios)
        full = (1 << n) - 1
        has_gear = eng.gear is not None
        shift_ns = int(round(eng.shift_time_s * 1e9))
        step = eng.max_gear_step
        dwell_ns = int(round(eng.min_gear_dwell_s * 1e9))
        settle_ns = int(round(eng.settle_s * 1e9))
        gears, transit, suspect = self.gears, self.transit, self.suspect
        gear_key, changed = self.gear_key, self.changed
        cand, cand_since = self.cand, self.cand_since
        demand = self.demand
        out_rows: list[int] = []
        out_res: list[float] = []
        out_medium: list[bool] = []
        out_uncaused: list[bool] = []
        if with_cause:
            assert cause is not None
            # The lowest line of the tracked gears is the highest gear's (ratios fall).
            ratios = eng.overall_ratios
            coast_max = cause.coast_max_radps
            extra = max(cause.noise_radps - tol, 0.0)
            min_strength = cause.min_strength
        for (row, t, side, w, ow, coupled, rep, tgt, fits, lo_k, hi_k, push_ns, push_v,
             active) in events:
            if with_cause and push_ns is not None:
                assert push_v is not None
                demand.push(push_ns, push_v, t)
            key = rep * 64 + tgt if has_gear else -1
            if key != gear_key:
                gear_key, changed = key, t
            if not coupled:
                gears, transit, suspect, cand = UNKNOWN, -1, 0, 0
                continue
            if has_gear:
                allowed = (1 << rep) if rep >= 0 else 0
            else:
                allowed = full
            near = full if gears == UNKNOWN else _spread(gears, step, full)
            ok_bits = fits & allowed & near
            uncaused = False
            if with_cause and gears != UNKNOWN and active:
                low = (gears & -gears).bit_length() - 1  # lowest tracked gear: highest line
                above = w > hi_k[low] + extra
                line = ow * ratios[gears.bit_length() - 1]
                if collect is not None:
                    collect.append((above, line, demand.at(t)))
                elif above and line > coast_max:
                    uncaused = cause.strength(demand.at(t)) < min_strength  # type: ignore
            if uncaused:
                ok_bits = 0
            if ok_bits:
                stay = ok_bits if has_gear or gears == UNKNOWN else ok_bits & gears
                if stay:
                    gears, transit, suspect, cand = stay, -1, 0, 0
                    continue
                # On the line of a reachable gear that is not the tracked one: it fits (no
                # alert), but becomes the tracked gear only after staying there
                # min_gear_dwell_s; passing through lines during a ramp or a shift does not
                # move the state.
                if transit < 0:
                    transit = t
                if cand & ok_bits:
                    cand &= ok_bits
                else:
                    cand, cand_since = ok_bits, t
                if t - cand_since >= dwell_ns:
                    gears, transit, suspect, cand = cand, -1, 0, 0
                continue
            limit = -1 if uncaused else shift_ns
            if has_gear and tgt >= 0 and rep >= 0:
                # A target-gear signal announces shifts: between lines only while one runs or
                # settles (driveline shuffle) after the reported gears changed.
                announced = tgt != rep or t - changed <= settle_ns
                limit = (1 << 62) if announced else -1
            if limit >= 0:
                band_lo = min(lo_k[g] for g in range(n) if near >> g & 1)
                band_hi = max(hi_k[g] for g in range(n) if near >> g & 1)
                if band_lo <= w <= band_hi and (transit < 0 or t - transit <= limit):
                    if transit < 0:
                        transit = t
                    continue
            # Violation: keep the hypotheses; blame the side whose frame broke the coupling.
            if suspect == 0:
                suspect = side
            if side != suspect:
                continue
            dist = min((max(lo_k[g] - w, w - hi_k[g], 0.0) + tol
                        for g in range(n) if near >> g & 1), default=math.inf)
            out_rows.append(row)
            out_res.append(dist)
            out_medium.append(bool(has_gear and fits & near))
            out_uncaused.append(uncaused)
        self.gears, self.transit, self.suspect = gears, transit, suspect
        self.gear_key, self.changed = gear_key, changed
        self.cand, self.cand_since = cand, cand_since
        return out_rows, out_res, out_medium, out_uncaused


def track(events: EngineEvents, eng: EngineCoupling, tol: float, state: TrackerState,
          first: int = 0, cause: ShiftCauseModel | None = None,
          collect: list[tuple[bool, float, list[float]]] | None = None
          ) -> tuple[EngineVerdicts, TrackerState]:
    """Run the filter over events[first:]; return the violations and the end state.

    ``cause``: the fitted shift cause (None: no check). ``collect``: training mode, the
    check is off and every coupled frame with a tracked gear where it would apply is
    appended as (above its gear's band by more than ``cause.noise_radps``, lowest line of
    the tracked gears [rad/s], each demand signal's rise)."""
    n = len(eng.gear_ratios)
    idx = np.arange(first, events.rows.shape[0])
    lo, hi, feasible = bands(eng, events.omega_wheel[idx], events.speed_mps[idx], tol,
                             events.wheel_accel_radps2[idx],
                             None if events.released is None else events.released[idx])
    w = events.omega_eng[idx]
    inside = (w[:, None] >= lo) & (w[:, None] <= hi) & feasible
    weights = (1 << np.arange(n)).astype(np.int64)
    fits = (inside * weights[None, :]).sum(axis=1).tolist() if n else [0] * idx.shape[0]
    cin = events.cause if cause is not None else None
    m = idx.shape[0]
    push_ns: list[list[int] | None] = [None] * m
    push_v: list[list[float] | None] = [None] * m
    active: list[bool] = [False] * m
    if cin is not None:
        p_ns = cin.sample_ns[first:]
        # Events whose latest samples differ from the previous event's (the rest push none).
        new = np.ones(p_ns.shape[0], bool)
        new[1:] = (p_ns[1:] != p_ns[:-1]).any(axis=1)
        for k, ns, v in zip(np.flatnonzero(new).tolist(), p_ns[new].tolist(),
                            cin.value[first:][new].tolist(), strict=True):
            push_ns[k], push_v[k] = ns, v
        active = cin.active[first:].tolist()
    ev: list[EventRow] = list(zip(
        events.rows[idx].tolist(), events.time_ns[idx].tolist(), events.side[idx].tolist(),
        w.tolist(), events.omega_wheel[idx].tolist(), events.coupled[idx].tolist(),
        events.reported[idx].tolist(), events.target[idx].tolist(), fits, lo.tolist(),
        hi.tolist(), push_ns, push_v, active, strict=True))
    gf = GearFilter(eng, tol, state, cause)
    out_rows, out_res, out_medium, out_uncaused = gf.run(ev, cin is not None, collect)
    verdicts = EngineVerdicts(np.array(out_rows, np.int64), np.array(out_res, float),
                              np.array(out_medium, bool), np.zeros(len(out_rows), bool),
                              np.array(out_uncaused, bool))
    return verdicts, gf.state()


def rate_violations(feat: Features, profile: Profile, eng: EngineCoupling
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Engine-speed frames whose change from the previous one exceeds the torque/inertia
    limit: rows and |d omega / dt| [rad/s^2]."""
    if not math.isfinite(eng.max_accel_radps2):
        return np.zeros(0, np.int64), np.zeros(0)
    rows, v = si_values(feat, profile, eng.engine_speed)
    prev = feat.prev[rows]
    pos = np.searchsorted(rows, prev)
    pos_c = np.minimum(pos, max(rows.shape[0] - 1, 0))
    has = (prev >= 0) & (rows[pos_c] == prev) if rows.shape[0] else np.zeros(0, bool)
    dt = (feat.time_ns[rows] - feat.time_ns[np.maximum(prev, 0)]) * 1e-9
    dv = np.abs(v - v[pos_c]) if rows.shape[0] else np.zeros(0)
    # One LSB of quantisation on each side is not acceleration.
    lsb = abs(profile.signals[eng.engine_speed].scale) * profile.signals[
        eng.engine_speed].si_factor
    with np.errstate(divide='ignore', invalid='ignore'):
        rate = np.where(dt > 0, np.maximum(dv - 2 * lsb, 0.0) / np.where(dt > 0, dt, 1.0),
                        0.0)
    hit = has & (rate > eng.max_accel_radps2)
    return rows[hit], rate[hit]


def steady_residuals(events: EngineEvents, eng: EngineCoupling) -> np.ndarray:
    """Training residuals of the coupling away from shifts [rad/s].

    With a gear signal: distance to the reported gear's line, on coupled frames with no
    change of the reported (or target) gear within ``shift_time_s``. Without: distance to
    the nearest gear line, where that nearest gear is the same ``shift_time_s`` before and
    after (frames mid-shift are the transit's business, not the tolerance's).
    """
    if events.rows.shape[0] == 0:
        return np.zeros(0)
    lo, hi, feasible = bands(eng, events.omega_wheel, events.speed_mps, 0.0,
                             events.wheel_accel_radps2, events.released)
    w = events.omega_eng[:, None]
    dist = np.where(feasible, np.maximum(np.maximum(lo - w, w - hi), 0.0), np.inf)
    t = events.time_ns
    shift_ns = int(round(eng.shift_time_s * 1e9))
    if eng.gear is not None:
        gear = events.reported
        key = gear * 64 + np.maximum(events.target, 0)
        res = np.where(gear >= 0, dist[np.arange(gear.shape[0]), np.maximum(gear, 0)],
                       np.inf)
    else:
        key = np.argmin(dist, axis=1)
        res = dist.min(axis=1)
    ok = events.coupled & np.isfinite(res)
    # Same gear key at t - shift and t + shift as at t (searchsorted on time).
    before = np.searchsorted(t, t - shift_ns, side='left')
    after = np.minimum(np.searchsorted(t, t + shift_ns, side='right') - 1, t.shape[0] - 1)
    change = np.concatenate([[0], np.cumsum(key[1:] != key[:-1])])
    stable = change[before] == change[after]
    return res[ok & stable]
