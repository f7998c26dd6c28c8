"""Thresholds from the tail of benign residuals (peaks over threshold, exponential tail).

The paper's per-frame 99th percentile flags about 1 % of benign frames per check by
construction. Here the largest ``tail_fraction`` of the training residuals are fitted with an
exponential tail (a generalised Pareto with shape 0): above the quantile u, P(X > u + x) =
tail_fraction * exp(-x / beta), with beta the mean excess over u. The threshold is where that
probability is ``false_alarm_per_frame``: u + beta * ln(tail_fraction / p), never below the
largest training residual nor ``floor``. Short training sets are the reason for the fit: the
maximum of a few thousand residuals is not the maximum of the next million.
"""

from __future__ import annotations

import math
from statistics import NormalDist

import numpy as np

from simdat_ids.detection.fit_settings import FitSettings
from simdat_ids.rules.features import tolerance


def tail_threshold(residuals: np.ndarray, p: float, tail_fraction: float, floor: float,
                   confidence: float = 0.0) -> float:
    """Threshold exceeded with probability ``p`` per frame under the fitted tail [unit of
    the residuals]; ``floor`` when there are no finite residuals.

    With ``confidence`` c > 0 the tail's scale is its one-sided upper c confidence bound
    instead of the estimate: for n exponential excesses 2 n beta_hat / beta is chi-square with
    2 n degrees of freedom, so beta <= 2 n beta_hat / chi2.ppf(1 - c, 2 n) with probability
    c. The margin is wide where the training set is short (few excesses) and vanishes as it
    grows: the statistical uncertainty of the fit, not a hand-set factor."""
    finite = residuals[np.isfinite(residuals)]
    if finite.shape[0] == 0:
        return float(floor)
    top = float(finite.max())
    u = float(np.quantile(finite, 1.0 - tail_fraction))
    excess = finite[finite > u] - u
    beta = float(excess.mean()) if excess.shape[0] else 0.0
    if confidence > 0.0 and excess.shape[0]:
        # chi2.ppf(1 - c, dof) by the Wilson-Hilferty cube (within 1 % from 2 dof up).
        dof = 2 * excess.shape[0]
        z = NormalDist().inv_cdf(1.0 - confidence)
        lower = dof * max(1.0 - 2.0 / (9 * dof) + z * math.sqrt(2.0 / (9 * dof)), 1e-3) ** 3
        beta *= dof / lower
    fitted = u + beta * math.log(tail_fraction / p)
    return float(max(fitted, top, floor))


def fit_tolerance(residuals: np.ndarray, settings: FitSettings, quantile: float, scale: float,
                  floor: float) -> float:
    """The profile's way to a tolerance: tail fit, or the paper's quantile times a scale."""
    if settings.tail:
        return tail_threshold(residuals, settings.false_alarm_per_frame,
                              settings.tail_fraction, floor, settings.tail_confidence)
    return tolerance(residuals, quantile, scale, floor)
