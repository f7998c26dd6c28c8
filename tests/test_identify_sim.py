"""`simdat identify` against known truth: simulated drives of each vehicle preset, exported to
candump with `simdat export` and identified with `simdat identify --dbc`.

- Golf (default preset, 7-speed DSG, tests/scenarios/identify_golf.yaml, 80 s in steps up to
  130 km/h): 7 gears by BIC, every overall ratio within 1 % of vehicle.yaml's.
- RAV4 (rav4_2018.yaml via rav4_scenario.yaml, 120 s): 6 gears; gears 3-6, which the log shows
  with the converter locked, within 1 %; gears 1 and 2 only ever run with the converter open
  in the simulator (lock-up from 3rd), so the tool reports them as slip-only: the least-slip
  edge of a drive slip mode is an upper bound of the ratio (the pump turns faster than the
  turbine), no further above it than the converter's highest tabulated speed ratio allows.
- The preset releases lock-up off the pedal (torque_converter.lockup_release_off_pedal,
  [TOY-ECT]): on the overrun the engine runs below the gear line. The tool leaves those coast
  samples out of the line fit (they were taken for gear lines: gear 1 at 8.54 against 14.37)
  and reports them; a test runs the same log with the pedal and brake signals hidden (the
  fallback by the wheels' deceleration).
- The written profile loads (load_profile), the written preset validates, and identifying
  the same log twice writes the same bytes.
"""

from __future__ import annotations

import json
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import yaml

from simdat_ids.detection.alerts import RULE_KINEMATIC
from simdat_ids.detection.detector import Detector
from simdat_ids.detection.model import calibrate
from simdat_ids.detection.profile import load_profile
from simdat_ids.evaluation.sim_run import read_run
from simdat_supervisor import cli
from simdat_vehicle.can.database import VehicleNetwork
from simdat_vehicle.vehicle_params import load_preset, load_vehicle_params

ROOT = Path(__file__).resolve().parents[1]
VEHICLE = ROOT / 'ros_ws/src/simdat_vehicle/simdat_vehicle'
DRIVES = {
    'golf7_1.4tsi_dsg': (ROOT / 'tests/scenarios/identify_golf.yaml', 'simdat_vehicle.dbc',
                         '80'),
    'rav4_2018_2.5': (VEHICLE / 'config/rav4_scenario.yaml', 'toyota_new_mc_pt.dbc', '120'),
}


@pytest.fixture(scope='module', params=sorted(DRIVES))
def drive(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory
          ) -> tuple[str, Path, Path]:
    preset = request.param
    scenario, dbc, duration = DRIVES[preset]
    tmp = tmp_path_factory.mktemp(f'identify_{preset}')
    run = tmp / 'run'
    assert cli.main(['run', '--scenario', str(scenario), '--mode', 'inprocess', '--seed', '3',
                     '--duration', duration, '--clients', 'brake,bus,powertrain,sensor',
                     '--out', str(run), '--quiet']) == 0
    log = tmp / 'drive.log'
    assert cli.main(['export', str(run), '--out', str(log)]) == 0
    return preset, log, VEHICLE / 'dbc' / dbc


def _identify(log: Path, dbc: Path, preset: str, out: Path,
              capsys: pytest.CaptureFixture[str]) -> dict:
    capsys.readouterr()
    assert cli.main(['identify', str(log), '--dbc', str(dbc), '--preset-base', preset,
                     '--out', str(out / 'profile.yaml'), '--preset-out',
                     str(out / 'preset.yaml'), '--json']) == 0
    return json.loads(capsys.readouterr().out)


