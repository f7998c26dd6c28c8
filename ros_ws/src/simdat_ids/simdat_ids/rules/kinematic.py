"""Kinematic consistency: cross-signal physics a protocol-correct spoof still breaks.

- Engine coupling (paper eq. 4, with the final drive made explicit):
  |omega_eng - omega_wheel * i_gear * i_final| <= eps with the gear tracked as a state over
  time (gear_tracker.py: hypotheses propagated frame to frame, shift time, gear steps, rate
  limit, idle..redline bands, converter slip, clutch/neutral). eps is fitted on the training
  frames away from shifts; when the reported gear fails but another gear fits, the gear
  signal is the suspect (MEDIUM). Without a gear signal a downshift needs a cause, pedal
  rise or a low engine speed (shift_cause.py), fitted on the same training frames.
- Consistency groups (wheel_consistency.py): signals measuring the same speed must agree.
- Rate limits: |d signal / dt| between consecutive frames within the actuation limits (e.g.
  brake line pressure gradient [Pa/s]).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from simdat_ids.detection.alerts import (
    RULE_KINEMATIC,
    SEVERITY_HIGH,
    SEVERITY_MEDIUM,
    AlertBuilder,
    AlertColumns,
)
from simdat_ids.detection.profile import Profile
from simdat_ids.rules import gear_tracker, shift_cause, wheel_consistency
from simdat_ids.rules.features import Features, tolerance
from simdat_ids.rules.gear_tracker import TrackerState
from simdat_ids.rules.shift_cause import ShiftCauseModel
from simdat_ids.rules.signal_values import lsb_si as _lsb
from simdat_ids.rules.signal_values import si_values as _si

NO_CAUSE_DETAIL = 'engine speed left its gear upwards with no pedal rise: no downshift [rad/s]'


@dataclass(frozen=True)
class KinematicModel:
    """Fitted tolerances of the kinematic rules."""

    engine_tol_radps: float | None  # None = engine rule disabled or never calibrated
    group_tol: dict[str, float]  # consistency group name -> spread tolerance [SI]
    rate_tol: dict[str, float]  # signal name -> |rate| tolerance [SI / s]
    shift_cause: ShiftCauseModel | None = None  # profiles with shift_cause, no gear signal


@dataclass(frozen=True, eq=False)
class _Residuals:
    rows: np.ndarray
    values: np.ndarray


def rate_residuals(feat: Features, profile: Profile, name: str) -> _Residuals:
    """|d value / dt| of signal ``name`` between consecutive frames of its id [SI / s]."""
    rows, v = _si(feat, profile, name)
    prev = feat.prev[rows]
    has = prev >= 0
    # The previous frame of the same id carries the previous value of the signal.
    pos = np.minimum(np.searchsorted(rows, prev), max(rows.shape[0] - 1, 0))
    has &= rows[pos] == prev if rows.shape[0] else has
    pos = pos[has]
    dv = np.abs(v[has] - v[pos])
    dt = (feat.time_ns[rows[has]] - feat.time_ns[prev[has]]) * 1e-9
    with np.errstate(divide='ignore', invalid='ignore'):
        rate = np.where(dt > 0, dv / np.where(dt > 0, dt, 1.0), np.where(dv > 0, np.inf, 0.0))
    return _Residuals(rows[has], rate)


def calibrate(feat: Features, profile: Profile) -> KinematicModel:
    """Fit the kinematic tolerances on benign training frames."""
    q, s = profile.quantile, profile.tolerance_scale
    engine_tol = None
    cause = None
    eng = profile.engine
    if eng is not None:
        events = gear_tracker.engine_events(feat, profile, eng)
        if events.rows.shape[0]:
            # Quantisation: one engine-speed LSB plus one wheel-speed LSB through the highest
            # overall ratio, or the profile's physical floor if larger.
            quant = (_lsb(profile, eng.engine_speed) + max(eng.overall_ratios)
                     * max(_lsb(profile, w) for w in eng.wheel_speeds) / eng.tyre_radius_m)
            floor = max(quant, eng.min_tolerance_radps)
            steady = gear_tracker.steady_residuals(events, eng)
            engine_tol = tolerance(steady, q, s, floor)
            if events.cause is not None:
                cause = _fit_cause(events, profile, steady, engine_tol)
    groups = wheel_consistency.calibrate(feat, profile)
    rates = {}
    for limit in profile.rate_limits:
        if limit.max_rate_per_s is not None:
            rates[limit.signal] = limit.max_rate_per_s
            continue
        res = rate_residuals(feat, profile, limit.signal)
        if res.rows.shape[0]:
            rates[limit.signal] = tolerance(res.values, q, s, _lsb(profile, limit.signal))
    return KinematicModel(engine_tol, groups, rates, cause)


def _fit_cause(events: gear_tracker.EngineEvents, profile: Profile, steady: np.ndarray,
               tol: float) -> ShiftCauseModel:
    """The shift cause's thresholds from the training frames above their gear's band."""
    eng = profile.engine
    assert eng is not None
    assert eng.shift_cause is not None
    noise = shift_cause.noise_radps(steady)
    frames: list[tuple[bool, float, list[float]]] = []
    ones = tuple(1.0 for _ in eng.shift_cause.demand)
    gear_tracker.track(events, eng, tol, TrackerState(), 0,
                       ShiftCauseModel(ones, -math.inf, -math.inf, noise), frames)
    return shift_cause.fit(profile, eng, frames, steady)


def check(feat: Features, model: KinematicModel, profile: Profile) -> AlertColumns:
    """Every kinematic alert of one batch, the gear tracker starting from "unknown"."""
    return check_stateful(feat, model, profile, TrackerState(), 0)[0]


def check_stateful(feat: Features, model: KinematicModel, profile: Profile,
                   state: TrackerState, first_row: int) -> tuple[AlertColumns, TrackerState]:
    """Kinematic alerts; the gear tracker resumes from ``state`` at row ``first_row`` (rows
    before it are context already tracked) and its end state is returned."""
    out = AlertBuilder(RULE_KINEMATIC)
    eng = profile.engine
    if eng is not None and model.engine_tol_radps is not None:
        tol = model.engine_tol_radps
        events = gear_tracker.engine_events(feat, profile, eng)
        first = int(np.searchsorted(events.rows, first_row))
        verdicts, state = gear_tracker.track(events, eng, tol, state, first,
                                             model.shift_cause)
        uncaused = (verdicts.uncaused if verdicts.uncaused is not None
                    else np.zeros(verdicts.rows.shape[0], bool))
        high = ~verdicts.medium & ~uncaused
        out.add(verdicts.rows[high], verdicts.residual[high], tol, SEVERITY_HIGH,
                'engine speed vs wheel speed, no gear state fits [rad/s]')
        out.add(verdicts.rows[uncaused], verdicts.residual[uncaused], tol, SEVERITY_HIGH,
                NO_CAUSE_DETAIL)
        medium = verdicts.medium & ~uncaused
        out.add(verdicts.rows[medium], verdicts.residual[medium], tol, SEVERITY_MEDIUM,
                'engine speed fits another gear than reported [rad/s]')
        rows, rate = gear_tracker.rate_violations(feat, profile, eng)
        out.add(rows, rate, eng.max_accel_radps2, SEVERITY_HIGH,
                'engine speed rate beyond torque/inertia limit [rad/s^2]')
    wheel_consistency.check(feat, model.group_tol, profile, out)
    for name, rtol in sorted(model.rate_tol.items()):
        if name not in profile.signals:
            continue
        res = rate_residuals(feat, profile, name)
        hit = res.values > rtol
        out.add(res.rows[hit], res.values[hit], rtol, SEVERITY_HIGH,
                f'{name} rate beyond limit [SI/s]')
    return out.build(), state
