"""A downshift needs a cause: the demand evidence that separates a kick-down from a masquerade.

Without a gear signal, engine and wheel speeds alone cannot tell the first shift time of an
RPM ramp from the inertia phase of a downshift (the engine leaves its gear's line upwards,
towards a lower gear's). What real cars also carry tells them apart: an automatic or a DCT
in its automatic mode moves down only

- after the demand rose: the pedal (kick-down, part-throttle downshift) or the engine torque
  (which rises under cruise control too, where the pedal stays at 0); or
- with the engine low in its present gear: coasting down towards the lugging limit.

Engine speed rising off its gear's line at a steady or falling demand, with the engine well
above the coasting range, is therefore no shift: the gear tracker (gear_tracker.py) allows it
no transit between lines and flags the frame at once.

- **Rise** of a demand signal at time t: the largest rise within ``window_s`` before t, each
  sample measured against the lowest value in the ``window_s`` before it. Computed
  sequentially with two monotone queues per signal; the queues are part of the tracker's
  state, so streaming gives the alerts of one offline pass. A frame's **demand strength**
  is the largest rise / noise over the profile's demand signals.
- **Fitted on the training frames** (``fit``, called by ``simdat ids train`` / ``eval
  --train-until`` through the model's calibration): each signal's noise is its median rise
  on the frames on their gear's line (at least ``MIN_RISE_LSB`` LSB). Every frame above its
  tracked gear's band by more than the steady noise is a downshift's frame. Those with a
  strength below 1 (no rise beyond the wiggle) raise the coasting limit (the profile's
  prior) to the highest engine speed seen there, x ``COAST_MARGIN``; the least strength of
  the others, x ``RISE_MARGIN`` (at least 1), is the strength that explains a downshift.
  The noise margin is the largest steady residual (gear_tracker.steady_residuals) x
  ``NOISE_MARGIN``. By construction every training downshift frame is explained.
- **No check** while a demand value is stale, the selector is not in an automatic mode
  (``auto_mode``), or the tracked gear is unknown.

Limits (stated, not hidden): an attacker who also forges a demand rise passes for a
kick-down for one shift time (then the transit limit applies); a ramp downwards (an
upshift's direction) is judged by the transit limit only; a part-throttle downshift with no
rise of any demand signal, above the coasting limit, is flagged unless training saw one.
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
    """Fitted: each demand signal's rise noise [its SI unit], the demand strength (largest
    rise / noise over the signals) that explains a downshift, the engine speed below which
    a downshift needs none [rad/s], the noise margin above a gear's band [rad/s], and how
    many training frames the fit saw above their band (and how many of them were calm)."""

    noise: tuple[float, ...]
    min_strength: float
    coast_max_radps: float
    noise_radps: float
    downshift_frames: int = 0
    coasting_frames: int = 0

    def strength(self, rises: list[float]) -> float:
        """The demand strength of one frame's rises: the largest rise / noise."""
        return max(r / n for r, n in zip(rises, self.noise, strict=True))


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


class Demand:
    """The pedal-rise queues of every demand signal of a profile."""

    def __init__(self, window_s: float, states: tuple[PedalQueues, ...], signals: int
                 ) -> None:
        states = states or tuple(PedalQueues() for _ in range(signals))
        self._rises = [PedalRise(window_s, q) for q in states]

    def push(self, t_ns: list[int], values: list[float], now_ns: int) -> None:
        """The latest sample of each signal as of ``now_ns`` (later ones are not pushed)."""
        for rise, t, v in zip(self._rises, t_ns, values, strict=True):
            if rise.last_ns < t <= now_ns:
                rise.push(t, v)

    def at(self, t_ns: int) -> list[float]:
        """Each signal's largest rise within the window before ``t_ns``."""
        return [rise.at(t_ns) for rise in self._rises]

    def state(self) -> tuple[PedalQueues, ...]:
        """The queues as a carried state."""
        return tuple(rise.state() for rise in self._rises)


