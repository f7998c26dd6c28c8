"""The IDS facade: offline vectorised detection and an incremental streaming front end.

Every rule decides about frame i from: the previous frame of each id, the latest value of each
signal, and the frames of the last burst windows. The streaming detector therefore keeps just
that context between ticks and runs the offline path on context + new frames, which makes it
give the same alerts as one offline pass over the whole stream.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from simdat_ids.alerts import Alert, AlertColumns, to_alerts
from simdat_ids.frames import FrameBatch, last_index_per_key
from simdat_ids.model import Model
from simdat_ids.profile import Profile
from simdat_ids.rules import burst, kinematic, periodicity, range_rule
from simdat_ids.rules.features import Features
from simdat_vehicle.can_frame import CanFrame

# Context kept by the streaming detector, in burst windows: a frame of the window needs its
# own predecessor (within one more window) to know whether it is novel.
CONTEXT_WINDOWS = 3


class Detector:
    def __init__(self, profile: Profile, model: Model) -> None:
        self.profile = profile
        self.model = model

    def detect_columns(self, batch: FrameBatch) -> list[AlertColumns]:
        """Alerts of every rule as arrays (the fast path used by evaluation)."""
        feat = Features.of(batch)
        return [
            periodicity.check(feat, self.model.periodicity),
            range_rule.check(feat, self.model.range, self.profile),
            burst.check(feat, self.model.burst),
            kinematic.check(feat, self.model.kinematic, self.profile),
        ]

    def detect(self, batch: FrameBatch) -> list[Alert]:
        """Alerts sorted by (frame index, rule, detail); frame_index indexes ``batch``."""
        return to_alerts(self.detect_columns(batch), batch.time_ns, batch.arbitration_id)


class StreamingDetector:
    """Tick-by-tick front end for the lockstep node; frame indices count from the first feed."""

    def __init__(self, detector: Detector) -> None:
        self.detector = detector
        self._context = FrameBatch.empty()
        self._next_index = 0
        self._context_ns = int(
            round(CONTEXT_WINDOWS * detector.model.burst.window_s * 1e9)
        )
        self.tick = -1

    def feed(self, frames: Sequence[CanFrame], tick: int) -> list[Alert]:
        """Frames the bus delivered during ``tick``, in bus order; returns their alerts."""
        self.tick = tick
        return self.feed_batch(FrameBatch.from_frames(frames))

    def feed_batch(self, batch: FrameBatch) -> list[Alert]:
        if len(batch) == 0:
            return []
        n_ctx = len(self._context)
        ext = FrameBatch.concat([self._context, batch])
        columns = self.detector.detect_columns(ext)
        new_cols = []
        for col in columns:
            keep = col.frame_index >= n_ctx
            new_cols.append(
                AlertColumns(
                    col.rule, col.frame_index[keep] - n_ctx, col.residual[keep],
                    col.threshold[keep], col.severity[keep], col.detail_code[keep], col.details,
                )
            )
        alerts = to_alerts(new_cols, batch.time_ns, batch.arbitration_id, self._next_index)
        self._next_index += len(batch)
        end_ns = int(np.max(ext.time_ns))
        recent = np.nonzero(ext.time_ns > end_ns - self._context_ns)[0]
        keep = np.union1d(last_index_per_key(ext.key), recent)
        self._context = ext.take(keep)
        return alerts
