"""Trained signal ranges bound declared states only (range_rule.declared_states), and span
the states the DBC names: a drive whose training part is parked (speed 0, selector in P) is
not flagged for driving off in R, while a selector value neither training nor the DBC's value
table knows still is."""

from __future__ import annotations

import warnings

import numpy as np

from simdat_ids.detection.detector import Detector
from simdat_ids.detection.frames import FrameBatch
from simdat_ids.detection.ids_client import packaged
from simdat_ids.detection.model import calibrate
from simdat_ids.detection.profile import load_profile
from simdat_ids.detection.signals import encode_raw
from simdat_ids.rules.integrity_stream import frame_checksum
from simdat_ids.rules.range_rule import declared_states

PERIOD_NS = 20_000_000


def test_physical_quantities_are_not_bounded_by_training() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')   # the Toyota DBC's PCS_HUD overlap (test_profile)
        profile = load_profile(packaged('rav4_profile.yaml'))
    speed, gear = profile.signals['SPEED.SPEED'], profile.signals['GEAR_PACKET.GEAR']
    assert not declared_states(speed) and declared_states(gear)
    check = next(c for c in profile.integrity if c.message == 'SPEED')

    def frames(start: int, n: int, speed_kmh: float, gear_raw: int) -> FrameBatch:
        times, ids, payloads = [], [], []
        for k in range(n):
            body = encode_raw(bytes(8), speed, round(speed_kmh / speed.scale))
            body = encode_raw(body, check.checksum_spec, frame_checksum(check, body, 8))
            times += [start + k * PERIOD_NS, start + k * PERIOD_NS + 5_000_000]
            ids += [0xB4, 0x3BC]
            payloads += [body, encode_raw(bytes(8), gear, gear_raw)]
        return FrameBatch.from_arrays(times, ids, payloads)

    model = calibrate(frames(0, 300, 0.0, 32), profile)   # parked: speed 0, selector in P
    assert gear.states == (0.0, 1.0, 8.0, 16.0, 32.0)     # VAL_ 956 GEAR: D S N R P
    after = 300 * PERIOD_NS
    details = {a.detail for a in Detector(profile, model).detect(frames(after, 100, 50.0, 16))}
    assert 'SPEED.SPEED outside trained range' not in details
    assert 'GEAR_PACKET.GEAR outside trained range' not in details   # R: a state of the DBC
    assert np.isnan(model.range.signal_low[model.range.signal_names.index('SPEED.SPEED')])
    details = {a.detail for a in Detector(profile, model).detect(frames(after, 100, 50.0, 50))}
    assert 'GEAR_PACKET.GEAR outside trained range' in details       # 50: no state of either
