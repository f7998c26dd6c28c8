"""Kinematic rules frame by frame (the streaming path of ``kinematic.check_stateful``).

The engine coupling's inputs (``gear_tracker.engine_events``: the latest fresh values of the
coupling signals at each frame carrying one, the wheel acceleration over the skew window,
the decoupled states, each event's gear bands by ``gear_tracker.band_row``) are kept up to
date frame by frame; the events of a batch then go through ``gear_tracker.GearFilter`` (the
filter ``gear_tracker.track`` runs), so the gear-state semantics stay in one place. The
consistency groups and rate limits are judged on the latest values and the previous frame of
the same id, as ``wheel_consistency.group_residuals`` and ``kinematic.rate_residuals`` do.
"""

from __future__ import annotations

import math
from collections import deque

from simdat_ids.detection.alerts import RULE_KINEMATIC, SEVERITY_HIGH, SEVERITY_MEDIUM
from simdat_ids.detection.profile import DecoupledState, Profile
from simdat_ids.rules import gear_tracker, kinematic
from simdat_ids.rules.frame_view import FrameView, ScalarSignal
from simdat_ids.rules.gear_tracker import EventRow, GearFilter, TrackerState
from simdat_ids.rules.kinematic import KinematicModel
from simdat_ids.rules.periodicity_stream import AlertRow

NO_CAUSE_DETAIL = kinematic.NO_CAUSE_DETAIL
# The engine coupling's wheel acceleration looks back max(2 x sample_skew_s, this) [s]
# (gear_tracker.engine_events).
MIN_ACCEL_WINDOW_S = 0.02


class Latest:
    """The latest value of every signal (physical units) and its frame's envelope time [ns]."""

    def __init__(self) -> None:
        self.values: dict[str, tuple[int, float]] = {}

    def update(self, f: FrameView) -> None:
        """Note the signals frame ``f`` carries."""
        t = f.t
        for name, value in f.phys.items():
            self.values[name] = (t, value)


