"""One-dimensional Gaussian mixtures with a uniform background, the number of components
chosen by the Bayesian information criterion (BIC).

Used on log gear ratios: every gear is a narrow Gaussian, shifts, slipping clutches and
converters are the background. Deterministic: the components start at the highest peaks of a
histogram (ties broken by position), EM runs a fixed number of steps or until the
log-likelihood stops moving.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

_LOG_2PI = math.log(2.0 * math.pi)


@dataclass(frozen=True)
class Component:
    """One Gaussian of the mixture: weight, mean, standard deviation (units of the data)."""

    weight: float
    mean: float
    sd: float


@dataclass(frozen=True)
class MixtureFit:
    """A fitted mixture: components sorted by mean, background weight, fit figures."""

    components: tuple[Component, ...]
    background_weight: float
    log_likelihood: float
    bic: float
    samples: int
    span: tuple[float, float]
    """Support of the uniform background (data min, max)."""

    def responsibilities(self, x: np.ndarray) -> np.ndarray:
        """(K, N) probability that each sample belongs to each component."""
        dens = _densities(x, self.components, self.background_weight, self.span)
        total = dens.sum(axis=0)
        total[total <= 0.0] = 1e-300
        return dens[:-1] / total


def _densities(x: np.ndarray, comps: tuple[Component, ...], bg: float,
               span: tuple[float, float]) -> np.ndarray:
    """(K + 1, N) weighted densities; the last row is the background."""
    width = max(span[1] - span[0], 1e-12)
    out = np.empty((len(comps) + 1, x.shape[0]))
    for k, c in enumerate(comps):
        z = (x - c.mean) / c.sd
        out[k] = c.weight * np.exp(-0.5 * z * z - 0.5 * _LOG_2PI) / c.sd
    out[-1] = bg / width
    return out


def _peaks(x: np.ndarray, k: int, bin_width: float) -> list[float]:
    """Centres of the k highest histogram peaks at least 3 bins apart."""
    lo, hi = float(x.min()), float(x.max())
    bins = max(1, int(math.ceil((hi - lo) / bin_width)))
    counts, edges = np.histogram(x, bins=bins, range=(lo, lo + bins * bin_width))
    order = np.lexsort((np.arange(bins), -counts))
    chosen: list[int] = []
    for b in order.tolist():
        if counts[b] == 0 or len(chosen) == k:
            break
        if all(abs(b - c) >= 3 for c in chosen):
            chosen.append(b)
    return sorted(float(0.5 * (edges[b] + edges[b + 1])) for b in chosen)


def fit_mixture(x: np.ndarray, k: int, min_sd: float, bin_width: float,
                steps: int = 200) -> MixtureFit | None:
    """EM fit of k Gaussians (sd >= min_sd) plus a uniform background; None if k peaks
    cannot be found."""
    x = np.asarray(x, float)
    n = x.shape[0]
    means = _peaks(x, k, bin_width)
    if len(means) < k or n < 3 * k:
        return None
    span = (float(x.min()), float(x.max()))
    comps = tuple(Component(0.9 / k, m, max(min_sd, bin_width)) for m in means)
    bg = 0.1
    last = -math.inf
    loglik = -math.inf
    for _ in range(steps):
        dens = _densities(x, comps, bg, span)
        total = dens.sum(axis=0)
        total[total <= 0.0] = 1e-300
        loglik = float(np.log(total).sum())
        resp = dens / total
        mass = resp.sum(axis=1)
        new = []
        for j in range(k):
            w = mass[j]
            if w <= 1e-9:
                new.append(Component(0.0, comps[j].mean, comps[j].sd))
                continue
            mean = float((resp[j] * x).sum() / w)
            var = float((resp[j] * (x - mean) ** 2).sum() / w)
            new.append(Component(float(w / n), mean, max(math.sqrt(var), min_sd)))
        comps = tuple(c for c in new if c.weight > 0.0)
        bg = max(float(mass[-1] / n), 1e-6)
        if len(comps) < k:
            return None
        if abs(loglik - last) < 1e-6 * max(1.0, abs(loglik)):
            break
        last = loglik
    params = 3 * k  # k means, k sds, k weights (+ background) - 1 sum constraint
    bic = -2.0 * loglik + params * math.log(n)
    comps = tuple(sorted(comps, key=lambda c: c.mean))
    return MixtureFit(comps, bg, loglik, bic, n, span)


def select_mixture(x: np.ndarray, max_components: int, min_sd: float, bin_width: float
                   ) -> tuple[MixtureFit | None, tuple[tuple[int, float], ...]]:
    """The mixture with the lowest BIC over 1..max_components, and (k, BIC) of every k."""
    best: MixtureFit | None = None
    table: list[tuple[int, float]] = []
    for k in range(1, max_components + 1):
        fit = fit_mixture(x, k, min_sd, bin_width)
        if fit is None:
            break
        table.append((k, fit.bic))
        if best is None or fit.bic < best.bic:
            best = fit
    return best, tuple(table)
