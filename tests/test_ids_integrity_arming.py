"""Training arms each integrity check: one that fails on the benign training frames of its
message (another checksum algorithm on this car) is disarmed with a warning instead of
alarming on every frame of that id; a check that holds stays armed and catches a tampered
frame, offline and streaming alike, and the model file keeps the decision."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from simdat_ids.detection.alerts import RULE_INTEGRITY
from simdat_ids.detection.detector import Detector, StreamingDetector
from simdat_ids.detection.frames import FrameBatch
from simdat_ids.detection.ids_client import packaged
from simdat_ids.detection.model import Model, calibrate
from simdat_ids.detection.profile import Profile, ProfileWarning, load_profile
from simdat_ids.rules.integrity_stream import frame_checksum

SPEED, GAS_PEDAL = 0x0B4, 0x2C1  # toyota_new_mc_pt: CHECKSUM in byte 7 of both
PERIOD_NS = 20_000_000


@pytest.fixture(scope='module')
def profile() -> Profile:
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')   # the Toyota DBC's PCS_HUD overlap (test_profile)
        return load_profile(packaged('rav4_profile.yaml'))


def _frames(profile: Profile, start_ns: int, n: int, tamper: int = -1) -> FrameBatch:
    """``n`` SPEED frames with Toyota checksums (frame ``tamper`` off by one) and GAS_PEDAL
    frames whose checksum is one more than Toyota's, as a car with another algorithm."""
    checks = {c.frame_key: c for c in profile.integrity}
    rng = np.random.Generator(np.random.PCG64(7))
    times, ids, payloads = [], [], []
    for k in range(n):
        for key, offset in ((SPEED, 1 if k == tamper else 0), (GAS_PEDAL, 1)):
            body = bytes(rng.integers(0, 256, 7).tolist())
            checksum = (frame_checksum(checks[key], body + b'\0', 8) + offset) & 0xFF
            times.append(start_ns + k * PERIOD_NS + (key == GAS_PEDAL) * 1_000_000)
            ids.append(key)
            payloads.append(body + bytes([checksum]))
    return FrameBatch.from_arrays(times, ids, payloads)


def test_a_check_that_fails_on_benign_frames_is_disarmed(profile: Profile) -> None:
    train = _frames(profile, 0, 200)
    with pytest.warns(ProfileWarning, match='integrity check GAS_PEDAL checksum fails on 200 '
                                            'of 200 benign training frames'):
        model = calibrate(train, profile)
    got = model.integrity
    assert got is not None
    armed = dict(zip(got.names, got.armed, strict=True))
    assert armed['SPEED checksum'] and not armed['GAS_PEDAL checksum']
    judged = dict(zip(got.names, got.frames, strict=True))
    assert judged['SPEED checksum'] == judged['GAS_PEDAL checksum'] == 200
    # Messages the training frames lack keep the profile's word: armed, 0 frames judged.
    assert armed['EPS_STATUS checksum'] and judged['EPS_STATUS checksum'] == 0
    assert Model.from_json_bytes(model.to_json_bytes()).integrity == got

    scored = _frames(profile, 200 * PERIOD_NS, 100, tamper=40)
    offline = [a for a in Detector(profile, model).detect(scored) if a.rule == RULE_INTEGRITY]
    stream = StreamingDetector(Detector(profile, model))
    online = [a for k in range(0, len(scored), 10)
              for a in stream.feed_batch(scored.take(np.arange(k, min(k + 10, len(scored)))))
              if a.rule == RULE_INTEGRITY]
    # Only the tampered SPEED frame; none of the 100 GAS_PEDAL frames of the other algorithm.
    assert [(a.arbitration_id, a.frame_index) for a in offline] == [(SPEED, 80)]
    assert [(a.arbitration_id, a.frame_index, a.detail) for a in online] == [
        (a.arbitration_id, a.frame_index, a.detail) for a in offline]


def test_without_a_model_every_check_runs(profile: Profile) -> None:
    # A model from before the arming (no integrity part) runs every check, as it did.
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')
        model = calibrate(_frames(profile, 0, 50), profile)
    old = Model(model.provenance, model.periodicity, model.range, model.burst,
                model.kinematic, model.secoc, model.clock_offset)
    assert b'"integrity"' not in old.to_json_bytes()
    alerts = [a for a in Detector(profile, old).detect(_frames(profile, 0, 50))
              if a.rule == RULE_INTEGRITY]
    assert {a.arbitration_id for a in alerts} == {GAS_PEDAL} and len(alerts) == 50
