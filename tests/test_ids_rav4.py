"""The shipped RAV4 IDS profile on a simulated RAV4 drive (Toyota bus, converter automatic).

The drive is the RAV4 preset's own benign scenario (simdat_vehicle/config/rav4_scenario.yaml,
60 s: launch, 97 km/h, slow down, speed up). The model is fitted on its first 30 s (the
training part) and scored on the rest: no engine-coupling or checksum alert on the genuine
frames. Then an RPM masquerade is written into the scored part (ENGINE_RPM carries no
checksum or counter in this DBC, so the frames stay protocol-correct): constant 6500 rpm, and a
1 s ramp from the genuine value to 6500 rpm, each for 4 s, while the genuine GAS_PEDAL frames go
on (the pedal holds); and one SPEED frame with a wrong Toyota checksum.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import cantools
import numpy as np
import pytest

from simdat_ids.detection.alerts import RULE_INTEGRITY, RULE_KINEMATIC
from simdat_ids.detection.detector import Detector, StreamingDetector
from simdat_ids.detection.fit_settings import FitSettings
from simdat_ids.detection.frames import FrameBatch
from simdat_ids.detection.ids_client import packaged
from simdat_ids.detection.model import calibrate
from simdat_ids.detection.profile import Profile, load_profile
from simdat_ids.evaluation.sim_run import read_run
from simdat_supervisor import cli

ROOT = Path(__file__).resolve().parents[1]
VEHICLE = ROOT / 'ros_ws/src/simdat_vehicle/simdat_vehicle'
TRAIN_UNTIL_NS = 30_000_000_000
ATTACK_NS = (40_000_000_000, 44_000_000_000)
ENGINE_RPM, SPEED = 452, 180


@pytest.fixture(scope='module')
def drive(tmp_path_factory: pytest.TempPathFactory) -> FrameBatch:
    out = tmp_path_factory.mktemp('rav4_ids') / 'run'
    assert cli.main(['run', '--scenario', str(VEHICLE / 'config/rav4_scenario.yaml'),
                     '--mode', 'inprocess', '--duration', '60', '--seed', '3',
                     '--clients', 'brake,bus,powertrain,sensor', '--out', str(out),
                     '--quiet']) == 0
    return read_run(out).frames


@pytest.fixture(scope='module')
def profile() -> Profile:
    with pytest.warns(UserWarning, match='PCS_HUD'):
        return load_profile(packaged('rav4_profile.yaml'))


def _detector(drive: FrameBatch, profile: Profile) -> Detector:
    train = drive.take(np.nonzero(drive.time_ns < TRAIN_UNTIL_NS)[0])
    return Detector(profile, calibrate(train, profile, 'rav4_scenario.yaml seed 3, 0-30 s'))


def _masquerade(drive: FrameBatch, ramp_s: float) -> tuple[FrameBatch, np.ndarray]:
    """ENGINE_RPM frames in the attack window re-encoded with the spoofed RPM."""
    db = cantools.database.load_file(str(VEHICLE / 'dbc/toyota_new_mc_pt.dbc'), strict=False)
    msg = db.get_message_by_frame_id(ENGINE_RPM)
    t = drive.time_ns
    hit = (drive.arbitration_id == ENGINE_RPM) & (t >= ATTACK_NS[0]) & (t < ATTACK_NS[1])
    before = np.nonzero((drive.arbitration_id == ENGINE_RPM) & (t < ATTACK_NS[0]))[0][-1]
    start_rpm = float(msg.decode(bytes(drive.data[before]))['RPM'])
    data = drive.data.copy()
    for i in np.nonzero(hit)[0]:
        values = msg.decode(bytes(data[i]), decode_choices=False)
        share = 1.0 if ramp_s <= 0 else min((t[i] - ATTACK_NS[0]) * 1e-9 / ramp_s, 1.0)
        values['RPM'] = start_rpm + (6500.0 - start_rpm) * share
        data[i] = np.frombuffer(msg.encode(values, strict=False), np.uint8)
    return FrameBatch(drive.time_ns, drive.arbitration_id, drive.dlc, data,
                      drive.is_extended), hit


def test_rav4_drive_is_quiet_after_training(drive: FrameBatch, profile: Profile) -> None:
    scored = drive.time_ns >= TRAIN_UNTIL_NS
    alerts = [a for a in _detector(drive, profile).detect(drive)
              if scored[a.frame_index] and a.rule == RULE_KINEMATIC
              and 'engine' in a.detail]
    checksum = [a for a in _detector(drive, profile).detect(drive) if 'checksum' in a.detail]
    print(f'RAV4 benign: {len(alerts)} engine-coupling alerts over {int(scored.sum())} '
          f'scored frames, {len(checksum)} checksum alerts')
    assert alerts == [] and checksum == []
    # Every rule (periodicity by clock-offset grids, range, burst, kinematic, integrity): the
    # paper's per-frame 99th-percentile tolerances gave 2.4 % periodicity FPR here.
    fprs = []
    for p in (profile, replace(profile, fit=FitSettings())):  # shipped; the paper's
        flagged = np.zeros(len(drive), bool)
        for a in _detector(drive, p).detect(drive):
            flagged[a.frame_index] = True
        fprs.append(float(flagged[scored].mean()))
    print(f'RAV4 benign: all-rules FPR {fprs[0]:.5f} over the scored frames (with the '
          f"paper's per-frame 99th-percentile calibration: {fprs[1]:.5f})")
    assert fprs[0] <= 1e-3 < fprs[1]


@pytest.mark.parametrize('ramp_s', [0.0, 1.0])
def test_rav4_rpm_masquerade_caught(drive: FrameBatch, profile: Profile, ramp_s: float) -> None:
    attacked, hit = _masquerade(drive, ramp_s)
    rows = {a.frame_index for a in _detector(drive, profile).detect(attacked)
            if a.rule == RULE_KINEMATIC}
    flagged = np.zeros(len(attacked), bool)
    flagged[sorted(rows)] = True
    tpr = float(flagged[hit].mean())
    first = attacked.time_ns[hit & flagged]
    latency = (int(first.min()) - ATTACK_NS[0]) * 1e-9 if first.shape[0] else float('inf')
    scored = attacked.time_ns >= TRAIN_UNTIL_NS
    fpr = float(flagged[scored & ~hit].mean())
    print(f'RAV4 masquerade 6500 rpm, ramp {ramp_s} s: TPR {tpr:.3f} latency {latency:.3f} s '
          f'FPR {fpr:.5f} ({int(hit.sum())} spoofed frames)')
    assert fpr <= 1e-3
    # No gear number on this bus: the ramp is told from a downshift by the pedal, which stays
    # where it was (the profile's shift cause, rules/shift_cause.py).
    assert tpr >= 0.95 and latency <= 0.1


OVERRUN_SLIP = 0.08  # engine 8 % below the turbine: an open converter driven by the wheels
OVERRUN_TRAIN_NS = 45_000_000_000  # 45-60 s holds the drive's longest overrun (50-54 s)
GAS_PEDAL, BRAKE_MODULE = 705, 548


def _overrun(drive: FrameBatch) -> tuple[FrameBatch, np.ndarray]:
    """The drive as a car whose TCM opens lock-up off the accelerator and on the brake
    ([TOY-ECT] in rav4_profile.yaml), which the simulator's preset does not do: every
    ENGINE_RPM frame above the profile's lock-up speed whose latest GAS_PEDAL says released
    (or BRAKE_MODULE pressed) re-encoded OVERRUN_SLIP below its value; those frames."""
    db = cantools.database.load_file(str(VEHICLE / 'dbc/toyota_new_mc_pt.dbc'), strict=False)
    rpm_msg = db.get_message_by_frame_id(ENGINE_RPM)
    data = drive.data.copy()
    released = braking = False
    speed_kmh = 0.0
    hit = np.zeros(len(drive), bool)
    for i, fid in enumerate(drive.arbitration_id.tolist()):
        if fid == GAS_PEDAL:
            released = db.decode_message(fid, bytes(data[i]))['GAS_RELEASED'] == 1
        elif fid == BRAKE_MODULE:
            braking = db.decode_message(fid, bytes(data[i]))['BRAKE_PRESSED'] == 1
        elif fid == SPEED:
            speed_kmh = float(db.decode_message(fid, bytes(data[i]))['SPEED'])
        elif fid == ENGINE_RPM and (released or braking) and speed_kmh >= 56.2:
            values = rpm_msg.decode(bytes(data[i]), decode_choices=False)
            values['RPM'] *= 1.0 - OVERRUN_SLIP
            data[i] = np.frombuffer(rpm_msg.encode(values, strict=False), np.uint8)
            hit[i] = True
    return FrameBatch(drive.time_ns, drive.arbitration_id, drive.dlc, data,
                      drive.is_extended), hit


def test_rav4_lockup_release_keeps_the_overrun_quiet(drive: FrameBatch, profile: Profile
                                                     ) -> None:
    """On a car whose lock-up opens off the pedal (the drive rebuilt with OVERRUN_SLIP), the
    profile's converter.release keeps the coupling quiet, where the same profile without it
    alerts; trained on such a car, the engine tolerance stays the locked one instead of
    taking the slip in. Both streaming paths give the offline alerts."""
    eng = profile.engine
    assert eng is not None and eng.converter is not None and eng.converter.release
    bare = replace(profile, engine=replace(eng, converter=replace(eng.converter, release=())))
    slipping, hit = _overrun(drive)
    train = drive.time_ns < TRAIN_UNTIL_NS
    scored = ~train
    assert hit[scored].sum() > 100
    counts = []
    for p in (profile, bare):
        model = calibrate(drive.take(np.nonzero(train)[0]), p, 'rav4_scenario seed 3, 0-30 s')
        counts.append(sum(1 for a in Detector(p, model).detect(slipping)
                          if hit[a.frame_index] and a.rule == RULE_KINEMATIC
                          and 'wheel speed' in a.detail))
    # Trained where the slip happens (45-60 s): the tolerance with and without the release.
    later = slipping.time_ns >= OVERRUN_TRAIN_NS
    tol, tol_bare = (calibrate(slipping.take(np.nonzero(later)[0]), p, '45-60 s')
                     .kinematic.engine_tol_radps for p in (profile, bare))
    assert tol is not None and tol_bare is not None
    print(f'RAV4 overrun slip {OVERRUN_SLIP:.0%} on {int(hit[scored].sum())} scored ENGINE_RPM '
          f'frames: {counts[0]} coupling alerts with the release signals, {counts[1]} without;'
          f' trained on 45-60 s, engine tolerance {tol * 60 / (2 * np.pi):.1f} rpm with them, '
          f'{tol_bare * 60 / (2 * np.pi):.1f} rpm without')
    assert counts[0] == 0 and counts[1] > 10
    assert tol_bare > 2 * tol
    detector = Detector(profile, calibrate(drive.take(np.nonzero(train)[0]), profile, '0-30'))
    offline = detector.detect(slipping)
    t = slipping.time_ns - slipping.time_ns[0]
    edges = np.searchsorted(t, np.arange(0, int(t[-1]) + 20_000_000, 20_000_000))
    for per_frame in (True, False):
        stream = StreamingDetector(detector, per_frame=per_frame)
        assert (stream._frames is not None) == per_frame
        streamed = []
        for a, b in zip(edges[:-1], [*edges[1:-1], len(slipping)], strict=True):
            streamed += stream.feed_batch(slipping.take(slice(int(a), int(b))))
        streamed += stream.flush()
        assert sorted(streamed, key=lambda x: (x.frame_index, x.rule, x.detail)) == offline


def test_rav4_checksum_mismatch_caught(drive: FrameBatch, profile: Profile) -> None:
    rows = np.nonzero(drive.arbitration_id == SPEED)[0]
    assert rows.shape[0] > 0
    i = int(rows[rows.shape[0] // 2])
    data = drive.data.copy()
    data[i, 7] ^= 0x01  # the checksum byte (SPEED.CHECKSUM 63|8 big endian = byte 7)
    bad = FrameBatch(drive.time_ns, drive.arbitration_id, drive.dlc, data, drive.is_extended)
    hits = [a.frame_index for a in _detector(drive, profile).detect(bad)
            if a.rule == RULE_INTEGRITY and 'checksum' in a.detail]
    assert hits == [i]
