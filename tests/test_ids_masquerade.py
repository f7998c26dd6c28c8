"""RPM masquerades on simulated drives: constant and ramped values, valid counters and CRCs.

The attacker silences the powertrain ECU and sends ENGINE_DATA and TRANSMISSION on their DBC
schedule (continued alive counters, valid E2E CRCs), so only physics can tell. The engine
coupling tracks the gear as a state over time (rules/gear_tracker.py); target (issue 12 §3):
>= 95 % of the masquerade's frames flagged, the first within 0.1 s, with the false-positive
rate on the genuine frames asserted too.

Two profiles:
- the shipped simdat profile (gear and target-gear signals) with the shipped model, in the
  loop (the alerts the lockstep IDS client recorded);
- the same car without any gear signal (as on the RAV4, whose GEAR_PACKET gives only the
  selector), where the gear hypotheses are tracked from engine and wheel speeds alone, with
  gears moving by at most two steps, and a downshift needs a cause (rules/shift_cause.py):
  the throttle or the engine torque (ENGINE_DATA.ThrottlePosition, EngineTorque, which the
  DSG's ECU sends) rose, or the engine is low in its gear. Its model, the shift cause's
  thresholds included, is fitted here on a benign training drive (train/benign_highway.yaml,
  seed 1); a TRANSMISSION frame carries no signal this profile reads, so its positives are
  the spoofed ENGINE_DATA frames.

Without the shift cause, the first shift_time_s (0.3 s) of a ramp looks like a downshift's
inertia phase (TPR 0.94 for a 0.5 s ramp, 0.86 for a 1 s ramp, last session's figures); with
it, a ramp at a steady throttle is no downshift and is flagged from its first frames.
The same four masquerades on the RAV4 preset (the vehicle: key of the scenario; opendbc's
toyota_new_mc_pt bus, converter automatic, no gear number on the bus): the attacker silences
the powertrain ECU and sends ENGINE_RPM spoofed, GAS_PEDAL (valid Toyota checksums) and
GEAR_PACKET as last seen. Scored with the shipped rav4_profile.yaml (shift cause on
GAS_PEDAL.GAS_PEDAL, D only), its model fitted on the RAV4 preset's benign drive
(simdat_vehicle/config/rav4_scenario.yaml, 120 s, seed 1: launch, kick-downs, coasting to a
stop); the benign test drives are the same drive with seed 2 and the attack scenario's cruise
without the attack.

The attack starts at 10 s, as in the shipped scenarios (the car has settled: in the first
seconds of the drive the follow controller is still opening the throttle).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from test_ids_in_simulation import simulate
from test_ids_stream_equality import tick_slices

from simdat_ids.detection.alerts import RULE_KINEMATIC
from simdat_ids.detection.detector import Detector, StreamingDetector
from simdat_ids.detection.ids_client import IdsClient, packaged
from simdat_ids.detection.model import Model, calibrate
from simdat_ids.detection.profile import Profile, ShiftCause, load_profile
from simdat_ids.evaluation.sim_run import SimRun
from simdat_vehicle.scenario.config import ScenarioConfig, load_scenario

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / 'ros_ws/src/simdat_ids/simdat_ids/config/scenarios'
ONSET_TICK, DURATION_TICKS, TICKS = 500, 100, 650
ENGINE_DATA = 0x100
ENGINE_RPM = 0x1C4  # the RAV4 bus (toyota_new_mc_pt)
RAV4 = 'rav4_2018_2.5'
RAV4_DRIVE = ROOT / 'ros_ws/src/simdat_vehicle/simdat_vehicle/config/rav4_scenario.yaml'
# (scenario file, attack parameters): 6500 rpm fits no gear at 90 km/h; 5700 rpm is third
# gear's line at 90 km/h (four steps below the seventh the car is in).
CASES = {
    'constant_6500': ('rpm_spoof.yaml', {'rpm': 6500.0}),
    'constant_fits_3rd': ('rpm_spoof.yaml', {'rpm': 5700.0}),
    'ramp_1s_to_3rd': ('rpm_spoof_ramp.yaml', {}),
    'ramp_0.5s_to_6500': ('rpm_spoof_ramp.yaml', {'rpm': 6500.0, 'ramp_s': 0.5}),
}


def _scenario(name: str, params: dict[str, float]) -> ScenarioConfig:
    base = load_scenario(SCENARIOS / name)
    (attack,) = base.attacks
    return base.replace(attacks=({**attack, **params, 'start_tick': ONSET_TICK,
                                  'duration_ticks': DURATION_TICKS},))


@pytest.fixture(scope='module')
def runs() -> dict[str, SimRun]:
    return {case: simulate(_scenario(*CASES[case]), ticks=TICKS) for case in CASES}


@pytest.fixture(scope='module')
def rav4_runs() -> dict[str, SimRun]:
    return {case: simulate(_scenario(*CASES[case]).replace(vehicle=RAV4), ticks=TICKS)
            for case in CASES}


@pytest.fixture(scope='module')
def rav4() -> tuple[Profile, Model, dict[str, SimRun]]:
    """The shipped RAV4 profile, its model fitted on the RAV4 benign drive (seed 1), and the
    benign test drives: seed 2 of that drive and the attack scenario's cruise."""
    with pytest.warns(UserWarning, match='PCS_HUD'):
        profile = load_profile(packaged('rav4_profile.yaml'))
    drive = load_scenario(RAV4_DRIVE)
    model = calibrate(simulate(drive, ticks=6000, seed=1).frames, profile,
                      'rav4_scenario.yaml seed 1')
    cruise = _scenario(*CASES['constant_6500']).replace(vehicle=RAV4, attacks=())
    return profile, model, {'rav4_scenario seed 2': simulate(drive, ticks=6000, seed=2),
                            'rpm_spoof cruise': simulate(cruise, ticks=TICKS)}


