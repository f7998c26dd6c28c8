"""`simdat ids masquerade`: the issue's RPM masquerade written into a recorded drive (here a
simulated RAV4 drive exported to candump, the form a real drive comes in), then scored by
`simdat ids eval --labels` on the labels it writes: caught on >= 95 % of its frames within
0.1 s, constant and ramped; every other bit as recorded, checksums valid, the same bytes twice,
one-line errors."""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import cantools
import numpy as np
import pytest

from simdat_ids.detection.ids_client import packaged
from simdat_ids.detection.profile import Profile, load_profile
from simdat_ids.detection.signals import decode_raw, encode_raw
from simdat_ids.evaluation.log_reader import read_log
from simdat_ids.rules.integrity import expected_checksum
from simdat_supervisor import cli

ROOT = Path(__file__).resolve().parents[1]
VEHICLE = ROOT / 'ros_ws/src/simdat_vehicle/simdat_vehicle'
PROFILE = str(packaged('rav4_profile.yaml'))
WINDOW = ['--start', '40', '--duration', '4']


@pytest.fixture(scope='module')
def profile() -> Profile:
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')   # the Toyota DBC's PCS_HUD overlap (test_profile)
        return load_profile(PROFILE)


@pytest.fixture(scope='module')
def drive(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp('log_masquerade')
    run = folder / 'run'
    assert cli.main(['run', '--scenario', str(VEHICLE / 'config/rav4_scenario.yaml'),
                     '--mode', 'inprocess', '--duration', '60', '--seed', '3',
                     '--clients', 'brake,bus,powertrain,sensor', '--out', str(run),
                     '--quiet']) == 0
    log = folder / 'drive.log'
    assert cli.main(['export', str(run), '--format', 'candump', '--out', str(log)]) == 0
    return log


def _masquerade(drive: Path, out: Path, *extra: str) -> int:
    return cli.main(['ids', 'masquerade', str(drive), '--profile', PROFILE, *extra,
                     '--out', str(out)])


@pytest.mark.parametrize('ramp_s', ['0', '1'])
def test_rpm_masquerade_on_a_recorded_drive_is_caught(
        drive: Path, tmp_path: Path, ramp_s: str, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / 'rpm.log'
    assert _masquerade(drive, out, '--signal', 'ENGINE_RPM.RPM', '--value', '6500', *WINDOW,
                       '--ramp-s', ramp_s) == 0
    capsys.readouterr()
    assert cli.main(['ids', 'eval', str(out), '--profile', PROFILE, '--labels',
                     str(out.with_suffix('.labels.json')), '--json']) == 0
    doc = json.loads(capsys.readouterr().out)
    kin = doc['rules']['kinematic']
    print(f'RPM masquerade on the recorded drive, ramp {ramp_s} s: kinematic TPR '
          f'{kin["tpr"]:.4f} at {kin["latency_s"]:.3f} s, FPR {kin["fpr"]:.5f}; '
          f'{doc["positives"]} masqueraded frames')
    assert doc['positives'] == 167   # ENGINE_RPM (0x1C4) frames in 40..44 s
    assert kin['tpr'] >= 0.95 and kin['latency_s'] <= 0.1 and kin['fpr'] <= 1e-3


def test_only_the_signal_changes_and_checksums_stay_valid(
        drive: Path, tmp_path: Path, profile: Profile) -> None:
    # SPEED carries a Toyota checksum: the masqueraded frames must pass it.
    out = tmp_path / 'speed.log'
    assert _masquerade(drive, out, '--signal', 'SPEED.SPEED', '--value', '150', *WINDOW) == 0
    before, _ = read_log(drive)
    after, _ = read_log(out)
    assert np.array_equal(before.time_ns, after.time_ns)
    assert np.array_equal(before.arbitration_id, after.arbitration_id)
    changed = np.nonzero((before.data != after.data).any(axis=1))[0]
    spec = profile.signals['SPEED.SPEED']
    assert set(before.key[changed].tolist()) == {spec.frame_key} and changed.shape[0] > 100
    db = cantools.database.load_file(str(VEHICLE / 'dbc/toyota_new_mc_pt.dbc'), strict=False)
    msg = db.get_message_by_frame_id(0xB4)
    for row in changed.tolist():
        old = msg.decode(bytes(before.data[row]), decode_choices=False)
        new = msg.decode(bytes(after.data[row]), decode_choices=False)
        assert new['SPEED'] == pytest.approx(150.0, abs=0.01)
        assert {k: v for k, v in new.items() if k not in ('SPEED', 'CHECKSUM')} == {
            k: v for k, v in old.items() if k not in ('SPEED', 'CHECKSUM')}
    check = next(c for c in profile.integrity if c.message == 'SPEED')
    assert check.checksum_spec is not None
    rows = after.data[changed]
    assert np.array_equal(decode_raw(rows, check.checksum_spec),
                          expected_checksum(check, rows, after.dlc[changed].astype(np.int64)))


def test_the_same_bytes_twice(drive: Path, tmp_path: Path) -> None:
    outs = [tmp_path / f'{k}' / 'rpm.log' for k in range(2)]
    for out in outs:
        out.parent.mkdir()
        assert _masquerade(drive, out, '--signal', 'ENGINE_RPM.RPM', '--value', '6500',
                           *WINDOW, '--ramp-s', '1') == 0
    assert outs[0].read_bytes() == outs[1].read_bytes()
    assert (outs[0].with_suffix('.labels.json').read_bytes()
            == outs[1].with_suffix('.labels.json').read_bytes())


@pytest.mark.parametrize(('args', 'message'), [
    (['--signal', 'ENGINE_RPM.RPMX', '--value', '1', *WINDOW],
     'error: --signal ENGINE_RPM.RPMX: not a signal of profile'),
    (['--signal', 'ENGINE_RPM.RPM', '--value', '1e9', *WINDOW],
     'error: --value 1000000000.0: ENGINE_RPM.RPM carries'),
    (['--signal', 'ENGINE_RPM.RPM', '--value', '1', '--start', '70', '--duration', '1'],
     'error: --signal ENGINE_RPM.RPM: no frame of its message (id 0x1C4) in the window'),
    (['--signal', 'ENGINE_RPM.RPM', '--value', 'nan', *WINDOW],
     'error: --value: must be a finite number'),
])
def test_bad_input_is_one_line(drive: Path, tmp_path: Path, args: list[str], message: str,
                               capsys: pytest.CaptureFixture[str]) -> None:
    assert _masquerade(drive, tmp_path / 'x.log', *args) == 2
    err = [line for line in capsys.readouterr().err.splitlines() if 'PCS_HUD' not in line]
    assert len(err) == 1 and err[0].startswith(message), err
    assert not (tmp_path / 'x.log').exists()


def test_encode_raw_is_the_inverse_of_decode_raw(profile: Profile) -> None:
    rng = np.random.Generator(np.random.PCG64(11))
    for spec in profile.signals.values():
        for _ in range(20):
            payload = bytes(rng.integers(0, 256, 8).tolist())
            width = 1 << spec.length
            raw = int(rng.integers(-(width // 2), width // 2)) if spec.signed else int(
                rng.integers(0, width))
            new = encode_raw(payload, spec, raw)
            row = np.frombuffer(new, np.uint8)[None, :]
            assert int(decode_raw(row, spec)[0]) == raw, spec.name
            # Every other bit as it was: writing the old raw value back gives the payload.
            old = int(decode_raw(np.frombuffer(payload, np.uint8)[None, :], spec)[0])
            assert encode_raw(new, spec, old) == payload, spec.name
