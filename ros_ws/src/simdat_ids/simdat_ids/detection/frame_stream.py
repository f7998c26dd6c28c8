"""The streaming IDS frame by frame: every rule's per-frame path over per-id state.

A tick brings about ten frames in the loop, where the vectorised rules' fixed cost per call
(hundreds of small numpy calls over the kept context) dominates. ``FrameStream`` instead
keeps, between frames: the last frame of every id (with its decoded signals), the latest
value of every signal, the sliding-window frame times of the burst rule, the wheel history of
the engine coupling's acceleration window, the gear tracker's state and the clock-offset
grids (``GridTracker``, fed the batch's periodic frames). Each rule's per-frame path lives
beside its vectorised one (``rules/*_stream.py``) and computes the same floats, so the alerts
are those of one offline ``Detector`` pass (tests/test_ids_stream_equality.py,
ros_ws/src/simdat_ids/test/test_frame_stream.py).
"""

from __future__ import annotations

from dataclasses import fields
from typing import TYPE_CHECKING

import numpy as np

from simdat_ids.detection.alerts import RULE_SECOC, Alert
from simdat_ids.detection.frames import FrameBatch
from simdat_ids.rules.burst_stream import BurstStream
from simdat_ids.rules.clock_offset import GridAlerts, GridTracker
from simdat_ids.rules.frame_view import FrameView, ScalarSignal
from simdat_ids.rules.integrity_stream import IntegrityStream
from simdat_ids.rules.kinematic_stream import KinematicStream, Latest
from simdat_ids.rules.periodicity_stream import AlertRow, PeriodicityStream
from simdat_ids.rules.range_rule import batch_novelty
from simdat_ids.rules.range_stream import RangeStream
from simdat_ids.rules.secoc_rule import SecOcChecker

if TYPE_CHECKING:  # detector.py imports this module
    from simdat_ids.detection.detector import Detector


def supports(detector: Detector) -> bool:
    """Whether every rule ``detector`` runs has a per-frame path here (else the streaming
    detector keeps the vectorised one): a kinematic model part this module does not know
    (a field beyond the tolerances and the shift cause it reads, set) has none."""
    kin = detector.model.kinematic
    known = {'engine_tol_radps', 'group_tol', 'rate_tol', 'shift_cause'}
    return all(getattr(kin, f.name) in (None, {}, ()) for f in fields(kin)
               if f.name not in known)


class FrameStream:
    """Every rule of ``detector`` frame by frame; ``secoc`` the run's SecOC verifier (or None)
    and ``grid`` the clock-offset grids (None: inter-arrival periodicity)."""

    def __init__(self, detector: Detector, secoc: SecOcChecker | None,
                 grid: GridTracker | None) -> None:
        profile, model = detector.profile, detector.model
        signals = {name: ScalarSignal(name, spec) for name, spec in profile.signals.items()}
        by_key: dict[int, list[ScalarSignal]] = {}
        for sig in signals.values():
            by_key.setdefault(sig.spec.frame_key, []).append(sig)
        self._signals = by_key
        self._last: dict[int, FrameView] = {}
        self._env: int | None = None  # the monotone envelope of the times so far [ns]
        self._grid = grid
        self._range_model = model.range
        if grid is not None:
            clock = grid.model
            self._clock = {k: c for c, k in enumerate(clock.keys.tolist())}
            self._clock_periodic = clock.periodic.tolist()
            self._timing = PeriodicityStream(model.periodicity, self._clock, gaps=False)
        else:
            known = {k: c for c, k in enumerate(model.periodicity.keys.tolist())}
            self._timing = PeriodicityStream(model.periodicity, known, gaps=True)
        self._range = RangeStream(model.range, profile, model.periodicity, signals)
        self._burst = BurstStream(model.burst, model.periodicity, profile.fit.tail)
        self._latest = Latest()
        self._kinematic = KinematicStream(model.kinematic, profile, signals, self._latest)
        self._integrity = (IntegrityStream(profile, model.integrity) if profile.integrity
                           else None)
        self._secoc = secoc
        self._secured = frozenset(secoc.messages) if secoc is not None else frozenset()

    def feed(self, batch: FrameBatch, index_offset: int) -> tuple[list[Alert], list[GridAlerts]]:
        """The alerts of a batch of new frames (frame index = row + ``index_offset``) and, with
        clock-offset grids, the grid alerts decided now (an earlier frame's may come late)."""
        n = len(batch)
        times, keys, dlcs, raw = batch.py_columns
        out: list[AlertRow] = []
        last, signals, latest = self._last, self._signals, self._latest.values
        timing, rng, burst, kin = self._timing, self._range, self._burst, self._kinematic
        integrity, secoc, secured = self._integrity, self._secoc, self._secured
        grid_rows: list[int] = []
        grid_env: list[int] = []
        grid = self._grid is not None
        clock, clock_periodic = (self._clock, self._clock_periodic) if grid else ({}, [])
        with_integrity = integrity is not None
        kin.begin_batch()
        env = self._env
        if env is None:
            env = times[0] if n else 0
        for row in range(n):
            t, key, dlc = times[row], keys[row], dlcs[row]
            if t > env:
                env = t
            f = FrameView(row, key, env, dlc, raw[8 * row: 8 * row + 8], last.get(key))
            sigs = signals.get(key)
            if sigs is not None:
                f.decode(sigs)
                for name, value in f.phys.items():
                    latest[name] = (env, value)
            timing.frame(f, out)
            if grid:
                c = clock.get(key, -1)
                if c >= 0 and clock_periodic[c]:
                    grid_rows.append(row)
                    grid_env.append(env)
            rng.frame(f, out)
            burst.frame(f, out)
            kin.frame(f, out)
            if with_integrity:
                integrity.frame(f, out)  # type: ignore[union-attr]
            if key in secured:
                assert secoc is not None
                got = secoc.check_frame(key, f.data[:dlc], t)
                if got is not None:
                    out.append((row, RULE_SECOC, got[1], 1.0, 0.0, got[0]))
            f.prev = None  # only the last frame of an id is kept
            last[key] = f
        if n:
            self._env = env
        kin.end_batch(out)
        ids = batch.arbitration_id
        alerts = [Alert(rule, int(ids[row]), row + index_offset, times[row], residual,
                        threshold, severity, detail)
                  for row, rule, detail, residual, threshold, severity in out]
        alerts.sort(key=lambda a: (a.frame_index, a.rule, a.detail))
        grids = []
        if self._grid is not None:
            sel = np.array(grid_rows, np.int64)
            code = np.array([self._clock[keys[r]] for r in grid_rows], np.int64)
            # Of two frames in one slot the more novel is the extra (rules/clock_offset.py).
            novelty = batch_novelty(batch.key[sel], batch.data[sel], self._range_model)
            grids.append(self._grid.feed(sel + index_offset, code,
                                         np.array(grid_env, np.int64), batch.time_ns[sel],
                                         batch.arbitration_id[sel].astype(np.int64), novelty))
        return alerts, grids
