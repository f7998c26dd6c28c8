"""The IDS facade: offline vectorised detection and an incremental streaming front end.

Every rule decides about frame i from: the previous frame of each id, the latest value of each
signal, the frames of the last burst window (and the engine-coupling's wheel-acceleration
window), the engine-coupling gear tracker's state and the clock-offset grid tracker's state.
The streaming detector keeps just that between ticks: the last frame of every id, the frames
of the last lookback window and their predecessors (``StreamingDetector`` below), and the two
trackers' states, so the same rule code over context + new frames gives the alerts of one
offline pass over the whole stream (tests/test_ids_stream_equality.py).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from simdat_ids.detection import frame_stream
from simdat_ids.detection.alerts import SEVERITY_HIGH, Alert, AlertColumns, to_alerts
from simdat_ids.detection.frame_stream import FrameStream
from simdat_ids.detection.frames import FrameBatch, last_index_per_key
from simdat_ids.detection.model import Model
from simdat_ids.detection.profile import Profile
from simdat_ids.rules import burst, clock_offset, integrity, kinematic, periodicity, range_rule
from simdat_ids.rules.clock_offset import GridAlerts, GridTracker
from simdat_ids.rules.features import Features
from simdat_ids.rules.gear_tracker import TrackerState
from simdat_ids.rules.secoc_rule import SecOcChecker, SecOcContext
from simdat_vehicle.can.frame import CanFrame

# The engine coupling's wheel acceleration looks back max(2 x sample_skew_s, this) [s]
# (rules/gear_tracker.py engine_events).
MIN_ACCEL_WINDOW_S = 0.02


class Detector:
    """Offline detection; ``secoc`` (seed, key, tick period) enables the SecOC rule."""

    def __init__(self, profile: Profile, model: Model, secoc: SecOcContext | None = None
                 ) -> None:
        self.profile = profile
        self.model = model
        self.secoc = secoc

    def secoc_checker(self) -> SecOcChecker | None:
        """The SecOC checker of the profile's secured messages, None without SecOC context."""
        if self.secoc is None or not self.profile.secoc_messages:
            return None
        return SecOcChecker(self.profile.secoc_messages, self.model.secoc, self.secoc)

    def detect_columns(self, batch: FrameBatch, with_secoc: bool = True) -> list[AlertColumns]:
        """Alerts of every rule as arrays (the fast path used by evaluation)."""
        return self.detect_columns_stateful(batch, TrackerState(), 0, with_secoc)[0]

    @property
    def clock_grid(self) -> bool:
        """Whether periodicity is judged on clock-offset grids (else inter-arrival times)."""
        return (self.model.clock_offset is not None
                and self.profile.fit.periodicity == 'clock_offset')

    def detect_columns_stateful(
        self, batch: FrameBatch, tracker: TrackerState, first_row: int, with_secoc: bool = True
    ) -> tuple[list[AlertColumns], TrackerState]:
        """As detect_columns, with the gear tracker resumed from ``tracker`` at ``first_row``
        (rows before it are context already seen); returns the tracker's end state. The
        clock-offset grids start afresh here (``StreamingDetector`` carries them)."""
        columns, tracker, _ = self.rule_columns(Features.of(batch), tracker, first_row)
        checker = self.secoc_checker() if with_secoc else None
        if checker is not None:
            columns.append(checker.check(batch))
        return columns, tracker

    def rule_columns(self, feat: Features, tracker: TrackerState, first_row: int,
                     grid: GridTracker | None = None, index_offset: int = 0
                     ) -> tuple[list[AlertColumns], TrackerState, list[GridAlerts]]:
        """Every rule but SecOC on ``feat`` (rows before ``first_row`` are context already
        seen): alert columns by row, the gear tracker's end state and, when ``grid`` carries
        the clock-offset grids, the grid alerts it decided (frames referenced by stream index
        = row - first_row + ``index_offset``; an earlier frame's alert may come late)."""
        kin, tracker = kinematic.check_stateful(feat, self.model.kinematic, self.profile,
                                                tracker, first_row)
        grids: list[GridAlerts] = []
        novelty = (range_rule.frame_novelty(feat, self.model.range)
                   if grid is not None or self.clock_grid else None)
        if grid is not None:
            timing, grids = clock_offset.grid_tracker_alerts(grid, feat, first_row,
                                                             index_offset, finish=False,
                                                             novelty=novelty)
        elif self.clock_grid:
            assert self.model.clock_offset is not None
            timing = clock_offset.check(feat, self.model.clock_offset, novelty)
        else:
            timing = periodicity.check(feat, self.model.periodicity)
        columns = [
            timing,
            range_rule.check(feat, self.model.range, self.profile, self.model.periodicity),
            burst.check(feat, self.model.burst, self.model.periodicity, self.profile.fit.tail),
            kin,
        ]
        if self.profile.integrity:
            columns.append(integrity.check(feat, self.profile, self.model.integrity))
        return columns, tracker, grids

    def detect(self, batch: FrameBatch) -> list[Alert]:
        """Alerts sorted by (frame index, rule, detail); frame_index indexes ``batch``."""
        return to_alerts(self.detect_columns(batch), batch.time_ns, batch.arbitration_id)