@pytest.fixture(scope='module')
def no_gear() -> tuple[Profile, Model, SimRun]:
    """The no-gear profile, its model fitted on a benign training drive, a benign test drive."""
    profile = _no_gear_profile()
    drive = load_scenario(SCENARIOS / 'train/benign_highway.yaml')
    train = simulate(drive, ticks=2000, seed=1)
    model = calibrate(train.frames, profile, 'train/benign_highway.yaml seed 1')
    return profile, model, simulate(drive, ticks=2000, seed=2)


@pytest.fixture(scope='module')
def benign() -> SimRun:
    base = load_scenario(SCENARIOS / 'rpm_spoof.yaml')
    return simulate(base.replace(attacks=()), ticks=TICKS)


# A pedal rise up to 1.5 s before the engine leaves its gear's line may be the shift's cause:
# the DSG's governor lets a better gear win for shift_dwell_s = 1.0 s, then the torque phase
# (40 % of shift_duration_s = 0.3 s) passes before the engine speed moves (vehicle.yaml,
# powertrain/transmission.py), rounded up. The coasting limit's prior is 0: it is fitted.
SHIFT_CAUSE = ShiftCause(demand=('ThrottlePosition', 'EngineTorque'), window_s=1.5,
                         coast_max_radps=0.0)
NO_CAUSE = 'no pedal rise'


def _no_gear_profile() -> Profile:
    profile = IdsClient(None).profile
    assert profile.engine is not None
    engine = replace(profile.engine, gear=None, target_gear=None, max_gear_step=2,
                     shift_cause=SHIFT_CAUSE)
    return replace(profile, engine=engine)


def _scores(run: SimRun, kinematic_rows: np.ndarray, positives: np.ndarray
            ) -> tuple[float, float, float]:
    """(TPR over ``positives``, latency [s] of the first flagged positive, FPR over genuine)."""
    flagged = np.zeros(len(run.frames), bool)
    flagged[kinematic_rows] = True
    genuine = run.sender != 'attacker'
    tpr = float(flagged[positives].mean())
    onset_ns = ONSET_TICK * run.tick_period_ns
    first = run.frames.time_ns[positives & flagged]
    latency = (int(first.min()) - onset_ns) * 1e-9 if first.shape[0] else float('inf')
    fpr = float(flagged[genuine].mean())
    return tpr, latency, fpr


def _recorded_rows(run: SimRun) -> np.ndarray:
    index = {(int(t), int(i)): k for k, (t, i) in enumerate(
        zip(run.frames.time_ns.tolist(), run.frames.arbitration_id.tolist(), strict=True))}
    return np.array([index[(a.bus_time_ns, a.arbitration_id)] for a in run.alerts
                     if a.rule == RULE_KINEMATIC and (a.bus_time_ns, a.arbitration_id) in index],
                    np.int64)


@pytest.mark.parametrize('case', sorted(CASES))
def test_masquerade_caught_in_the_loop(runs: dict[str, SimRun], case: str) -> None:
    run = runs[case]
    positives = run.sender == 'attacker'
    assert positives.sum() == 300  # 2 s of ENGINE_DATA (10 ms) and TRANSMISSION (20 ms)
    tpr, latency, fpr = _scores(run, _recorded_rows(run), positives)
    print(f'{case} (gear signals, in the loop): TPR {tpr:.3f} latency {latency:.3f} s '
          f'FPR {fpr:.5f}')
    assert tpr >= 0.95 and latency <= 0.1
    assert fpr <= 2e-3  # the genuine frame after the attack ends may differ in a rate check


@pytest.mark.parametrize('case', sorted(CASES))
def test_masquerade_caught_without_gear_signal(
    runs: dict[str, SimRun], no_gear: tuple[Profile, Model, SimRun], case: str
) -> None:
    profile, model, _ = no_gear
    assert profile.engine is not None
    run = runs[case]
    detector = Detector(profile, model)
    rows = np.array(sorted({a.frame_index for a in detector.detect(run.frames)
                            if a.rule == RULE_KINEMATIC}), np.int64)
    positives = (run.sender == 'attacker') & (run.frames.arbitration_id == ENGINE_DATA)
    tpr, latency, fpr = _scores(run, rows, positives)
    print(f'{case} (no gear signal, shift cause): TPR {tpr:.3f} latency {latency:.3f} s '
          f'FPR {fpr:.5f}')
    assert fpr <= 2e-3
    assert tpr >= 0.95 and latency <= 0.1


