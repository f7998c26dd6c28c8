"""The RAV4 profile's wheel-spread floor (kinematic.consistency_groups min_tolerance, from the
car's turning circle, wheelbase and track): a drive trained on the straight raises no alert in
a tight turn, and one wheel spoofed beyond what any turn gives still does."""

from __future__ import annotations

import warnings

from simdat_ids.detection.alerts import RULE_KINEMATIC
from simdat_ids.detection.detector import Detector
from simdat_ids.detection.frames import FrameBatch
from simdat_ids.detection.ids_client import packaged
from simdat_ids.detection.model import calibrate
from simdat_ids.detection.profile import Profile, load_profile
from simdat_ids.detection.signals import encode_raw

WHEELS = [f'WHEEL_SPEEDS.WHEEL_SPEED_{w}' for w in ('FL', 'FR', 'RL', 'RR')]
PERIOD_NS = 12_500_000  # 80 Hz [OP]


def _frames(profile: Profile, start_ns: int, n: int, kmh: tuple[float, float, float, float]
            ) -> FrameBatch:
    payload = bytes(8)
    for name, value in zip(WHEELS, kmh, strict=True):
        spec = profile.signals[name]
        payload = encode_raw(payload, spec, round((value - spec.offset) / spec.scale))
    key = profile.signals[WHEELS[0]].frame_key
    return FrameBatch.from_arrays([start_ns + k * PERIOD_NS for k in range(n)], [key] * n,
                                  [payload] * n)


def test_a_turn_is_no_alert_and_a_spoofed_wheel_is() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')   # the Toyota DBC's PCS_HUD overlap (test_profile)
        profile = load_profile(packaged('rav4_profile.yaml'))
    straight = _frames(profile, 0, 400, (30.0, 30.0, 30.0, 30.0))
    model = calibrate(straight, profile)
    assert model.kinematic.group_tol['wheel_speeds'] == 3.2   # the floor, not the 0 trained
    after = 400 * PERIOD_NS
    # A tight left turn: outer front 2.5 m/s (9 km/h) above the inner rear.
    turn = _frames(profile, after, 50, (24.0, 30.0, 21.0, 27.0))
    spoof = _frames(profile, after, 50, (30.0, 30.0, 30.0, 45.0))  # one wheel 4.2 m/s off
    for batch, expected in ((turn, 0), (spoof, 50)):
        alerts = [a for a in Detector(profile, model).detect(FrameBatch.concat([straight, batch]))
                  if a.rule == RULE_KINEMATIC and a.detail.startswith('wheel_speeds')]
        assert len(alerts) == expected