def test_gear_ratios_within_one_percent(drive: tuple[str, Path, Path], tmp_path: Path,
                                        capsys: pytest.CaptureFixture[str]) -> None:
    preset, log, dbc = drive
    result = _identify(log, dbc, preset, tmp_path, capsys)
    trans = load_preset(preset).transmission
    truth = [trans.overall_ratio(g) for g in range(1, trans.gear_count + 1)]
    gears = result['drivetrain']['gears']
    print(f'\n{preset}: gears by BIC {len(gears)} (preset {len(truth)})')
    assert len(gears) == len(truth)
    for g, true in zip(gears, truth, strict=True):
        ratio = g['overall_ratio']
        err = ratio['value'] / true - 1.0
        print(f'  gear {g["gear"]}: {ratio["value"]:.5f} +- {ratio["uncertainty"]:.2g} '
              f'(preset {true:.5f}, {err:+.3%}, {"locked" if g["locked"] else "slip only"})')
        if g['locked']:
            assert abs(err) < 0.01
        else:
            tc = load_preset(preset).torque_converter
            assert tc is not None
            assert true <= ratio['value'] + ratio['uncertainty']
            assert ratio['value'] <= true / tc.speed_ratio_points[-1]
    dt = result['drivetrain']
    print(f'  coast samples {dt["coast_samples"]} ({dt["coast_source"]}), released '
          f'{dt["released_samples"]}, overrun slip '
          f'{dt["overrun_slip"]["value"] if dt["overrun_slip"] else None}')
    if preset == 'rav4_2018_2.5':
        assert [g['locked'] for g in gears] == [False, False, True, True, True, True]
        # The preset releases lock-up off the pedal: the coast slip is found, near the
        # preset's coast speed ratio.
        coast_ratio = load_preset(preset).torque_converter.coast_speed_ratio
        assert dt['released_samples'] > 100
        assert 0.0 < dt['overrun_slip']['value'] <= 1.0 - coast_ratio + 0.01
        assert dt['lockup_released_off_pedal'] is True
        written = yaml.safe_load((tmp_path / 'preset.yaml').read_text(encoding='utf-8'))
        assert written['torque_converter']['lockup_release_off_pedal'] is True
    else:
        assert all(g['locked'] for g in gears)
        assert dt['released_samples'] < 100
        assert dt['lockup_released_off_pedal'] is False  # the clutch holds on the overrun


