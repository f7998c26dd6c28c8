"""Release jitter of a cyclic id in the family of the simulator's ECU timing model.

The model (``simdat_vehicle/can/ecu_timing.py``) releases instance n of a message at its
ECU's grid point plus ``scale x period x X``, X ~ Beta(shape, shape) on [0, 1], plus, with a
small probability, an overrun of U(0, overrun_max) x period; a cycle may be skipped. Against
the fitted grid (``send_types.fit_grid``) a frame's residual is that release delay (plus the
arbitration wait) minus its mean. So, per id: the core residuals (within ``K_SIGMA`` robust
standard deviations of the median) have sd = scale x period x beta_sd(shape), which gives the
scale once the shape is known; the late residuals beyond the core are overruns; empty slots
are skips. The shape of an id is the one whose kurtosis (3 - 6 / (2 shape + 3)) its residuals
inside the jitter's support have (``refine``: a fixed point from the period class's shape, which
``timing_stats.fit`` finds by the search ``simdat experiment ecu-timing-fit`` uses). Where the
jitter bound is only a few frame times (< ~1 ms at 500 kbit/s), the arbitration wait is of its
size and the estimate is too wide.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from simdat_vehicle.can.timing_stats import beta_sd

SHAPE_MIN, SHAPE_MAX = 0.1, 5.0
REFINE_STEPS = 8
SHAPE_START = 0.5
MIN_SHAPE_FRAMES = 1000
"""Fewer residuals in the support than this: the id keeps its class's shape (a kurtosis of a
few hundred bounded residuals, plus any arbitration wait, does not pin the shape down)."""
K_SIGMA = 3.0
"""Core cut in robust sd; a Beta(a, a) core with a <= 3 lies within 1.9 sd of its centre, so
the cut removes overruns and arbitration outliers, not the jitter itself."""
MIN_CORE = 8


@dataclass(frozen=True)
class JitterFinding:
    """Release jitter of one cyclic id (model family of ``ecu_timing``).

    ``scale`` is the jitter bound as a fraction of the period (``scale_se`` its standard error),
    ``shape`` the Beta shape; ``residual_sd_ns`` the sd of the residuals inside the support
    [ns]; ``overrun_fraction`` the share of grid frames later than the core;
    ``skip_fraction`` the share of empty slots.
    """

    shape: float
    scale: float
    scale_se: float
    residual_sd_ns: float
    overrun_fraction: float
    skip_fraction: float
    core_frames: int


@dataclass(frozen=True, eq=False)
class Core:
    """The core residuals of one id's grid frames and the late ones beyond it."""

    sd_ns: float
    kurtosis: float
    frames: int
    late: int
    total: int


def core(residual_ns: np.ndarray) -> Core:
    """Split the grid frames' residuals [ns] into the jitter core and late outliers."""
    r = residual_ns.astype(np.float64)
    med = float(np.median(r))
    robust = 1.4826 * float(np.median(np.abs(r - med)))
    cut = max(K_SIGMA * robust, 1.0)
    inside = np.abs(r - med) <= cut
    c = r[inside]
    if c.shape[0] < 2:
        return Core(0.0, math.nan, int(c.shape[0]), int(np.sum(r > med + cut)), int(r.shape[0]))
    sd = float(np.std(c))
    kurt = float(np.mean((c - c.mean()) ** 4) / sd ** 4) if sd > 0 else math.nan
    return Core(sd, kurt, int(c.shape[0]), int(np.sum(r > med + cut)), int(r.shape[0]))


def _kurtosis(c: np.ndarray) -> float:
    sd = float(np.std(c))
    return float(np.mean((c - c.mean()) ** 4) / sd ** 4) if sd > 0 else math.nan


def shape_from_kurtosis(kurtosis: float) -> float:
    """The Beta(a, a) shape with this kurtosis (3 - 6 / (2a + 3)), clipped to [0.1, 5]."""
    if not kurtosis < 3.0 - 6.0 / 13.0:
        return SHAPE_MAX
    return float(np.clip((6.0 / (3.0 - kurtosis) - 3.0) / 2.0, SHAPE_MIN, SHAPE_MAX))


def refine(residual_ns: np.ndarray, shape: float, steps: int = REFINE_STEPS
           ) -> tuple[float, np.ndarray]:
    """(shape, residuals inside the jitter's support) by a fixed point from ``shape``.

    The window starts at the core's lower edge (the grid point: release delays are >= 0) and
    spans 1.1 x the width sd / beta_sd(shape) implies, never less than the central 95 % of the
    K_SIGMA core; the shape is then the one whose kurtosis the window's residuals have. Late
    overruns inside the K_SIGMA core fall outside the window, which a plain sd would count.
    ``steps`` bounds the iterations (1: one window at the given shape).
    """
    r = residual_ns.astype(np.float64)
    med = float(np.median(r))
    robust = 1.4826 * float(np.median(np.abs(r - med)))
    c = r[np.abs(r - med) <= max(K_SIGMA * robust, 1.0)]
    if c.shape[0] < MIN_CORE:
        return shape, c
    lo_cap, hi_cap = (float(x) for x in np.quantile(c, [0.025, 0.975]))
    edge = float(np.quantile(c, 0.001))
    window = c
    for _ in range(steps):
        width = float(np.std(window)) / beta_sd(shape)
        inside = (r >= min(edge - 0.05 * width, lo_cap)) & (r <= max(edge + 1.1 * width, hi_cap))
        if np.sum(inside) < MIN_CORE:
            break
        window = r[inside]
        new = shape_from_kurtosis(_kurtosis(window))
        done = abs(new - shape) < 0.005
        shape = new
        if done:
            break
    return shape, window


def jitter_finding(residual_ns: np.ndarray, period_ns: float, class_shape: float,
                   skipped_slots: int, slots: int) -> JitterFinding | None:
    """The jitter of one id from its grid frames' residuals [ns] and period [ns], starting
    from its period class's shape; None with fewer than MIN_CORE core frames."""
    c = core(residual_ns)
    if c.frames < MIN_CORE or not period_ns > 0:
        return None
    # The fixed point is sought from a fixed start: from a large shape the first window is
    # wide, takes in overruns and runs off to the Gaussian end (measured on the simulator's
    # 20 ms ids); from 0.3 or 0.5 every id of both presets lands on the same shape.
    shape, window = refine(residual_ns, SHAPE_START)
    if window.shape[0] < MIN_SHAPE_FRAMES:
        shape = class_shape
        _, window = refine(residual_ns, class_shape, steps=1)
    sd = float(np.std(window))
    scale = sd / (period_ns * beta_sd(shape))
    # se of a sample sd: sd sqrt((kurtosis - 1) / (4 n)) (any distribution with a 4th moment).
    kurt = _kurtosis(window)
    kurt = kurt if math.isfinite(kurt) else 3.0
    se = scale * math.sqrt(max(kurt - 1.0, 0.0) / (4.0 * window.shape[0]))
    return JitterFinding(round(shape, 3), scale, se, sd, c.late / max(c.total, 1),
                         skipped_slots / max(slots, 1), int(window.shape[0]))
