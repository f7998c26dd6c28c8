"""Entropy-based detector after Müter & Asaj, IEEE IV 2011 ("Entropy-based anomaly detection
for in-vehicle networks").

The paper's observation: in-vehicle traffic is highly regular, so the entropy of what a time
window carries is nearly constant; injection (more of one id: lower entropy), flooding and
fuzzing (many ids: higher) move it. It learns the entropy of benign windows and flags
windows whose entropy leaves the learned band.

Here: the Shannon entropy [bit] of the CAN-id distribution of the frames in a sliding window
of ``window_s`` seconds ending at each tick's end. Fitted on the benign segments (``fit``):
the mean ``mu`` over every full window and the threshold = ``margin`` times the largest
benign deviation ``|H - mu|`` (``margin`` = 1: no alert on training traffic). Every frame of
a tick gets the score ``|H - mu|`` of the window that ends with it, and is flagged when the
score exceeds the threshold (a window detector: it cannot tell which frame of the window is
the attacker's). ``window_s`` and ``margin`` are chosen without data; the paper evaluates
several window lengths of this order.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from simdat_ids.detection.alerts import SEVERITY_MEDIUM
from simdat_ids.detection.frames import FrameBatch
from simdat_ids.plugins.interface import DetectorAlert
from simdat_vehicle.protocol.step import DEFAULT_TICK_PERIOD_NS

RULE_ENTROPY = 0


def id_entropy_bits(keys: np.ndarray) -> float:
    """Shannon entropy [bit] of the id distribution of ``keys`` (0 for none)."""
    if keys.shape[0] == 0:
        return 0.0
    _, counts = np.unique(keys, return_counts=True)
    p = counts / keys.shape[0]
    return float(-np.sum(p * np.log2(p)))


class _Window:
    """The frames of the last window_s seconds: their bus times [ns] and id keys."""

    def __init__(self, window_ns: int) -> None:
        self.window_ns = window_ns
        self.time_ns = np.zeros(0, np.int64)
        self.key = np.zeros(0, np.int64)
        self.start_ns: int | None = None

    def push(self, frames: FrameBatch, end_ns: int) -> tuple[float, bool]:
        """Add a tick's frames; the entropy [bit] of (end_ns - window, end_ns] and whether the
        window is full (the stream has lasted a whole window)."""
        if self.start_ns is None and len(frames):
            self.start_ns = int(frames.time_ns[0])
        t = np.concatenate([self.time_ns, frames.time_ns])
        k = np.concatenate([self.key, frames.key])
        keep = t > end_ns - self.window_ns
        self.time_ns, self.key = t[keep], k[keep]
        full = self.start_ns is not None and end_ns - self.start_ns >= self.window_ns
        return id_entropy_bits(self.key), full


class EntropyDetector:
    """Müter & Asaj 2011: flag windows whose id entropy [bit] leaves the benign band."""

    def __init__(self, window_s: float = 1.0, margin: float = 1.0) -> None:
        if not 0.0 < window_s <= 60.0:
            raise ValueError(f'window_s must be in (0, 60] s, got {window_s}')
        if not margin > 0.0:
            raise ValueError(f'margin must be > 0, got {margin}')
        self.window_ns = round(window_s * 1e9)
        self.margin = float(margin)
        self.mean_bits = 0.0
        self.threshold_bits = float('inf')  # unfitted: never alerts
        self.last_scores: np.ndarray | None = None
        self.reset(0, DEFAULT_TICK_PERIOD_NS)

    def _ticks(self, batch: FrameBatch, tick_period_ns: int) -> list[tuple[int, FrameBatch]]:
        from simdat_ids.plugins.loading import fed_ticks

        return list(fed_ticks(batch, tick_period_ns))

    def fit(self, segments: Sequence[FrameBatch]) -> None:
        """Mean and largest deviation of the full benign windows' entropy [bit]."""
        values = []
        for batch in segments:
            window = _Window(self.window_ns)
            for tick, frames in self._ticks(batch, self._period_ns):
                h, full = window.push(frames, (tick + 1) * self._period_ns)
                if full:
                    values.append(h)
        if values:
            benign = np.asarray(values)
            self.mean_bits = float(np.mean(benign))
            self.threshold_bits = self.margin * float(np.max(np.abs(benign - self.mean_bits)))

    def reset(self, seed: int, tick_period_ns: int) -> None:
        """An empty window (the learned band stays)."""
        del seed  # deterministic without randomness
        self._period_ns = tick_period_ns
        self._window = _Window(self.window_ns)

    def feed(self, frames: FrameBatch, tick: int) -> list[DetectorAlert]:
        """Frames of one tick -> every one of them flagged if the window's entropy is off."""
        h, full = self._window.push(frames, (tick + 1) * self._period_ns)
        score = abs(h - self.mean_bits) if full else 0.0
        self.last_scores = np.full(len(frames), score)
        if not score > self.threshold_bits:
            return []
        return [DetectorAlert.on_frame(frames, i, score, self.threshold_bits, RULE_ENTROPY,
                                       SEVERITY_MEDIUM, f'|H - {self.mean_bits:.3f}| [bit]')
                for i in range(len(frames))]
