"""Release jitter of a cyclic id in the family of the simulator's ECU timing model.

The model (``simdat_vehicle/can/ecu_timing.py``) releases instance n of a message at its
ECU's grid point plus ``scale x period x X``, X ~ Beta(shape, shape) on [0, 1], plus, with a
small probability, an overrun of U(0, overrun_max) x period; a cycle may be skipped. Against
the fitted grid (``send_types.fit_grid``) a frame's residual is that release delay (plus the
arbitration wait) minus its mean. So, per id: the core residuals (within ``K_SIGMA`` robust
standard deviations of the median) have sd = scale x period x beta_sd(shape), which gives the
scale once the shape is known; the late residuals beyond the core are overruns; empty slots
are skips. The shape is fitted per period class, on all ids of the class at once, by the same
search ``simdat experiment ecu-timing-fit`` uses (``timing_stats.fit``: KS between the model's
gaps and the real ones), because one id's few hundred residuals cannot tell Beta(0.3, 0.3)
from Beta(0.4, 0.4).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from simdat_vehicle.can.timing_stats import beta_sd

K_SIGMA = 3.0
"""Core cut in robust sd; a Beta(a, a) core with a <= 3 lies within 1.9 sd of its centre, so
the cut removes overruns and arbitration outliers, not the jitter itself."""
MIN_CORE = 8


@dataclass(frozen=True)
class JitterFinding:
    """Release jitter of one cyclic id (model family of ``ecu_timing``).

    ``scale`` is the jitter bound as a fraction of the period (``scale_se`` its standard error),
    given ``shape`` (the Beta shape of the id's period class); ``residual_sd_ns`` the sd of the
    core residuals [ns]; ``overrun_fraction`` the share of grid frames later than the core;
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


def jitter_finding(residual_ns: np.ndarray, period_ns: float, shape: float,
                   skipped_slots: int, slots: int) -> JitterFinding | None:
    """The jitter of one id from its grid frames' residuals [ns], period [ns] and the class
    shape; None with fewer than MIN_CORE core frames."""
    c = core(residual_ns)
    if c.frames < MIN_CORE or not period_ns > 0:
        return None
    scale = c.sd_ns / (period_ns * beta_sd(shape))
    # se of a sample sd: sd sqrt((kurtosis - 1) / (4 n)) (any distribution with a 4th moment).
    kurt = c.kurtosis if math.isfinite(c.kurtosis) else 3.0
    se = scale * math.sqrt(max(kurt - 1.0, 0.0) / (4.0 * c.frames))
    return JitterFinding(shape, scale, se, c.sd_ns, c.late / max(c.total, 1),
                         skipped_slots / max(slots, 1), c.frames)
