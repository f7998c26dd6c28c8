"""Signal dynamics: how fast each signal changes between its consecutive frames, and the tail
of that distribution, per signal (engine speed overall and per gear line, wheel speeds,
vehicle speed, brake pressure gradient).

The rate is |v_i - v_(i-1)| / (t_i - t_(i-1)) between consecutive frames of the signal's id,
in SI units per second: exactly what the IDS rate rule (rules/kinematic.py) checks. The limit
written is the tail threshold the project fits everywhere (rules/thresholds.py: exponential
tail on the largest ``TAIL_FRACTION`` of the training rates, exceeded with probability
``FALSE_ALARM_PER_FRAME`` per frame), never below the largest training rate nor one
quantisation step per frame period.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from simdat_ids.detection.frames import FrameBatch
from simdat_ids.identify.fitted import Fitted
from simdat_ids.identify.roles import Roles
from simdat_ids.identify.series import Series, series
from simdat_ids.rules.thresholds import tail_threshold

FALSE_ALARM_PER_FRAME = 1e-6
"""As road_profile.yaml's fit section: an order below the 0.01 % FPR goal."""
TAIL_FRACTION = 0.1
MIN_RATES = 20
"""Fewer rates, or fewer non-zero rates, than this: no limit is fitted for the signal (a
signal that never moved in training, e.g. the brake pressure of a drive without braking)."""


@dataclass(frozen=True)
class RateFit:
    """The rate distribution of one signal and its fitted limit [SI unit / s]."""

    signal: str
    role: str
    limit: Fitted
    q99: float
    q999: float
    max: float
    tail_mean_excess: float
    """Mean excess over the 90th percentile (the exponential tail's scale) [SI / s]."""


def rates(s: Series) -> tuple[np.ndarray, np.ndarray]:
    """|d value / dt| between consecutive samples [SI / s] and the time of each [ns]."""
    if len(s) < 2:
        return np.zeros(0), np.zeros(0, np.int64)
    order = np.argsort(s.time_ns, kind='stable')
    t, v = s.time_ns[order], s.value[order]
    dt = np.diff(t) * 1e-9
    dv = np.abs(np.diff(v))
    ok = dt > 0
    return dv[ok] / dt[ok], t[1:][ok]


def fit_rate(name: str, role: str, r: np.ndarray, times_ns: np.ndarray, t0: int,
             floor: float, unit: str) -> RateFit | None:
    """The tail limit of the rates ``r`` of one signal (None if too few)."""
    finite = r[np.isfinite(r)]
    if finite.shape[0] < MIN_RATES or int((finite > 0.0).sum()) < MIN_RATES:
        return None  # too few changes: a limit fitted here would flag the first real change
    limit = tail_threshold(finite, FALSE_ALARM_PER_FRAME, TAIL_FRACTION, floor)
    u = float(np.quantile(finite, 1.0 - TAIL_FRACTION))
    excess = finite[finite > u] - u
    beta = float(excess.mean()) if excess.shape[0] else 0.0
    n_tail = max(1, int(excess.shape[0]))
    # The limit is u + beta ln(f/p): its standard error is that of beta times ln(f/p).
    err = beta / math.sqrt(n_tail) * math.log(TAIL_FRACTION / FALSE_ALARM_PER_FRAME)
    first = float((times_ns.min() - t0) / 1e9)
    last = float((times_ns.max() - t0) / 1e9)
    fitted = Fitted(limit, err, int(finite.shape[0]), first, last,
                    f'exponential tail above the 90th percentile of |d/dt| between '
                    f'consecutive frames, exceedance {FALSE_ALARM_PER_FRAME:g} per frame',
                    unit)
    return RateFit(name, role, fitted, float(np.quantile(finite, 0.99)),
                   float(np.quantile(finite, 0.999)), float(finite.max()), beta)


def _unit(spec_unit: str) -> str:
    u = spec_unit.lower()
    return {'km/h': 'm/s^2', 'm/s': 'm/s^2', 'rpm': 'rad/s^2', 'pa': 'Pa/s', 'kpa': 'Pa/s',
            'bar': 'Pa/s'}.get(u, f'{spec_unit}/s' if spec_unit else '1/s')


def identify_dynamics(batch: FrameBatch, roles: Roles, train_end_ns: int | None
                      ) -> tuple[RateFit, ...]:
    """Rate limits of the engine speed, every wheel speed, the vehicle speed and the brake
    pressure, from the training frames."""
    t0 = int(batch.time_ns.min()) if len(batch) else 0
    if train_end_ns is not None:
        batch = batch.take(np.nonzero(batch.time_ns < train_end_ns)[0])
    wanted: list[tuple[str, str]] = []
    if roles.engine_speed:
        wanted.append((roles.engine_speed, 'engine speed'))
    wanted += [(w, 'wheel speed') for w in roles.wheel_speeds]
    if roles.vehicle_speed:
        wanted.append((roles.vehicle_speed, 'vehicle speed'))
    if roles.brake_pressure:
        wanted.append((roles.brake_pressure, 'brake pressure gradient'))
    out: list[RateFit] = []
    for name, role in wanted:
        spec = roles.signals[name]
        s = series(batch, spec, name)
        r, t = rates(s)
        if r.shape[0] == 0:
            continue
        period = float(np.median(np.diff(np.sort(s.time_ns)))) * 1e-9 if len(s) > 1 else 1.0
        floor = s.lsb_si / max(period, 1e-6)
        fit = fit_rate(name, role, r, t, t0, floor, _unit(spec.unit))
        if fit is not None:
            out.append(fit)
    return tuple(out)


def per_gear_engine_rates(engine: Series, line_times_ns: list[np.ndarray], t0: int
                          ) -> tuple[RateFit | None, ...]:
    """Engine-speed rate limits on each gear line (rates at frames that lie on the line)."""
    r, t = rates(engine)
    out: list[RateFit | None] = []
    for gear, times in enumerate(line_times_ns, start=1):
        on = np.isin(t, times)
        out.append(fit_rate(engine.name, f'engine speed in gear {gear}', r[on], t[on], t0,
                            engine.lsb_si / 0.05, 'rad/s^2') if on.any() else None)
    return tuple(out)