class StreamingDetector:
    """Tick-by-tick front end for the lockstep node; frame indices count from the first feed.

    Each feed returns the alerts of the new frames, plus, with clock-offset periodicity,
    alerts of earlier frames whose id acquired its grid in a block that has just closed
    (``flush`` closes the last block at the end of a stream). By default the rules run frame
    by frame over per-id state (``frame_stream.FrameStream``, for every rule set it
    ``supports``); ``per_frame=False`` runs the vectorised rules on the context kept from
    earlier feeds plus the new frames instead (the reference path, and faster for feeds of
    thousands of frames).
    """

    def __init__(self, detector: Detector, per_frame: bool = True) -> None:
        self.detector = detector
        self._context = FrameBatch.empty()  # times: the monotone envelope (Features.time_ns)
        self._next_index = 0
        model, eng = detector.model, detector.profile.engine
        lookback_s = model.burst.window_s
        if eng is not None:
            lookback_s = max(lookback_s, 2 * eng.sample_skew_s, MIN_ACCEL_WINDOW_S)
        self._lookback_ns = int(round(lookback_s * 1e9)) + 1
        self.tick = -1
        self.last_batch = FrameBatch.empty()
        self._tracker = TrackerState()
        self._grid = (GridTracker(model.clock_offset) if detector.clock_grid
                      and model.clock_offset is not None else None)
        # The SecOC verifier is sequential: it sees every frame exactly once, never context.
        self._secoc = detector.secoc_checker()
        self._frames = (FrameStream(detector, self._secoc, self._grid)
                        if per_frame and frame_stream.supports(detector) else None)

    def feed(self, frames: Sequence[CanFrame], tick: int) -> list[Alert]:
        """Frames the bus delivered during ``tick``, in bus order; returns their alerts."""
        self.tick = tick
        self.last_batch = FrameBatch.from_frames(frames)
        return self.feed_batch(self.last_batch)

    def feed_batch(self, batch: FrameBatch) -> list[Alert]:
        """Detect on a batch of new frames, with the context kept from earlier batches."""
        if len(batch) == 0:
            return []
        if self._frames is not None:
            alerts, grids = self._frames.feed(batch, self._next_index)
            self._next_index += len(batch)
            return _merged(alerts, grids) if any(len(g.columns) for g in grids) else alerts
        n_ctx = len(self._context)
        ext = FrameBatch.concat([self._context, batch])
        feat = Features.of(ext)
        columns, self._tracker, grids = self.detector.rule_columns(
            feat, self._tracker, n_ctx, self._grid, self._next_index)
        new_cols = []
        for col in columns:
            keep = col.frame_index >= n_ctx
            new_cols.append(
                AlertColumns(
                    col.rule, col.frame_index[keep] - n_ctx, col.residual[keep],
                    col.threshold[keep], col.severity[keep], col.detail_code[keep], col.details,
                )
            )
        if self._secoc is not None:
            new_cols.append(self._secoc.check(batch))
        alerts = to_alerts(new_cols, batch.time_ns, batch.arbitration_id, self._next_index)
        if grids:
            alerts = _merged(alerts, grids)
        self._next_index += len(batch)
        self._context = self._kept(ext, feat)
        return alerts

    def flush(self) -> list[Alert]:
        """End of the stream: the alerts still waiting for the last clock-offset block."""
        if self._grid is None:
            return []
        return _merged([], [self._grid.finish()])

    def _kept(self, ext: FrameBatch, feat: Features) -> FrameBatch:
        # The last frame of every id, the frames of the lookback window and their
        # predecessors (a windowed frame's novelty needs its gap), times as enveloped.
        t = feat.time_ns
        # The envelope is non-decreasing: the window is a suffix.
        start = int(np.searchsorted(t, int(t[-1]) - self._lookback_ns, side='right'))
        mask = np.zeros(t.shape[0], bool)
        mask[start:] = True
        mask[last_index_per_key(feat.key)] = True
        before = feat.prev[start:]
        mask[before[before >= 0]] = True
        keep = np.nonzero(mask)[0]
        kept = ext.take(keep)
        return FrameBatch(t[keep], kept.arbitration_id, kept.dlc, kept.data, kept.is_extended)