def test_without_pedal_and_brake_signals(drive: tuple[str, Path, Path], tmp_path: Path,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    """A real log may lack the pedal or brake message: with their DBC signals renamed away,
    coast samples are told by the wheels' deceleration and the locked gears stay within 1 %."""
    preset, log, dbc = drive
    text = dbc.read_text(encoding='utf-8', errors='replace')
    for name in ('GAS_PEDAL', 'ThrottlePosition', 'BRAKE_PRESSURE', 'BrakeLinePressure',
                 'BRAKE_PRESSED', 'GAS_RELEASED'):
        text = text.replace(f' SG_ {name} :', f' SG_ X{name}_HIDDEN :')
    hidden = tmp_path / dbc.name
    hidden.write_text(text, encoding='utf-8')
    result = _identify(log, hidden, preset, tmp_path, capsys)
    roles = result['roles']
    assert not (roles['pedal'] or roles['pedal_released'] or roles['brake_pressure']
                or roles['brake_switches'])
    assert result['drivetrain']['coast_source'].startswith('no pedal signal')
    trans = load_preset(preset).transmission
    truth = [trans.overall_ratio(g) for g in range(1, trans.gear_count + 1)]
    gears = result['drivetrain']['gears']
    print(f'\n{preset} without pedal/brake: {result["drivetrain"]["coast_source"]}; gears '
          + ', '.join(f'{g["overall_ratio"]["value"]:.4f}' for g in gears))
    assert len(gears) == len(truth)
    for g, true in zip(gears, truth, strict=True):
        if g['locked']:
            assert abs(g['overall_ratio']['value'] / true - 1.0) < 0.01


def test_written_files_load_and_are_reproducible(drive: tuple[str, Path, Path],
                                                 tmp_path: Path,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    preset, log, dbc = drive
    first, second = tmp_path / 'a', tmp_path / 'b'
    first.mkdir()
    second.mkdir()
    _identify(log, dbc, preset, first, capsys)
    _identify(log, dbc, preset, second, capsys)
    for name in ('profile.yaml', 'preset.yaml'):
        assert (first / name).read_bytes() == (second / name).read_bytes()
    with warnings.catch_warnings():   # the Toyota DBC's PCS_HUD overlap (test_profile)
        warnings.filterwarnings('ignore', message='.*PCS_HUD', category=UserWarning)
        profile = load_profile(first / 'profile.yaml')
    assert profile.engine is not None
    assert len(profile.engine.gear_ratios) == load_preset(preset).transmission.gear_count
    vehicle = load_vehicle_params(first / 'preset.yaml')
    assert vehicle.transmission.gear_count == len(profile.engine.gear_ratios)
    assert 'gear_ratio_1' in profile.provenance
    # With the DBC, the network part's counters and checksums become integrity entries: every
    # message the preset protects by a checksum is checked by the identified profile.
    network = VehicleNetwork.for_vehicle(load_preset(preset).can)
    protected = {s.name for ecu in ('POWERTRAIN', 'BRAKE', 'SENSOR')
                 for s in network.specs_sent_by(ecu)
                 if s.checksum == 'toyota' or s.crc_signal is not None}
    written = yaml.safe_load((first / 'profile.yaml').read_text(encoding='utf-8'))
    assert protected and protected <= {e['message'] for e in written['integrity']}


def test_identified_release_keeps_a_coasting_rav4_quiet(
        drive: tuple[str, Path, Path], tmp_path: Path, rav4_coast_run: Path,
        capsys: pytest.CaptureFixture[str]) -> None:
    """Where the log shows the lock-up released off the pedal, the written profile names the
    on/off signals that told it as its converter release. The RAV4 profile identified on the
    120 s drive, trained on the first 30 s of another drive that then coasts 23 s above the
    lock-up speed (tests/scenarios/rav4_coast.yaml): no coupling alert with the release,
    alerts without it. The Golf (a dual-clutch box) gets no converter section."""
    preset, log, dbc = drive
    result = _identify(log, dbc, preset, tmp_path, capsys)
    written = yaml.safe_load((tmp_path / 'profile.yaml').read_text(encoding='utf-8'))
    engine = written['kinematic']['engine']
    if preset != 'rav4_2018_2.5':
        assert 'converter' not in engine and not result['drivetrain']['release_signals']
        return
    release = engine['converter']['release']
    assert [r['signal'] for r in release] == ['BRAKE_MODULE.BRAKE_PRESSED',
                                              'GAS_PEDAL.GAS_RELEASED']
    assert 'converter_release' in written['provenance']
    out = rav4_coast_run
    frames = read_run(out).frames
    with pytest.warns(UserWarning, match='PCS_HUD'):
        profile = load_profile(tmp_path / 'profile.yaml')
    eng = profile.engine
    assert eng is not None and eng.converter is not None
    bare = replace(profile, engine=replace(eng, converter=replace(eng.converter, release=())))
    train = frames.time_ns < 30_000_000_000
    counts = []
    for p in (profile, bare):
        model = calibrate(frames.take(np.nonzero(train)[0]), p, 'rav4_coast seed 3, 0-30 s')
        counts.append(sum(1 for a in Detector(p, model).detect(frames)
                          if not train[a.frame_index] and a.rule == RULE_KINEMATIC))
    print(f'\nidentified RAV4 profile on rav4_coast.yaml after 30 s: {counts[0]} kinematic '
          f'alerts with the identified release, {counts[1]} without')
    assert counts[0] == 0 and counts[1] > 10


def test_a_rav4_that_holds_lockup_on_the_overrun_is_told_apart(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The same RAV4 drive with a preset copy that keeps lock-up on the overrun
    (lockup_release_off_pedal: false): the coast samples stay on the gear lines, so identify
    says so, writes that into the preset and names no release in the profile."""
    preset = yaml.safe_load((VEHICLE / 'config/rav4_2018.yaml').read_text(encoding='utf-8'))
    preset['torque_converter']['lockup_release_off_pedal'] = False
    (tmp_path / 'rav4_held.yaml').write_text(yaml.safe_dump(preset), encoding='utf-8')
    scenario = yaml.safe_load((VEHICLE / 'config/rav4_scenario.yaml').read_text(
        encoding='utf-8'))
    scenario['vehicle'] = str(tmp_path / 'rav4_held.yaml')
    (tmp_path / 'scenario.yaml').write_text(yaml.safe_dump(scenario), encoding='utf-8')
    assert cli.main(['run', '--scenario', str(tmp_path / 'scenario.yaml'), '--mode',
                     'inprocess', '--seed', '3', '--clients', 'brake,bus,powertrain,sensor',
                     '--out', str(tmp_path / 'run'), '--quiet']) == 0
    assert cli.main(['export', str(tmp_path / 'run'), '--out', str(tmp_path / 'drive.log')]) == 0
    result = _identify(tmp_path / 'drive.log', VEHICLE / 'dbc/toyota_new_mc_pt.dbc',
                       'rav4_2018_2.5', tmp_path, capsys)
    dt = result['drivetrain']
    print(f'\nRAV4 holding lock-up: released {dt["released_samples"]}, held '
          f'{dt["held_samples"]} of {dt["coast_samples"]} coast samples')
    assert dt['lockup_released_off_pedal'] is False and not dt['release_signals']
    written = yaml.safe_load((tmp_path / 'preset.yaml').read_text(encoding='utf-8'))
    assert written['torque_converter']['lockup_release_off_pedal'] is False
    profile = yaml.safe_load((tmp_path / 'profile.yaml').read_text(encoding='utf-8'))
    assert 'release' not in (profile['kinematic']['engine'].get('converter') or {})
