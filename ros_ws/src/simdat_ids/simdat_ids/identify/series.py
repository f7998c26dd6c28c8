"""Signal time series in SI units from a FrameBatch, and sampling one series at another's
instants (the latest sample not older than an age limit)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from simdat_ids.detection.frames import FrameBatch
from simdat_ids.detection.signals import SignalSpec, decode


@dataclass(frozen=True)
class Series:
    """One signal: frame times [ns] and values in SI units (rad/s, m/s, Pa, ...)."""

    name: str
    time_ns: np.ndarray
    value: np.ndarray
    lsb_si: float
    """One raw step in SI units (the quantisation)."""

    def __len__(self) -> int:
        return int(self.time_ns.shape[0])


def series(batch: FrameBatch, spec: SignalSpec, name: str) -> Series:
    """The values of ``spec`` in ``batch``, in SI units, in bus order."""
    rows, values = decode(batch, spec)
    factor = spec.si_factor
    return Series(name, batch.time_ns[rows], values * factor, abs(spec.scale) * factor)


def sample_at(s: Series, time_ns: np.ndarray, max_age_ns: int) -> tuple[np.ndarray, np.ndarray]:
    """Values of ``s`` as of each instant (latest sample at or before it) and whether that
    sample is at most ``max_age_ns`` old."""
    if len(s) == 0:
        return np.zeros(time_ns.shape[0]), np.zeros(time_ns.shape[0], bool)
    j = np.searchsorted(s.time_ns, time_ns, side='right') - 1
    ok = j >= 0
    j = np.clip(j, 0, len(s) - 1)
    ok &= (time_ns - s.time_ns[j]) <= max_age_ns
    return s.value[j], ok


def mean_at(parts: list[Series], time_ns: np.ndarray, max_age_ns: int
            ) -> tuple[np.ndarray, np.ndarray]:
    """Mean of several series at each instant, and whether all were fresh."""
    total = np.zeros(time_ns.shape[0])
    fresh = np.ones(time_ns.shape[0], bool)
    for s in parts:
        v, ok = sample_at(s, time_ns, max_age_ns)
        total += v
        fresh &= ok
    return total / max(len(parts), 1), fresh
