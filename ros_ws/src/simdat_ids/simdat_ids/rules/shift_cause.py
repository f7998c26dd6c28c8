"""A downshift needs a cause: the pedal evidence that separates a kick-down from a masquerade.

Without a gear signal, engine and wheel speeds alone cannot tell the first shift time of an
RPM ramp from the inertia phase of a downshift (the engine leaves its gear's line upwards,
towards a lower gear's). What real cars also carry tells them apart: an automatic or a DCT
in its automatic mode moves down only

- after the pedal (or torque demand) rose: kick-down, part-throttle downshift; or
- with the engine low in its present gear: coasting down towards the lugging limit.

Engine speed rising off its gear's line at a steady or falling pedal, with the engine well
above the coasting range, is therefore no shift: the gear tracker (gear_tracker.py) allows it
no transit between lines and flags the frame at once.

- **Pedal rise** at time t: the largest rise of the pedal within ``window_s`` before t,
  each sample measured against the lowest value in the ``window_s`` before it. Computed
  sequentially with two monotone queues; the queues are part of the tracker's state, so the
  streaming detector gives the alerts of one offline pass.
- **Fitted on the training frames** (``fit``, called by ``simdat ids train`` / ``eval
  --train-until`` through the model's calibration): every frame of a training drive where the
  engine is above its tracked gear's band by more than the steady noise is a downshift's
  frame. Those without a pedal rise raise the coasting limit (the profile's prior) to the
  highest engine speed seen there, x ``COAST_MARGIN``; the least pedal rise of the others,
  x ``RISE_MARGIN``, is the pedal rise that explains a downshift (never below two pedal LSB).
  The noise margin is the largest steady residual of the training frames
  (gear_tracker.steady_residuals), x ``NOISE_MARGIN``. By construction every training
  downshift is explained.
- **No check** while the pedal value is stale, the selector is not in an automatic mode
  (``auto_mode``), or the tracked gear is unknown.

Limits (stated, not hidden): an attacker who also forges a pedal rise passes for a kick-down
for one shift time (then the transit limit applies); a ramp downwards (an upshift's
direction) is judged by the transit limit only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from simdat_ids.detection.profile import EngineCoupling, Profile
from simdat_ids.detection.signals import decode
from simdat_ids.rules.features import Features, as_of
from simdat_ids.rules.signal_values import lsb_si, si_values

# Fit margins, fixed by reasoning, not tuned on any drive: half the least training rise
# still explains a downshift; 5 % above the highest coasting start; 10 % above the noise.
RISE_MARGIN = 0.5
COAST_MARGIN = 1.05
NOISE_MARGIN = 1.1
MIN_RISE_LSB = 2.0


@dataclass(frozen=True)
class ShiftCauseModel:
    """Fitted: the pedal rise that explains a downshift [pedal SI unit], the engine speed
    below which a downshift needs none [rad/s], the noise margin above a gear's band
    [rad/s], and how many training frames the fit saw (with and without pedal rise)."""

    min_pedal_rise: float
    coast_max_radps: float
    noise_radps: float
    downshift_frames: int = 0
    coasting_frames: int = 0


@dataclass(frozen=True)
class PedalQueues:
    """The pedal-rise state between feeds: last sample time [ns], the sliding-minimum queue
    ((time [ns], value), values increasing) and the sliding-maximum queue of rises."""

    last_ns: int = -(1 << 62)
    low: tuple[tuple[int, float], ...] = ()
    rise: tuple[tuple[int, float], ...] = ()


class PedalRise:
    """Sequential max rise of the pedal within a window (two monotone queues)."""

    def __init__(self, window_s: float, state: PedalQueues) -> None:
        self._w = int(round(window_s * 1e9))
        self.last_ns = state.last_ns
        self._low = list(state.low)
        self._rise = list(state.rise)

    def push(self, t_ns: int, value: float) -> None:
        """A new pedal sample (ignored unless later than the last one)."""
        if t_ns <= self.last_ns:
            return
        self.last_ns = t_ns
        low, rise, start = self._low, self._rise, t_ns - self._w
        while low and low[-1][1] >= value:
            low.pop()
        low.append((t_ns, value))
        while low[0][0] < start:
            del low[0]
        up = value - low[0][1]
        while rise and rise[-1][1] <= up:
            rise.pop()
        rise.append((t_ns, up))
        while rise[0][0] < start:
            del rise[0]

    def at(self, t_ns: int) -> float:
        """The largest rise of a sample within the window before ``t_ns``."""
        rise, start = self._rise, t_ns - self._w
        while rise and rise[0][0] < start:
            del rise[0]
        return rise[0][1] if rise else 0.0

    def state(self) -> PedalQueues:
        """The queues as a carried state."""
        return PedalQueues(self.last_ns, tuple(self._low), tuple(self._rise))


@dataclass(frozen=True, eq=False)
class CauseInputs:
    """Per engine event: time [ns] and value of the latest pedal sample, whether it and the
    selector allow the check (fresh, automatic mode)."""

    pedal_ns: np.ndarray
    pedal: np.ndarray
    active: np.ndarray


def inputs(feat: Features, profile: Profile, eng: EngineCoupling, rows: np.ndarray
           ) -> CauseInputs | None:
    """The cause inputs at the tracker's event rows (None: the profile has no shift cause,
    or the engine has a gear signal, which announces shifts itself)."""
    cause = eng.shift_cause
    if cause is None or eng.gear is not None:
        return None
    p_rows, p_v = si_values(feat, profile, cause.pedal)
    if p_rows.shape[0] == 0:
        return CauseInputs(np.zeros(rows.shape[0], np.int64), np.zeros(rows.shape[0]),
                           np.zeros(rows.shape[0], bool))
    j, fresh = as_of(p_rows, rows, feat.time_ns, cause.pedal_max_age_s)
    active = fresh
    mode = cause.auto_mode
    if mode is not None:
        m_rows, m_v = decode(feat.batch, profile.signals[mode.signal])
        if m_rows.shape[0] == 0:
            active = np.zeros(rows.shape[0], bool)
        else:
            k, ok = as_of(m_rows, rows, feat.time_ns, mode.max_age_s)
            active = active & ok & np.isin(m_v[k], np.array(mode.values))
    return CauseInputs(feat.time_ns[p_rows[j]], p_v[j], active)


def coast_bits(eng: EngineCoupling, omega_wheel: np.ndarray, coast_max_radps: float
               ) -> list[int]:
    """Per event: bitmask of the gears whose line lies at or below the coasting limit."""
    n = len(eng.gear_ratios)
    if n == 0:
        return [0] * omega_wheel.shape[0]
    line = omega_wheel[:, None] * np.array(eng.overall_ratios)[None, :]
    weights = (1 << np.arange(n)).astype(np.int64)
    return ((line <= coast_max_radps) * weights[None, :]).sum(axis=1).tolist()


def noise_radps(steady: np.ndarray) -> float:
    """The noise margin above a gear's band: the largest steady residual x NOISE_MARGIN."""
    finite = steady[np.isfinite(steady)]
    return float(finite.max()) * NOISE_MARGIN if finite.shape[0] else 0.0


def fit(profile: Profile, eng: EngineCoupling, lines_radps: np.ndarray, rises: np.ndarray,
        steady: np.ndarray) -> ShiftCauseModel:
    """Fit the cause thresholds on the training frames above their gear's band.

    ``lines_radps``: the lowest engine-speed line of the tracked gears there; ``rises``: the
    pedal rise there; ``steady``: the steady residuals (gear_tracker.steady_residuals)."""
    cause = eng.shift_cause
    assert cause is not None
    noise = noise_radps(steady)
    floor = MIN_RISE_LSB * lsb_si(profile, cause.pedal)
    calm = rises < floor
    coast = cause.coast_max_radps
    if calm.any():
        coast = max(coast, float(lines_radps[calm].max()) * COAST_MARGIN)
    pressed = ~calm & (lines_radps > coast)
    rise = floor
    if pressed.any():
        rise = max(floor, float(rises[pressed].min()) * RISE_MARGIN)
    return ShiftCauseModel(rise, coast, noise, int(rises.shape[0]), int(calm.sum()))
