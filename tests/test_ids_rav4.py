"""The shipped RAV4 IDS profile on a simulated RAV4 drive (Toyota bus, converter automatic).

The drive is the RAV4 preset's own benign scenario (simdat_vehicle/config/rav4_scenario.yaml,
60 s: launch, 97 km/h, slow down, speed up). The model is fitted on its first 30 s (the
training part) and scored on the rest: no engine-coupling or checksum alert on the genuine
frames. Then an RPM masquerade is written into the scored part (ENGINE_RPM carries no
checksum or counter in this DBC, so the frames stay protocol-correct): constant 6500 rpm, and a
1 s ramp from the genuine value to 6500 rpm, each for 4 s, while the genuine GAS_PEDAL frames go
on (the pedal holds); and one SPEED frame with a wrong Toyota checksum.

The preset releases lock-up off the pedal, so both drives slip on the overrun. A second drive,
tests/scenarios/rav4_coast.yaml, coasts 23 s above the lock-up speed: the profile's release
signals are tested on its simulated slip and on the same drive rebuilt with a deeper one.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import cantools
import numpy as np
import pyarrow.parquet as pq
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
from simdat_vehicle.vehicle_params import load_preset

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


OVERRUN_TRAIN_NS = 40_000_000_000  # 40-70 s of rav4_coast.yaml holds its overrun (41-64 s)
DEEP_SLIP = 0.08  # a looser converter on the overrun than the preset's (~4.5 % here)
RAV4 = load_preset('rav4_2018_2.5')


@pytest.fixture(scope='module')
def coast(rav4_coast_run: Path) -> tuple[FrameBatch, np.ndarray, np.ndarray]:
    """tests/scenarios/rav4_coast.yaml (seed 3): cruise, then 23 s off the accelerator. The
    frames, and per frame (from the run's own powertrain state, ecu_states.parquet, the
    latest tick at each frame; not from the frames the IDS reads): whether it is an
    ENGINE_RPM frame at which the simulated engine ran below its gear's coupled line by more
    than the profile's relative tolerance, above the profile's lock-up speed (the preset
    releases lock-up off the accelerator and on the brake, torque_converter.
    lockup_release_off_pedal, [TOY-ECT]), and the gear line there [rpm]."""
    out = rav4_coast_run
    drive = read_run(out).frames
    with pytest.warns(UserWarning, match='PCS_HUD'):
        eng = load_profile(packaged('rav4_profile.yaml')).engine
    assert eng is not None and eng.converter is not None
    t = pq.read_table(out / 'parquet' / 'ecu_states.parquet', columns=[
        'time_ns', 'powertrain_gear', 'powertrain_engine_speed_radps',
        'powertrain_wheel_speed_radps']).to_pydict()
    gear = np.asarray(t['powertrain_gear'], np.int64)
    wheel = np.asarray(t['powertrain_wheel_speed_radps'])
    line = wheel * np.array([RAV4.transmission.overall_ratio(int(g)) if g > 0 else np.nan
                             for g in gear])
    below = ((gear > 0) & (wheel * RAV4.body.tyre_rolling_radius_m
                           >= eng.converter.lockup_min_speed_mps)
             & (np.asarray(t['powertrain_engine_speed_radps'])
                < line * (1.0 - eng.relative_tolerance)))
    tick = np.maximum(np.searchsorted(np.asarray(t['time_ns']), drive.time_ns,
                                      side='right') - 1, 0)
    hit = (drive.arbitration_id == ENGINE_RPM) & below[tick]
    return drive, hit, line[tick] * 60.0 / (2.0 * np.pi)


def _deeper(drive: FrameBatch, hit: np.ndarray, line_rpm: np.ndarray) -> FrameBatch:
    """The drive as a car whose converter slips DEEP_SLIP on the overrun: each slipping
    ENGINE_RPM frame re-encoded DEEP_SLIP below its gear line."""
    db = cantools.database.load_file(str(VEHICLE / 'dbc/toyota_new_mc_pt.dbc'), strict=False)
    msg = db.get_message_by_frame_id(ENGINE_RPM)
    data = drive.data.copy()
    for i in np.nonzero(hit)[0]:
        values = msg.decode(bytes(data[i]), decode_choices=False)
        values['RPM'] = line_rpm[i] * (1.0 - DEEP_SLIP)
        data[i] = np.frombuffer(msg.encode(values, strict=False), np.uint8)
    return FrameBatch(drive.time_ns, drive.arbitration_id, drive.dlc, data, drive.is_extended)


def test_rav4_lockup_release_keeps_the_overrun_quiet(
        coast: tuple[FrameBatch, np.ndarray, np.ndarray], profile: Profile) -> None:
    """The simulated RAV4 opens its lock-up off the pedal (rav4_coast.yaml coasts 23 s with
    the engine ~4.5 % below the gear line), and, built from it, a car that slips DEEP_SLIP.

    - On the simulated slip the shipped profile is quiet; so is the profile without the
      release signals (the slip fits the locked band, 3 % plus the tolerance trained on the
      launch); trained where the slip happens, the engine tolerance stays the locked one with
      the release signals and takes the slip in without them.
    - On the deeper slip the release signals keep the coupling quiet, where the profile
      without them alerts. Both streaming paths give the offline alerts."""
    drive, hit, line_rpm = coast
    eng = profile.engine
    assert eng is not None and eng.converter is not None and eng.converter.release
    bare = replace(profile, engine=replace(eng, converter=replace(eng.converter, release=())))
    train = drive.time_ns < TRAIN_UNTIL_NS
    scored = ~train
    assert hit[scored].sum() > 100
    deeper = _deeper(drive, hit, line_rpm)
    counts: dict[str, list[int]] = {}
    for name, frames in (('simulated', drive), ('deeper', deeper)):
        counts[name] = []
        for p in (profile, bare):
            model = calibrate(frames.take(np.nonzero(train)[0]), p, 'rav4_coast, 0-30 s')
            counts[name].append(sum(1 for a in Detector(p, model).detect(frames)
                                    if hit[a.frame_index] and a.rule == RULE_KINEMATIC
                                    and 'wheel speed' in a.detail))
    # Trained where the slip happens (40-70 s): the tolerance with and without the release.
    later = drive.time_ns >= OVERRUN_TRAIN_NS
    tols = {name: [calibrate(frames.take(np.nonzero(later)[0]), p, '40-70 s')
                   .kinematic.engine_tol_radps * 60 / (2 * np.pi) for p in (profile, bare)]
            for name, frames in (('simulated', drive), ('deeper', deeper))}
    for name in counts:
        print(f'RAV4 overrun ({name} slip) on {int(hit[scored].sum())} scored ENGINE_RPM '
              f'frames: {counts[name][0]} coupling alerts with the release signals, '
              f'{counts[name][1]} without; trained on 40-70 s, engine tolerance '
              f'{tols[name][0]:.1f} rpm with them, {tols[name][1]:.1f} rpm without')
    assert counts['simulated'][0] == 0 and counts['deeper'][0] == 0
    assert counts['deeper'][1] > 10
    assert tols['simulated'][1] > 2 * tols['simulated'][0]
    assert tols['deeper'][1] > 2 * tols['deeper'][0]
    detector = Detector(profile, calibrate(deeper.take(np.nonzero(train)[0]), profile, '0-30'))
    offline = detector.detect(deeper)
    t = deeper.time_ns - deeper.time_ns[0]
    edges = np.searchsorted(t, np.arange(0, int(t[-1]) + 20_000_000, 20_000_000))
    for per_frame in (True, False):
        stream = StreamingDetector(detector, per_frame=per_frame)
        assert (stream._frames is not None) == per_frame
        streamed = []
        for a, b in zip(edges[:-1], [*edges[1:-1], len(deeper)], strict=True):
            streamed += stream.feed_batch(deeper.take(slice(int(a), int(b))))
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