class KinematicStream:
    """Engine coupling, consistency groups and rate limits per frame; the gear tracker's state
    is carried in ``tracker``."""

    def __init__(self, model: KinematicModel, profile: Profile,
                 signals: dict[str, ScalarSignal], latest: Latest) -> None:
        self._latest = latest.values
        self._si = {name: sig.si_factor for name, sig in signals.items()}
        eng = profile.engine
        self._eng = eng if eng is not None and model.engine_tol_radps is not None else None
        tol = model.engine_tol_radps
        self._tol = tol if tol is not None else math.nan  # used only with the coupling on
        # Shift cause (shift_cause.inputs): per event the latest demand samples and whether
        # the check applies; only without a gear signal.
        self._cause_model = model.shift_cause
        self._cause = (eng.shift_cause if eng is not None and eng.gear is None
                       and self._eng is not None else None)
        self._filter = (GearFilter(self._eng, self._tol, TrackerState(), self._cause_model)
                        if self._eng is not None else None)
        self._ev: list[EventRow] = []
        # (speed, accel, lock-up may be released) of the last bands
        self._band_key: tuple[float, float, bool] | None = None
        self._band: tuple[list[float], list[float], int] = ([], [], 0)
        self._last_ns: list[int] | None = None  # the previous event's demand sample times
        self._rate_alerts: list[AlertRow] = []
        if self._eng is not None:
            eng = self._eng
            side = [eng.engine_speed, *(s for s in (eng.gear, eng.target_gear) if s)]
            self._engine_side = frozenset(side)
            self._wheel_side = frozenset(eng.wheel_speeds)
            # Gear number -> index in gear order (-1 for any other value).
            self._gear_index = {g: k for k, g in enumerate(sorted(eng.gear_ratios))}
            self._accel_on = eng.sample_skew_s > 0.0
            self._back_ns = int(round(max(2 * eng.sample_skew_s, MIN_ACCEL_WINDOW_S) * 1e9))
            self._wheel0 = eng.wheel_speeds[0]
            self._wheel0_si = self._si[self._wheel0]
            self._engine_si = self._si[eng.engine_speed]
            self._wheel_si = [(name, self._si[name]) for name in eng.wheel_speeds]
            self._n_wheels = len(eng.wheel_speeds)
            self._ratios = eng.overall_ratios
            self._any_decoupled = eng.clutch is not None or eng.neutral is not None
            # converter.release: the signals and values, their hold [ns], the last frame
            # holding one (gear_tracker._released, frame by frame).
            conv = eng.converter
            self._release = () if conv is None else conv.release
            self._release_hold_ns = 0 if conv is None else int(round(conv.release_hold_s * 1e9))
            self._released_ns: int | None = None
            self._w_hist: deque[tuple[int, float]] = deque()  # wheel-0 frames (t, SI value)
            self._w_accel: tuple[int, float] | None = None  # (t, |d v / dt|) at the last one
            self._rate_on = math.isfinite(eng.max_accel_radps2)
            spec = profile.signals[eng.engine_speed]
            self._eng_lsb = abs(spec.scale) * spec.si_factor
        self._groups = [(g, model.group_tol[g.name], f'{g.name} disagree [SI]')
                        for g in profile.consistency_groups if g.name in model.group_tol]
        self._group_signals = frozenset(s for g, _, _ in self._groups for s in g.signals)
        self._rates = [(name, rtol, f'{name} rate beyond limit [SI/s]')
                       for name, rtol in sorted(model.rate_tol.items())
                       if name in profile.signals]

    def frame(self, f: FrameView, out: list[AlertRow]) -> None:
        """Judge frame ``f`` (its signals already in ``latest``); the engine events are
        collected and tracked at ``end_batch``."""
        phys = f.phys
        if not phys:
            return
        if self._eng is not None:
            self._engine_frame(f)
        if self._group_signals and not self._group_signals.isdisjoint(phys):
            self._consistency(f, out)
        for name, rtol, detail in self._rates:
            self._rate(f, name, rtol, detail, out)

    def _age_ok(self, name: str, t: int, max_age_s: float) -> tuple[bool, float]:
        got = self._latest.get(name)
        if got is None:
            return False, 0.0
        return (t - got[0]) * 1e-9 <= max_age_s, got[1]

    def _engine_frame(self, f: FrameView) -> None:
        eng = self._eng
        assert eng is not None
        phys = f.phys
        t = f.t
        if self._accel_on and self._wheel0 in phys:
            self._wheel_accel(t, phys[self._wheel0] * self._wheel0_si)
        for name, values in self._release:  # before any event of this frame is judged
            if name in phys and phys[name] in values:
                self._released_ns = t
        engine = not self._engine_side.isdisjoint(phys)
        if not engine and self._wheel_side.isdisjoint(phys):
            return
        age = eng.max_age_s
        latest = self._latest
        got = latest.get(eng.engine_speed)
        fresh = got is not None and (t - got[0]) * 1e-9 <= age
        omega = (got[1] if got is not None else 0.0) * self._engine_si
        total = 0.0
        first = True
        for name, si in self._wheel_si:
            got = latest.get(name)
            if got is None:
                fresh, v = False, 0.0
            else:
                fresh = fresh and (t - got[0]) * 1e-9 <= age
                v = got[1]
            v *= si
            total = v if first else total + v
            first = False
        speed = total / self._n_wheels
        accel = 0.0
        w_accel = self._w_accel
        if w_accel is not None and (t - w_accel[0]) * 1e-9 <= age:
            accel = w_accel[1]
        accel = accel / eng.tyre_radius_m
        decoupled = self._any_decoupled and (self._decoupled(eng.clutch, t, age)
                                             or self._decoupled(eng.neutral, t, age))
        coupled = fresh and speed >= eng.min_speed_mps and not decoupled
        omega_wheel = speed / eng.tyre_radius_m
        released = (self._released_ns is not None
                    and t - self._released_ns <= self._release_hold_ns)
        key = (speed, accel, released)
        if key != self._band_key:  # events between wheel frames share their bands
            self._band_key = key
            self._band = gear_tracker.band_row(eng, omega_wheel, speed, self._tol, accel,
                                               self._ratios, released)
        lo, hi, feasible = self._band
        push_ns = push_v = None
        active = False
        if self._cause is not None:
            push_ns, push_v, active = self._cause_inputs(t)
        self._ev.append((f.row, t, gear_tracker.SIDE_ENGINE if engine
                         else gear_tracker.SIDE_WHEEL, omega, omega_wheel, coupled,
                         self._gear(eng.gear, t, age) if eng.gear is not None else -1,
                         self._gear(eng.target_gear, t, age)
                         if eng.target_gear is not None else -1,
                         gear_tracker.fit_bits(omega, lo, hi, feasible), lo, hi, push_ns,
                         push_v, active))
        if self._rate_on and eng.engine_speed in phys:
            self._engine_rate(f)

    def _cause_inputs(self, t: int
                      ) -> tuple[list[int] | None, list[float] | None, bool]:
        cause = self._cause
        assert cause is not None
        times, values, active = [], [], True
        for name in cause.demand:
            got = self._latest.get(name)
            if got is None:  # no sample yet: nothing to push, no check
                times.append(1 << 62)
                values.append(0.0)
                active = False
                continue
            times.append(got[0])
            values.append(got[1] * self._si[name])
            active = active and (t - got[0]) * 1e-9 <= cause.max_age_s
        mode = cause.auto_mode
        if active and mode is not None:
            ok, v = self._age_ok(mode.signal, t, mode.max_age_s)
            active = ok and v in mode.values
        # A batch's first event pushes its samples; later ones only when their times differ
        # from the previous event's (gear_tracker.track).
        new = self._last_ns is None or times != self._last_ns
        self._last_ns = times
        return (times, values, active) if new else (None, None, active)

    def _wheel_accel(self, t: int, v: float) -> None:
        hist = self._w_hist
        edge = t - self._back_ns
        while len(hist) > 1 and hist[1][0] <= edge:
            hist.popleft()
        # The latest wheel frame at or before the window edge, else the first one.
        t0, v0 = hist[0] if hist else (t, v)
        dt = (t - t0) * 1e-9
        self._w_accel = (t, abs(v - v0) / dt if dt > 0 else 0.0)
        hist.append((t, v))

    def _gear(self, name: str | None, t: int, age: float) -> int:
        if name is None:
            return -1
        got = self._latest.get(name)
        if got is None or (t - got[0]) * 1e-9 > age:
            return -1
        return self._gear_index.get(round(got[1]), -1)

    def _decoupled(self, state: DecoupledState | None, t: int, age: float) -> bool:
        if state is None:
            return False
        ok, v = self._age_ok(state.signal, t, max(age, state.max_age_s))
        return ok and v in state.values

    def _engine_rate(self, f: FrameView) -> None:
        eng = self._eng
        assert eng is not None
        prev = f.prev
        if prev is None or eng.engine_speed not in prev.phys:
            return
        si = self._si[eng.engine_speed]
        dt = (f.t - prev.t) * 1e-9
        dv = abs(f.phys[eng.engine_speed] * si - prev.phys[eng.engine_speed] * si)
        rate = max(dv - 2 * self._eng_lsb, 0.0) / dt if dt > 0 else 0.0
        if rate > eng.max_accel_radps2:
            self._rate_alerts.append((f.row, RULE_KINEMATIC,
                                      'engine speed rate beyond torque/inertia limit [rad/s^2]',
                                      rate, eng.max_accel_radps2, SEVERITY_HIGH))

    def _consistency(self, f: FrameView, out: list[AlertRow]) -> None:
        t, latest, si, keys = f.t, self._latest, self._si, f.phys.keys()
        for group, gtol, detail in self._groups:
            if keys.isdisjoint(group.signals):
                continue
            lo = hi = 0.0
            age = group.max_age_s
            for k, name in enumerate(group.signals):
                got = latest.get(name)  # fresh within the group's age (as _age_ok)
                if got is None or not (t - got[0]) * 1e-9 <= age:
                    break
                v = got[1] * si[name]
                if k == 0:
                    lo = hi = v
                else:
                    lo, hi = min(lo, v), max(hi, v)
            else:
                spread = hi - lo
                if spread > gtol:
                    out.append((f.row, RULE_KINEMATIC, detail, spread, gtol, SEVERITY_HIGH))

    def _rate(self, f: FrameView, name: str, rtol: float, detail: str,
              out: list[AlertRow]) -> None:
        value = f.phys.get(name)
        prev = f.prev
        if value is None or prev is None:
            return
        before = prev.phys.get(name)
        if before is None:
            return
        si = self._si[name]
        dv = abs(value * si - before * si)
        dt = (f.t - prev.t) * 1e-9
        rate = dv / dt if dt > 0 else (math.inf if dv > 0 else 0.0)
        if rate > rtol:
            out.append((f.row, RULE_KINEMATIC, detail, rate, rtol, SEVERITY_HIGH))

    @property
    def tracker(self) -> TrackerState:
        """The gear tracker's state as carried between feeds."""
        return self._filter.state() if self._filter is not None else TrackerState()

    def begin_batch(self) -> None:
        """Start a batch: no events collected yet."""
        self._ev = []
        self._rate_alerts = []
        self._last_ns = None

    def end_batch(self, out: list[AlertRow]) -> None:
        """Track the batch's engine events (carrying the filter's state) and add the alerts."""
        out.extend(self._rate_alerts)
        if self._filter is None or not self._ev:
            return
        tol = self._tol
        with_cause = self._cause is not None and self._cause_model is not None
        rows, res, medium, uncaused = self._filter.run(self._ev, with_cause)
        for row, r, med, no_cause in zip(rows, res, medium, uncaused, strict=True):
            if no_cause:
                out.append((row, RULE_KINEMATIC, NO_CAUSE_DETAIL, r, tol, SEVERITY_HIGH))
            elif med:
                out.append((row, RULE_KINEMATIC,
                            'engine speed fits another gear than reported [rad/s]', r, tol,
                            SEVERITY_MEDIUM))
            else:
                out.append((row, RULE_KINEMATIC,
                            'engine speed vs wheel speed, no gear state fits [rad/s]', r,
                            tol, SEVERITY_HIGH))