def test_shift_cause_fitted_on_the_training_drive(no_gear: tuple[Profile, Model, SimRun]
                                                  ) -> None:
    """The training drive's one downshift episode (7 -> 2 under the lead's braking) is what
    the fit sees; the fitted thresholds explain every one of its frames."""
    _, model, _ = no_gear
    cause = model.kinematic.shift_cause
    assert cause is not None
    print(f'shift cause fitted on benign_highway seed 1: {cause}')
    assert cause.downshift_frames > 0 and cause.min_strength >= 1.0


def test_no_gear_profile_on_a_benign_drive(no_gear: tuple[Profile, Model, SimRun]) -> None:
    """Quiet while cruising and following; the lead's hard braking at 25 s makes the
    simulator's gearbox skip from sixth to first (powertrain/model.py forces first below the
    launch speed), which a profile allowing two gear steps per shift flags: a simulator
    behaviour a real stepped gearbox does not show (noted for the vehicle model's owner)."""
    profile, model, drive = no_gear
    kin = [a for a in Detector(profile, model).detect(drive.frames) if a.rule == RULE_KINEMATIC]
    first_s = min(a.time_ns for a in kin) * 1e-9 if kin else float('inf')
    uncaused = [a for a in kin if NO_CAUSE in a.detail]
    print(f'no-gear profile on benign_highway seed 2: {len(kin)} kinematic alerts over '
          f'{len(drive.frames)} frames, the first at {first_s:.2f} s; shift-cause alerts: '
          f'{len(uncaused)}')
    assert first_s >= 25.0
    assert uncaused == []  # the shift cause's own false positives on the benign drive


def test_benign_drive_raises_no_kinematic_alert(benign: SimRun) -> None:
    assert not any(a.rule == RULE_KINEMATIC for a in benign.alerts)


@pytest.mark.parametrize('case', sorted(CASES))
def test_rav4_masquerade_caught(rav4_runs: dict[str, SimRun],
                                rav4: tuple[Profile, Model, dict[str, SimRun]], case: str
                                ) -> None:
    profile, model, _ = rav4
    run = rav4_runs[case]
    positives = (run.sender == 'attacker') & (run.frames.arbitration_id == ENGINE_RPM)
    assert positives.sum() >= 80  # 2 s of ENGINE_RPM every 24 ms
    rows = np.array(sorted({a.frame_index for a in Detector(profile, model).detect(run.frames)
                            if a.rule == RULE_KINEMATIC}), np.int64)
    tpr, latency, fpr = _scores(run, rows, positives)
    print(f'{case} (RAV4, shipped profile): TPR {tpr:.3f} latency {latency:.3f} s '
          f'FPR {fpr:.5f}')
    assert tpr >= 0.95 and latency <= 0.1
    assert fpr <= 1e-3  # the genuine frame after the attack ends may differ in a rate check


def test_rav4_shift_cause_quiet_on_benign_drives(rav4: tuple[Profile, Model, dict[str, SimRun]]
                                                 ) -> None:
    """The shift cause's own false-positive rate on the benign test drives is 0, and so is
    the whole engine coupling's (until session 5 the rate limit fired where the simulated
    lock-up closed in one tick: 5 alerts on seed 2)."""
    profile, model, drives = rav4
    cause = model.kinematic.shift_cause
    assert cause is not None
    print(f'RAV4 shift cause fitted on rav4_scenario seed 1: {cause}')
    assert cause.downshift_frames > 0 and cause.min_strength >= 1.0
    for name, run in drives.items():
        kin = [a for a in Detector(profile, model).detect(run.frames)
               if a.rule == RULE_KINEMATIC]
        uncaused = [a for a in kin if NO_CAUSE in a.detail]
        print(f'RAV4 benign {name}: {len(kin)} kinematic alerts, {len(uncaused)} shift-cause '
              f'alerts over {len(run.frames)} frames')
        assert uncaused == []
        assert kin == []


@pytest.mark.parametrize('case', ['ramp_0.5s_to_6500', 'ramp_1s_to_3rd'])
def test_rav4_streaming_equals_offline(rav4_runs: dict[str, SimRun],
                                       rav4: tuple[Profile, Model, dict[str, SimRun]],
                                       case: str) -> None:
    """Fed tick by tick, the streaming detector (the pedal-rise queues carried in the gear
    tracker's state) gives the alerts of one offline pass."""
    profile, model, _ = rav4
    batch = rav4_runs[case].frames
    detector = Detector(profile, model)
    offline = detector.detect(batch)
    stream = StreamingDetector(detector)
    streamed = []
    for part in tick_slices(batch):
        streamed += stream.feed_batch(batch.take(part))
    streamed += stream.flush()
    assert any(NO_CAUSE in a.detail for a in offline)
    assert sorted(streamed, key=lambda a: (a.frame_index, a.rule, a.detail)) == offline
