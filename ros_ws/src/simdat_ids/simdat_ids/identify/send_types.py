"""Period, transmit grid and send type of one CAN id from its arrival times.

A cyclic message is released on its ECU's clock at phase + n x period and reaches the bus a
little later (release jitter, arbitration). The grid is found by fitting arrival time against
slot number n by least squares, first on the opening slots and then on ever longer spans (the
slot count of a frame is only trusted where the period estimate so far keeps the accumulated
error well below half a period). In every slot the frame nearest the grid is the cyclic one;
any other frame is an *extra* (event-triggered) transmission; a slot without a frame is a
skipped cycle.

Send types: *cyclic* (a grid explains the frames), *mixed* (a grid plus extra frames: cyclic
and event, AUTOSAR COM's mixed mode), *event* (no grid). The *nominal period* is the measured
one rounded to the coarsest of 1, 0.5, 0.1, 0.05, 0.01 ms that it lies within the oscillator
tolerance of (DBC cycle times are whole or half ms: 12.5 ms for an 80 Hz message); the
remaining ratio is the clock skew of the sender against the clock that stamped the trace.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from simdat_vehicle.can.timing_stats import APERIODIC_MAD_FRACTION

SEND_CYCLIC = 'cyclic'
SEND_EVENT = 'event'
SEND_MIXED = 'mixed'

MIN_GRID_FRAMES = 8
"""Fewer frames than this: no grid is fitted (the id is reported as event with few frames)."""
FIRST_SPAN_SLOTS = 32
MIN_OCCUPANCY = 0.5
"""A grid must have a frame in at least this share of its slots (skips are rare)."""
MIXED_MIN_EXTRA = 3
MIXED_MIN_EXTRA_FRACTION = 0.001
"""Extra frames needed for *mixed*: at least 3 and 0.1 % of the frames (a lone duplicate on a
real bus is not a send type)."""
NOMINAL_GRIDS_NS = (1_000_000, 500_000, 100_000, 50_000, 10_000)
NOMINAL_TOLERANCE_PPM = 1000.0
"""Measured period within this of a nominal one: ten times the oscillator limit of the
packaged ECU timing model (100 ppm; crystals are specified to tens of ppm, see
config/ecu_timing.yaml), because the trace is stamped by a logger's clock, which may be off by
as much again (ROAD's benign starts hold a group of ids at -215 ppm against their logger)."""


@dataclass(frozen=True, eq=False)
class GridFit:
    """The transmit grid of one id: t = phase_ns + slot x measured_period_ns (+ jitter).

    ``slot`` is per frame (-1 for an extra frame), ``residual_ns`` the arrival minus the grid
    (per frame, also for extras), ``on_grid`` marks the one frame per occupied slot.
    """

    measured_period_ns: float
    period_se_ns: float
    phase_ns: float
    slot: np.ndarray
    residual_ns: np.ndarray
    on_grid: np.ndarray
    slots_spanned: int

    @property
    def grid_frames(self) -> int:
        """Frames that sit on the grid (one per occupied slot)."""
        return int(np.sum(self.on_grid))

    @property
    def extra_frames(self) -> int:
        """Frames beyond one per slot (event-triggered transmissions)."""
        return int(self.on_grid.shape[0] - self.grid_frames)

    @property
    def skipped_slots(self) -> int:
        """Slots between the first and last frame that have no frame."""
        return int(self.slots_spanned - self.grid_frames)

    def spread(self) -> float:
        """Median |residual - median| of the grid frames as a fraction of the period."""
        r = self.residual_ns[self.on_grid]
        return float(np.median(np.abs(r - np.median(r)))) / self.measured_period_ns


def _line(k: np.ndarray, t: np.ndarray) -> tuple[float, float, float]:
    """LS fit t = a + b k: (a, b, standard error of b)."""
    km, tm = float(k.mean()), float(t.mean())
    dk = k - km
    sxx = float(dk @ dk)
    if sxx <= 0:
        return tm, math.nan, math.inf
    b = float(dk @ (t - tm)) / sxx
    a = tm - b * km
    n = k.shape[0]
    res = t - (a + b * k)
    s2 = float(res @ res) / max(n - 2, 1)
    return a, b, math.sqrt(s2 / sxx)


def _assign(t: np.ndarray, a: float, b: float) -> tuple[np.ndarray, np.ndarray]:
    """Slot of every frame and whether it is the frame nearest the grid in its slot."""
    slot = np.rint((t - a) / b).astype(np.int64)
    dist = np.abs(t - (a + b * slot))
    order = np.lexsort((dist, slot))
    first = np.ones(order.shape[0], bool)
    first[1:] = slot[order][1:] != slot[order][:-1]
    nearest = np.zeros(t.shape[0], bool)
    nearest[order[first]] = True
    return slot, nearest


def fit_grid(time_ns: np.ndarray) -> GridFit | None:
    """The grid of sorted arrival times [ns], or None if there are too few frames."""
    if time_ns.shape[0] < MIN_GRID_FRAMES:
        return None
    t = (time_ns - time_ns[0]).astype(np.float64)
    gaps = np.diff(t)
    b = float(np.median(gaps))
    if not b > 0:
        return None
    a = 0.0
    span = FIRST_SPAN_SLOTS * b
    se = math.inf
    while True:
        inside = t <= span
        slot, nearest = _assign(t[inside], a, b)
        keep = nearest & (np.abs(t[inside] - (a + b * slot)) < 0.35 * b)
        if np.sum(keep) < 3:
            return None
        a, b_new, se = _line(slot[keep].astype(np.float64), t[inside][keep])
        if not b_new > 0:
            return None
        b = b_new
        # Re-centre the phase on the median residual so that one-sided release delays do not
        # push frames over a slot boundary.
        a += float(np.median(t[inside][keep] - (a + b * slot[keep])))
        if span >= t[-1]:
            break
        span *= 2.0
    slot, nearest = _assign(t, a, b)
    # Final line on the core frames only: late overruns (a few % of the frames, up to tens of
    # jitter widths late) would tilt a least-squares line by more than the jitter is wide.
    r = t - (a + b * slot)
    med = float(np.median(r[nearest]))
    robust = 1.4826 * float(np.median(np.abs(r[nearest] - med)))
    core = nearest & (np.abs(r - med) <= max(3.0 * robust, 1.0))
    if np.sum(core) >= 3:
        a_core, b_core, se_core = _line(slot[core].astype(np.float64), t[core])
        if b_core > 0:
            a, b, se = a_core, b_core, se_core
            slot, nearest = _assign(t, a, b)
    residual = t - (a + b * slot)
    grid_slots = slot[nearest]
    spanned = int(grid_slots.max() - grid_slots.min() + 1)
    return GridFit(b, se, a + float(time_ns[0]), np.where(nearest, slot, -1), residual, nearest,
                   spanned)


def nominal_period_ns(measured_ns: float, se_ns: float) -> tuple[int, bool]:
    """(nominal period [ns], whether it lies on a grid within tolerance)."""
    for step in NOMINAL_GRIDS_NS:
        candidate = round(measured_ns / step) * step
        if candidate <= 0:
            continue
        allowed = NOMINAL_TOLERANCE_PPM * 1e-6 * candidate + 3.0 * se_ns
        if abs(measured_ns - candidate) <= allowed:
            return int(candidate), True
    return int(round(measured_ns)), False


def send_type(grid: GridFit | None) -> str:
    """SEND_CYCLIC, SEND_MIXED or SEND_EVENT from a grid fit (None: event)."""
    if grid is None:
        return SEND_EVENT
    if grid.spread() > APERIODIC_MAD_FRACTION:
        return SEND_EVENT
    if grid.grid_frames < MIN_OCCUPANCY * grid.slots_spanned:
        return SEND_EVENT
    n = grid.on_grid.shape[0]
    if grid.extra_frames >= max(MIXED_MIN_EXTRA, MIXED_MIN_EXTRA_FRACTION * n):
        return SEND_MIXED
    return SEND_CYCLIC
