"""Inter-arrival statistics of CAN traffic and the fit of the ECU timing model to them.

Input is any trace as (arrival time [ns], CAN id) arrays: a real capture's benign start or a
simulated run's bus. Per id: the period is the median gap; the *period-normalised jitter* of a
frame is gap / period - 1; the *clock skew* is the slope of the arrival times against the
instance index times the nominal period (the median rounded to a whole ms, as DBC cycle times
are), minus 1, in ppm (Cho & Shin, USENIX Security 2016: the accumulated offset's slope).
Skews are relative to the clock that stamped the trace (a logger's, or simulated time), so
only their spread between ids says something about the ECUs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from simdat_vehicle.can.ecu_timing import (
    EcuTimingParams,
    OscillatorParams,
    PeriodClassParams,
)

MIN_GAPS = 20
APERIODIC_MAD_FRACTION = 0.2   # median |gap - period| above this x period: not periodic
SKIP_LOW, SKIP_HIGH = 1.5, 2.5  # a gap of about two periods: one cycle skipped
JITTER_LIMIT = 0.5              # |normalised gap| beyond this is a skip or an outage
NOMINAL_TOLERANCE = 0.02        # median within 2 % of a whole ms: that is the nominal period
SHAPES = (0.2, 0.3, 0.4, 0.5, 0.6, 0.8, 1.0, 1.5, 2.0, 3.0)
K_SIGMAS = (2.5, 3.0, 4.0, 6.0, 1e9)  # outlier cuts tried by the fit (1e9: no overruns)


@dataclass(frozen=True)
class IdTiming:
    """The timing of one periodic id in one trace."""

    trace: str
    can_id: int
    period_s: float           # median gap [s]
    nominal_period_s: float   # median rounded to a whole ms, NaN if not close to one
    gaps_norm: np.ndarray     # gap / period - 1 of every frame after the first
    skew_ppm: float           # NaN without a nominal period


def beta_sd(shape: float) -> float:
    """Standard deviation of Beta(shape, shape) on [0, 1]."""
    return 1.0 / math.sqrt(4.0 * (2.0 * shape + 1.0))


def periodic_ids(trace: str, time_ns: np.ndarray, can_id: np.ndarray) -> list[IdTiming]:
    """Every periodic id of a trace (>= MIN_GAPS gaps, median |gap - p| <= 0.2 p), by id."""
    order = np.lexsort((time_ns, can_id))
    ids, t = can_id[order], time_ns[order].astype(np.float64) * 1e-9
    out = []
    for value in np.unique(ids):
        times = t[ids == value]
        gaps = np.diff(times)
        if gaps.shape[0] < MIN_GAPS:
            continue
        p = float(np.median(gaps))
        if p <= 0 or float(np.median(np.abs(gaps - p))) > APERIODIC_MAD_FRACTION * p:
            continue
        nominal = round(p * 1000.0) / 1000.0
        if nominal <= 0 or abs(p / nominal - 1.0) > NOMINAL_TOLERANCE:
            nominal = math.nan
        out.append(IdTiming(trace, int(value), p, nominal, gaps / p - 1.0,
                            _skew_ppm(times, gaps, nominal)))
    return out


def _skew_ppm(times: np.ndarray, gaps: np.ndarray, nominal: float) -> float:
    if not nominal > 0:
        return math.nan
    k = np.concatenate([[0.0], np.cumsum(np.maximum(1.0, np.round(gaps / nominal)))])
    x = k * nominal
    slope = np.polyfit(x - x.mean(), times - times.mean(), 1)[0]
    return float((slope - 1.0) * 1e6)


def class_of(params: EcuTimingParams, period_s: float) -> int:
    """Index of the period class of a period [s]."""
    for k, item in enumerate(params.period_classes):
        if period_s * 1000.0 <= item.max_period_ms:
            return k
    return len(params.period_classes) - 1


def class_label(params: EcuTimingParams, k: int) -> str:
    """'(10, 15] ms' style label of period class k."""
    low = 0.0 if k == 0 else params.period_classes[k - 1].max_period_ms
    high = params.period_classes[k].max_period_ms
    return f'({low:g}, {high:g}] ms' if k < len(params.period_classes) - 1 else f'> {low:g} ms'


def jitter(item: IdTiming) -> np.ndarray:
    """Normalised gaps without skips and outages (|g| <= JITTER_LIMIT)."""
    return item.gaps_norm[np.abs(item.gaps_norm) <= JITTER_LIMIT]


def relative_skews_ppm(items: list[IdTiming]) -> np.ndarray:
    """Skew of every id minus the median skew of its trace (the recording clock's own)."""
    out = []
    for trace in sorted({i.trace for i in items}):
        skews = np.array([i.skew_ppm for i in items if i.trace == trace])
        skews = skews[np.isfinite(skews)]
        if skews.shape[0]:
            out.append(skews - np.median(skews))
    return np.concatenate(out) if out else np.zeros(0)


def simulate_gaps(shape: float, log_mean: float, log_sd: float, max_scale: float,
                  n_messages: int, n_instances: int, rng: np.random.Generator,
                  overrun_probability: float = 0.0, overrun_max: float = 0.0) -> np.ndarray:
    """Normalised gaps of the model's release jitter and overruns (no skips, no bus), pooled."""
    scale = np.minimum(np.exp(rng.normal(log_mean, log_sd, n_messages)), max_scale)
    x = rng.beta(shape, shape, (n_messages, n_instances)) * scale[:, None]
    over = rng.random((n_messages, n_instances)) < overrun_probability
    x = x + over * rng.random((n_messages, n_instances)) * overrun_max
    return np.diff(x, axis=1).ravel()


def ks_statistic(a: np.ndarray, b: np.ndarray) -> float:
    """Two-sample Kolmogorov-Smirnov statistic (sup |F_a - F_b|)."""
    if a.shape[0] == 0 or b.shape[0] == 0:
        return math.nan
    a, b = np.sort(a), np.sort(b)
    grid = np.concatenate([a, b])
    fa = np.searchsorted(a, grid, side='right') / a.shape[0]
    fb = np.searchsorted(b, grid, side='right') / b.shape[0]
    return float(np.max(np.abs(fa - fb)))


def _split(members: list[IdTiming], k_sigma: float) -> tuple[np.ndarray, np.ndarray, int]:
    """Per-id sd of the core gaps (|g| within k robust sd), the late outliers, their count."""
    sds, late = [], []
    for i in members:
        g = jitter(i)
        robust = 1.4826 * float(np.median(np.abs(g - np.median(g))))
        threshold = max(k_sigma * robust, 0.002)
        core = g[np.abs(g) <= threshold]
        sds.append(max(float(np.std(core)) if core.shape[0] else 0.0, 1e-6))
        late.append(g[g > threshold])
    outliers = np.concatenate(late) if late else np.zeros(0)
    return np.array(sds), outliers, int(outliers.shape[0])


def fit(items: list[IdTiming], template: EcuTimingParams, seed: int = 0,
        sim_messages_per_id: int = 8) -> EcuTimingParams:
    """Fit every period class and the oscillator spread of ``template`` to ``items``.

    Per class, for each outlier cut (K_SIGMAS robust sd of an id's gaps): the late gaps beyond
    it are overruns (probability = their share of all gaps, size = their 95th percentile); the
    gaps inside it give each id's jitter sd, and a message's jitter scale s gives gaps of sd
    s sqrt(2) beta_sd(shape), so ln s is fitted per id and summarised by its mean and sd over
    the ids. The (cut, Beta shape) pair whose simulated pooled gaps are nearest (KS) to the real
    ones wins. Skips: the fraction of gaps of about two periods. Drift sd: robust sd of the
    relative skews. Classes without a periodic id keep the template's values. ``seed`` only
    drives the simulated search; ``sim_messages_per_id`` sets its size (simulated messages per
    real id, 400 instances each; fewer is faster and coarser).
    """
    rng = np.random.Generator(np.random.PCG64(seed))
    classes = []
    for k, old in enumerate(template.period_classes):
        members = [i for i in items if class_of(template, i.period_s) == k]
        if not members:
            classes.append(old)
            continue
        real = np.concatenate([jitter(i) for i in members])
        skips = sum(int(np.sum((i.gaps_norm >= SKIP_LOW - 1) & (i.gaps_norm < SKIP_HIGH - 1)))
                    for i in members)
        total = sum(i.gaps_norm.shape[0] for i in members)
        best: tuple[float, PeriodClassParams] | None = None
        for k_sigma in K_SIGMAS:
            sds, outliers, overruns = _split(members, k_sigma)
            p_over = overruns / total
            over_max = min(float(np.quantile(outliers, 0.95)) if overruns else 0.0, 0.5)
            for shape in SHAPES:
                logs = np.log(sds / (math.sqrt(2.0) * beta_sd(shape)))
                mean, sd = min(float(np.mean(logs)), 0.0), float(np.std(logs))
                sim = simulate_gaps(shape, mean, sd, template.max_scale,
                                    sim_messages_per_id * len(members),
                                    400, rng, p_over, over_max)
                ks = ks_statistic(sim, real)
                if best is None or ks < best[0]:
                    best = (ks, PeriodClassParams(
                        max_period_ms=old.max_period_ms, scale_log_mean=round(mean, 4),
                        scale_log_sd=round(sd, 4), shape=shape,
                        skip_probability=round(skips / total, 6),
                        overrun_probability=round(p_over, 6),
                        overrun_max_fraction=round(over_max, 4)))
        assert best is not None
        classes.append(best[1])
    skews = relative_skews_ppm(items)
    osc = template.oscillator
    if skews.shape[0] >= 3:
        robust = 1.4826 * float(np.median(np.abs(skews - np.median(skews))))
        osc = OscillatorParams(drift_ppm_sd=round(min(robust, osc.drift_ppm_limit), 2),
                               drift_ppm_limit=osc.drift_ppm_limit,
                               boot_offset_max_ms=osc.boot_offset_max_ms)
    return template.model_copy(update={'period_classes': tuple(classes), 'oscillator': osc})