@dataclass(frozen=True, eq=False)
class CauseInputs:
    """Per engine event (rows) and demand signal (columns): time [ns] and SI value of the
    latest sample; per event whether the check applies (all fresh, automatic mode)."""

    sample_ns: np.ndarray
    value: np.ndarray
    active: np.ndarray


def inputs(feat: Features, profile: Profile, eng: EngineCoupling, rows: np.ndarray
           ) -> CauseInputs | None:
    """The cause inputs at the tracker's event rows (None: the profile has no shift cause,
    or the engine has a gear signal, which announces shifts itself)."""
    cause = eng.shift_cause
    if cause is None or eng.gear is not None:
        return None
    n = rows.shape[0]
    sample_ns = np.full((n, len(cause.demand)), 1 << 62, np.int64)
    value = np.zeros((n, len(cause.demand)))
    active = np.ones(n, bool)
    for c, name in enumerate(cause.demand):
        s_rows, s_v = si_values(feat, profile, name)
        if s_rows.shape[0] == 0:
            active[:] = False
            continue
        j, fresh = as_of(s_rows, rows, feat.time_ns, cause.max_age_s)
        seen = np.searchsorted(s_rows, rows, side='right') > 0
        sample_ns[:, c] = np.where(seen, feat.time_ns[s_rows[j]], 1 << 62)
        value[:, c] = s_v[j]
        active &= fresh
    mode = cause.auto_mode
    if mode is not None:
        m_rows, m_v = decode(feat.batch, profile.signals[mode.signal])
        if m_rows.shape[0] == 0:
            active[:] = False
        else:
            k, ok = as_of(m_rows, rows, feat.time_ns, mode.max_age_s)
            active &= ok & np.isin(m_v[k], np.array(mode.values))
    return CauseInputs(sample_ns, value, active)


def noise_radps(steady: np.ndarray) -> float:
    """The noise margin above a gear's band: the largest steady residual x NOISE_MARGIN."""
    finite = steady[np.isfinite(steady)]
    return float(finite.max()) * NOISE_MARGIN if finite.shape[0] else 0.0


def fit(profile: Profile, eng: EngineCoupling, frames: list[tuple[bool, float, list[float]]],
        steady: np.ndarray) -> ShiftCauseModel:
    """Fit the cause thresholds on the training frames (gear_tracker.track's collect mode).

    ``frames``: per coupled frame with a tracked gear and the check active, whether it is
    above its gear's band (a downshift's frame), the lowest engine-speed line of the tracked
    gears [rad/s] and each demand signal's rise; ``steady``: the steady residuals
    (gear_tracker.steady_residuals)."""
    cause = eng.shift_cause
    assert cause is not None
    n_sig = len(cause.demand)
    above = np.array([f[0] for f in frames], bool)
    lines = np.array([f[1] for f in frames], float)
    rises = np.array([f[2] for f in frames], float).reshape(len(frames), n_sig)
    # Each signal's rise noise: its median rise on the frames on their gear's line, at
    # least two LSB (the wiggle of steady driving, which explains no downshift).
    noise = tuple(max(MIN_RISE_LSB * lsb_si(profile, name),
                      float(np.median(rises[~above, c])) if (~above).any() else 0.0)
                  for c, name in enumerate(cause.demand))
    strength = (rises[above] / np.array(noise)[None, :]).max(axis=1) if n_sig else (
        np.zeros(0))
    calm = strength < 1.0
    coast = cause.coast_max_radps
    if calm.any():
        coast = max(coast, float(lines[above][calm].max()) * COAST_MARGIN)
    pressed = ~calm & (lines[above] > coast)
    z = 1.0
    if pressed.any():
        z = max(1.0, float(strength[pressed].min()) * RISE_MARGIN)
    return ShiftCauseModel(noise, z, coast, noise_radps(steady), int(above.sum()),
                           int(calm.sum()))
