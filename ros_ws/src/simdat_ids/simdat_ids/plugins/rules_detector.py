"""The built-in physics-aware rules as a plug-in detector (entry point ``rules``).

Wraps :class:`~simdat_ids.detection.detector.StreamingDetector` (periodicity / clock offset,
range, burst, kinematic, integrity and SecOC rules) and
:class:`~simdat_ids.detection.detector.SilenceMonitor` (ids that stop). The lockstep ``ids``
client runs exactly this, so its recorded alerts are those of the plug-in.
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from pathlib import Path

from simdat_ids.detection.detector import Detector, SilenceMonitor, StreamingDetector
from simdat_ids.detection.frames import FrameBatch
from simdat_ids.detection.model import Model
from simdat_ids.detection.profile import Profile, load_profile
from simdat_ids.detection.training import Segment, calibrate_segments
from simdat_ids.plugins.interface import DetectorAlert
from simdat_ids.rules.secoc_rule import SecOcContext
from simdat_vehicle.can.secoc import DEFAULT_TEST_KEY
from simdat_vehicle.protocol.step import DEFAULT_TICK_PERIOD_NS

DEFAULT_MODEL = 'sim_model.json'
DEFAULT_PROFILE = 'simdat_profile.yaml'


def packaged(name: str) -> Path:
    """A file shipped in simdat_ids/config/."""
    from importlib import resources

    return Path(str(resources.files('simdat_ids').joinpath('config', name)))


def _segment(batch: FrameBatch, k: int) -> Segment:
    digest = hashlib.sha256()
    for column in (batch.time_ns, batch.arbitration_id, batch.dlc, batch.data):
        digest.update(column.tobytes())
    return Segment(batch, f'segment {k}', digest.hexdigest())


class RulesDetector:
    """The built-in rules: ``profile`` / ``model`` (objects or file paths; default the packaged
    simdat_profile.yaml / sim_model.json) and the SecOC key (bytes or 32 hex digits)."""

    def __init__(self, profile: Profile | str | None = None, model: Model | str | None = None,
                 secoc_key: bytes | str | None = None) -> None:
        if profile is None or isinstance(profile, str):
            profile = load_profile(packaged(DEFAULT_PROFILE) if profile is None else profile)
        if model is None or isinstance(model, str):
            model = Model.load(packaged(DEFAULT_MODEL) if model is None else model)
        if isinstance(secoc_key, str):
            secoc_key = bytes.fromhex(secoc_key)
        self.profile = profile
        self.model = model
        self.secoc_key = DEFAULT_TEST_KEY if secoc_key is None else secoc_key
        self.last_scores = None  # the rules flag; their residuals have per-rule units
        self.reset(0, DEFAULT_TICK_PERIOD_NS)

    def fit(self, segments: Sequence[FrameBatch]) -> None:
        """Calibrate every rule on the benign segments (none: keep the model given)."""
        kept = [b for b in segments if len(b)]
        if kept:
            self.model = calibrate_segments([_segment(b, k) for k, b in enumerate(kept)],
                                            self.profile)
            self.reset(self._seed, self.tick_period_ns)

    def reset(self, seed: int, tick_period_ns: int) -> None:
        """A fresh streaming detector for the seed (SecOC freshness) and tick period [ns]."""
        self._seed = seed
        self.tick_period_ns = tick_period_ns
        context = SecOcContext(seed, self.secoc_key, tick_period_ns,
                               self.profile.secoc_window_ticks)
        self._stream = StreamingDetector(Detector(self.profile, self.model, context))
        self._silence = SilenceMonitor(self.model, tick_period_ns)
        self._fed = 0

    def feed(self, frames: FrameBatch, tick: int) -> list[DetectorAlert]:
        """The rules on the frames of ``tick``, then the ids silent at the tick's end."""
        first = self._fed
        # A clock-offset grid that closes a block may alert on frames of earlier ticks: those
        # are named by bus time and id, frame -1 (they are not rows of this batch).
        out = [DetectorAlert(a.arbitration_id, a.time_ns, a.residual, a.threshold,
                             max(a.frame_index - first, -1), a.rule, a.severity, a.detail)
               for a in self._stream.feed_batch(frames)]
        self._fed += len(frames)
        if len(frames):
            self._silence.observe(frames)
        now_ns = (tick + 1) * self.tick_period_ns
        out.extend(DetectorAlert(a.arbitration_id, a.time_ns, a.residual, a.threshold, -1,
                                 a.rule, a.severity, a.detail)
                   for a in self._silence.check(now_ns))
        return out

    def flush(self) -> list[DetectorAlert]:
        """End of an offline stream: alerts still waiting for the last clock-offset block."""
        return [DetectorAlert(a.arbitration_id, a.time_ns, a.residual, a.threshold, -1, a.rule,
                              a.severity, a.detail) for a in self._stream.flush()]