def _merged(alerts: list[Alert], grids: list[GridAlerts]) -> list[Alert]:
    """``alerts`` with the grid tracker's (by stream frame index), sorted as to_alerts does."""
    out = list(alerts)
    for grid in grids:
        cols = grid.columns
        ref, time_ns, ids = grid.ref.tolist(), grid.time_ns.tolist(), grid.arbitration_id.tolist()
        for p, r, t, sev, c in zip(cols.frame_index.tolist(), cols.residual.tolist(),
                                   cols.threshold.tolist(), cols.severity.tolist(),
                                   cols.detail_code.tolist(), strict=True):
            out.append(Alert(cols.rule, ids[p], ref[p], time_ns[p], r, t, sev, cols.details[c]))
    out.sort(key=lambda a: (a.frame_index, a.rule, a.detail))
    return out


class SilenceMonitor:
    """Periodic ids that stopped (suspension, bus-off): one alert per outage per id.

    An id seen in this stream is missing at ``now`` when its silence exceeds the learned
    period + late tolerance + one tick (``now`` is only known at tick boundaries).
    """

    DETAIL = 'frames missing [s]'

    def __init__(self, model: Model, tick_period_ns: int) -> None:
        per = model.periodicity
        self._limit_ns = {
            int(k): int(round((p + late) * 1e9)) + tick_period_ns
            for k, p, late, ok in zip(per.keys.tolist(), per.period_s.tolist(),
                                      per.late_tol_s.tolist(), per.periodic.tolist(), strict=True)
            if ok
        }
        self._last_ns: dict[int, int] = {}
        self._reported: set[int] = set()

    def observe(self, batch: FrameBatch) -> None:
        """Note the last frame time of every id in batch."""
        last, reported = self._last_ns, self._reported
        times, keys, _, _ = batch.py_columns
        for k, t in zip(keys, times, strict=True):
            last[k] = t  # bus order: the last one wins
            reported.discard(k)

    def check(self, now_ns: int) -> list[Alert]:
        """Alerts for periodic ids silent for longer than their tolerance at now_ns [ns]."""
        out = []
        for key in sorted(self._last_ns):
            limit = self._limit_ns.get(key)
            silence = now_ns - self._last_ns[key]
            if limit is None or key in self._reported or silence <= limit:
                continue
            self._reported.add(key)
            out.append(Alert(periodicity.RULE_PERIODICITY, key & 0x1FFFFFFF, -1, now_ns,
                             silence * 1e-9, limit * 1e-9, SEVERITY_HIGH, self.DETAIL))
        return out
