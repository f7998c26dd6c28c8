"""The plug-in contract every detector keeps, in the lockstep loop and offline.

A detector is a class; the scenario (``ids: {detector: ...}``) or ``simdat ids benchmark``
names it by entry point (group ``simdat.ids``) or as ``module:Class``. Its life in one run::

    detector = Cls(**params)                 # params: the scenario entry's `params:` mapping
    detector.fit(segments)                   # benign training frames, once, before any feed
    detector.reset(seed, tick_period_ns)     # start of a run (tick 0); keeps what fit learned
    alerts = detector.feed(frames, tick)     # every tick, frames in bus order -> alerts

``frames`` is a :class:`~simdat_ids.detection.frames.FrameBatch` (bus times [ns], ids, DLC,
payload bytes; never the ground-truth sender). ``fit`` receives one batch per benign
recording (a run, or a capture's benign start), each in time order; it may be empty (then the
detector keeps its own defaults). ``feed`` gets the frames the bus delivered during ``tick``
(simulated, ``tick * tick_period_ns`` .. ``(tick + 1) * tick_period_ns``) and returns
:class:`DetectorAlert` records in frame order.

Determinism is the contract: the alerts must depend only on the constructor parameters, the
fitted frames, the seed and the frames fed so far (no wall clock, no global RNG: draw from
``component_seed_sequence(seed, name)``, no set/dict iteration order in what is returned).

Optionally a detector sets ``last_scores`` after each feed: a float64 array, one score per fed
frame (higher = more suspicious), used for ROC/PR curves (without it, offline scoring uses its
flags); and has ``flush() -> alerts``, called once at the end of an offline stream (``simdat
ids benchmark``) and in the loop after the feed of the run's last planned tick (the request's
``last_tick``; an aborted run ends without it), for alerts a detector can only give later.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

from simdat_ids.detection.alerts import SEVERITY_MEDIUM
from simdat_ids.detection.frames import FrameBatch


@dataclass(frozen=True, slots=True)
class DetectorAlert:
    """One alert of a plug-in detector.

    ``score`` and ``threshold`` are in the detector's own unit (named in ``detail``); the alert
    means score exceeded threshold. ``frame`` is the alerted row of the batch given to
    ``feed``; -1 for an alert that is not on a row of this batch: on a frame fed earlier
    (named by ``time_ns`` and ``arbitration_id``) or on no single frame (an id that went
    silent: ``time_ns`` is when that was noticed). ``rule`` is the
    detector's own code (0-255), ``severity`` a ``SEVERITY_*`` constant.
    """

    arbitration_id: int
    time_ns: int
    score: float
    threshold: float
    frame: int = -1
    rule: int = 0
    severity: int = SEVERITY_MEDIUM
    detail: str = ''

    @staticmethod
    def on_frame(frames: FrameBatch, row: int, score: float, threshold: float, rule: int = 0,
                 severity: int = SEVERITY_MEDIUM, detail: str = '') -> DetectorAlert:
        """The alert on row ``row`` of ``frames`` (its id and bus time [ns] filled in)."""
        return DetectorAlert(int(frames.arbitration_id[row]), int(frames.time_ns[row]),
                             float(score), float(threshold), int(row), rule, severity, detail)


@runtime_checkable
class IdsDetector(Protocol):
    """What a plug-in detector class provides (see the module docstring for the order)."""

    def fit(self, segments: Sequence[FrameBatch]) -> None:
        """Learn from benign frames, one batch per recording (possibly none)."""

    def reset(self, seed: int, tick_period_ns: int) -> None:
        """Start a run: clear streaming state, keep what ``fit`` learned."""

    def feed(self, frames: FrameBatch, tick: int) -> Sequence[DetectorAlert]:
        """Frames delivered during ``tick`` in bus order -> their alerts, in frame order."""
