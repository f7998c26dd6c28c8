"""Issue 11 items 7-9: bad input of any package is one line `error: ...` and exit 2.

Every case drives `simdat` through `main(argv)` (in-process, real files) and checks that
nothing was started: no run folder, no model written. `--debug` (before or after the
subcommand) shows the traceback instead.
"""

from __future__ import annotations

import os
import subprocess
from pathlib import Path
from typing import Any

import pytest
import yaml
from graph_helpers import SHORT_SCENARIO

from simdat_ids.attacks.schema import MAX_ATTACK_FRAMES, MAX_BACKLOG_FRAMES, MAX_FRAMES_PER_TICK
from simdat_ids.cli import main as ids_main
from simdat_ids.detection.ids_client import DEFAULT_PROFILE, packaged
from simdat_ids.errors import IdsError, LogFormatError
from simdat_ids.evaluation.log_reader import MAX_LOG_BYTES
from simdat_supervisor.cli import main
from simdat_supervisor.run.graph_runner import executable
from simdat_supervisor.run.session import RunConfig, load_run_scenario
from simdat_vehicle.scenario.config import MAX_TICKS

PROFILE = packaged(DEFAULT_PROFILE)
ATTACK = {'type': 'flooding', 'start_tick': 10, 'duration_ticks': 20}


def _scenario(tmp_path: Path, **changes: Any) -> Path:
    doc = yaml.safe_load(SHORT_SCENARIO.read_text())
    for key, value in changes.items():
        if value is None:
            doc.pop(key, None)
        else:
            doc[key] = value
    path = tmp_path / 'scenario.yaml'
    path.write_text(yaml.safe_dump(doc), encoding='utf-8')
    return path


def _one_error(capsys: pytest.CaptureFixture[str], rc: int) -> str:
    err = capsys.readouterr().err
    assert rc == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('error: '), err
    return lines[0]


def _run(tmp_path: Path, capsys: pytest.CaptureFixture[str], scenario: Path,
         *extra: str) -> str:
    out = tmp_path / 'run'
    rc = main(['run', '--mode', 'inprocess', '--scenario', str(scenario), '--out', str(out),
               *extra])
    message = _one_error(capsys, rc)
    assert not out.exists()
    return message


@pytest.mark.parametrize(('changes', 'expected'), [
    # Item 7: bad attacks: / ids: entries were IdsError tracebacks.
    ({'attacks': [{**ATTACK, 'type': 'meteor'}]}, "attacks[0].type: 'meteor' is not one of"),
    ({'attacks': [{**ATTACK, 'frames': 3}]}, 'attacks[0].frames: unknown key (allowed: '),
    ({'attacks': [{'type': 'flooding'}]}, 'attacks[0].start_tick: missing (required)'),
    ({'ids': {'brust': 1}},
     'ids.brust: unknown key (allowed: model, profile, secoc_key, detector)'),
    ({'ids': {'secoc_key': 'xyz'}}, "ids.secoc_key: not hexadecimal: 'xyz'"),
    ({'ids': {'secoc_key': '00' * 8}}, 'ids.secoc_key: 8 bytes, AES-128 needs 16'),
    ({'ids': {'profile': 'missing.yaml'}}, 'missing.yaml: <file>: No such file'),
    # secoc_replay delay_ticks: -3 crashed with an IndexError at tick 500.
    ({'attacks': [{**ATTACK, 'type': 'secoc_replay', 'delay_ticks': -3}]},
     'attacks[0].delay_ticks: must be >= 0, got -3'),
    # Item 8: accepted silently before.
    ({'attacks': [{**ATTACK, 'start_tick': 10.7}]},
     'attacks[0].start_tick: expected an integer, got 10.7'),
    ({'attacks': [{**ATTACK, 'start_tick': 100}]},
     'attacks[0].start_tick: 100 is after the end of the scenario (100 ticks)'),
    ({'attacks': [{**ATTACK, 'type': 'suspension', 'ecu': 'gearbox'}]},
     "attacks[0].ecu: 'gearbox' is not a transmitting ECU of the network"),
    ({'attacks': [{**ATTACK, 'type': 'rpm_spoof', 'rpm': float('nan')}]},
     'attacks[0].rpm: must be finite, got nan'),
    ({'environment': None}, 'environment: missing (required)'),
    ({'environment': {'lanes': 3}}, 'environment.backend: missing (required)'),
    ({'name': None}, 'name: missing (required)'),
    # Item 9: stated limits.
    ({'duration_s': 1e12}, 'duration_s: must be <= 86400.0'),
    ({'tick_period_s': 1e-9}, 'tick_period_s: must be >= 0.001'),
    ({'environment': {'backend': 'highway', 'vehicles_count': 1_000_000}},
     'environment.vehicles_count: must be <= 50'),
    ({'attacks': [{**ATTACK, 'frames_per_tick': 1_000_000}]},
     f'attacks[0].frames_per_tick: must be <= {MAX_FRAMES_PER_TICK}'),
])
def test_bad_scenario_is_one_line_before_anything_starts(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], changes: dict[str, Any],
        expected: str) -> None:
    scenario = _scenario(tmp_path, **changes)
    message = _run(tmp_path, capsys, scenario)
    assert expected in message and str(scenario.name) in message, message


def test_planned_attack_frames_are_bounded(tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    flood = {'type': 'flooding', 'start_tick': 0, 'duration_ticks': 100_000,
             'frames_per_tick': MAX_FRAMES_PER_TICK}
    scenario = _scenario(tmp_path, duration_s=4000.0, attacks=[flood])
    message = _run(tmp_path, capsys, scenario)
    assert f'attacks: {200_000 * MAX_FRAMES_PER_TICK // 2} frames planned' in message
    assert f'more than the limit of {MAX_ATTACK_FRAMES}' in message


def test_bus_backlog_is_bounded(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # 200 frames per 20 ms tick on a 500 kbit/s bus that carries at most 90 of 8 bytes.
    flood = {'type': 'flooding', 'start_tick': 0, 'duration_ticks': 2000,
             'frames_per_tick': 200}
    message = _run(tmp_path, capsys, _scenario(tmp_path, duration_s=40.0, attacks=[flood]))
    assert 'attacks: 219819 frames more than the bus can carry (at most 90 frames per tick)' \
        in message and f'limit of {MAX_BACKLOG_FRAMES}' in message
    flood['duration_ticks'] = 500  # 55 000 frames of backlog: accepted
    scenario = _scenario(tmp_path, duration_s=40.0, attacks=[flood])
    assert load_run_scenario(RunConfig(scenario_path=scenario, output_dir=tmp_path / 'r'))


def test_planned_ticks_are_bounded_with_overrides(tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    message = _run(tmp_path, capsys, SHORT_SCENARIO, '--duration', '80000', '--tick-period',
                   '0.001')
    assert f'more than the limit of {MAX_TICKS}' in message


def test_attack_cut_off_by_a_shorter_run_is_a_warning(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    scenario = _scenario(tmp_path, attacks=[{**ATTACK, 'start_tick': 50}])
    rc = main(['run', '--mode', 'inprocess', '--scenario', str(scenario), '--out',
               str(tmp_path / 'run'), '--duration', '0.2', '--clients', 'powertrain,attacker'])
    err = capsys.readouterr().err
    assert rc == 0, err
    warnings = [line for line in err.splitlines() if line.startswith('warning: ')]
    assert warnings == [f'warning: {scenario}: attacks[0] (flooding) starts at tick 50, after '
                        'the end of this run (10 ticks): it is not injected']


@pytest.mark.parametrize('data', [
    'name: x\nduration_s: 2.0\n'.encode('utf-16'),
    b'\x7fELF\x02\x01\x01\x00' + bytes(range(256)),
    # An alias bomb in ids.secoc_key took 41 s and 3 GB.
    b'name: x\nduration_s: 2.0\nenvironment: {backend: kinematic}\n'
    b'a: &a ["00","00","00","00","00","00","00","00","00"]\n'
    b'b: &b [*a,*a,*a,*a,*a,*a,*a,*a,*a]\nc: &c [*b,*b,*b,*b,*b,*b,*b,*b,*b]\n'
    b'ids: {secoc_key: [*c,*c,*c,*c,*c,*c,*c,*c,*c]}\n',
])
def test_unsafe_scenario_file_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                          data: bytes) -> None:
    scenario = tmp_path / 'scenario.yaml'
    scenario.write_bytes(data)
    message = _run(tmp_path, capsys, scenario)
    assert f'{scenario}: <' in message


@pytest.mark.usefixtures('no_leftovers')
@pytest.mark.parametrize(('node', 'changes', 'expected'), [
    ('attacker', {'attacks': [{**ATTACK, 'type': 'secoc_replay', 'delay_ticks': -3}]},
     'attacks[0].delay_ticks: must be >= 0, got -3'),
    ('ids', {'ids': {'secoc_key': 'xyz'}}, "ids.secoc_key: not hexadecimal: 'xyz'"),
])
def test_node_started_by_hand_on_a_bad_scenario_is_one_line(
        tmp_path: Path, domain_id: int, node: str, changes: dict[str, Any],
        expected: str) -> None:
    scenario = _scenario(tmp_path, **changes)
    result = subprocess.run([str(executable('simdat_ids', node)), '--ros-args', '-p',
                             f'scenario:={scenario}'], capture_output=True, text=True,
                            timeout=120, env={**os.environ, 'ROS_DOMAIN_ID': str(domain_id)})
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('error: ') and expected in lines[0], lines


def _candump(tmp_path: Path) -> Path:
    lines = [f'({1000 + k * 0.01:.6f}) can0 0C0#{k % 256:02X}00000000000000'
             for k in range(400)]
    log = tmp_path / 'benign.log'
    log.write_text('\n'.join(lines) + '\n')
    return log


@pytest.mark.parametrize(('case', 'expected'), [
    ('blf_text', 'not a valid .blf log'),
    ('huge_log', f'bytes, larger than the limit of {MAX_LOG_BYTES} bytes for a CAN log'),
    ('binary_profile', '<file>: binary data'),
    ('utf16_profile', '<file>: UTF-16/32 text'),
    ('window_abc', "burst.window_s: expected a number, got 'abc'"),
    ('brust', 'brust: unknown key (allowed: '),
    ('huge_id', 'signals[1].id: 0xFFFFFFFFF is not a'),
    ('binary_labels', 'not a ROAD metadata.json'),
    ('train_until_inf', '--train-until: must be a finite number of seconds > 0, got inf'),
    ('train_until_all', 'none is left to score'),
])
def test_ids_eval_bad_input_is_one_line_exit_2(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], case: str, expected: str) -> None:
    log, profile, extra = _candump(tmp_path), PROFILE, ['--train-until', '1.0']
    text = PROFILE.read_text()
    if case == 'blf_text':
        log = tmp_path / 'capture.blf'
        log.write_text('this is not a BLF file\n' * 10)
    elif case == 'huge_log':
        with log.open('r+b') as stream:  # sparse: no disk space used
            stream.truncate(MAX_LOG_BYTES + 1)
    elif case == 'binary_profile':
        profile = tmp_path / 'p.yaml'
        profile.write_bytes(bytes(range(256)) * 4)
    elif case == 'utf16_profile':
        profile = tmp_path / 'p.yaml'
        profile.write_bytes(text.encode('utf-16'))
    elif case == 'window_abc':
        profile = tmp_path / 'p.yaml'
        profile.write_text(text.replace('burst: {window_s: 0.1', 'burst: {window_s: "abc"'))
    elif case == 'brust':
        profile = tmp_path / 'p.yaml'
        profile.write_text(text + 'brust: {window_s: 0.1}\n')
    elif case == 'huge_id':
        profile = tmp_path / 'p.yaml'
        profile.write_text(text.replace('  - EngineSpeed\n', '  - EngineSpeed\n  - {name: X, '
                                        'id: 0xFFFFFFFFF, start_bit: 0, length: 8}\n'))
    elif case == 'binary_labels':
        labels = tmp_path / 'metadata.json'
        labels.write_bytes(b'\xff\xfe\x00\x01' * 64)
        extra = ['--labels', str(labels)]
    elif case == 'train_until_inf':
        extra = ['--train-until', 'inf']
    elif case == 'train_until_all':
        extra = ['--train-until', '100']
    model = tmp_path / 'model.json'
    rc = main(['ids', 'eval', str(log), '--profile', str(profile), '--save-model', str(model),
               *extra])
    message = _one_error(capsys, rc)
    assert expected in message, message
    assert not model.exists()


def test_ids_eval_good_input_still_scores(tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(['ids', 'eval', str(_candump(tmp_path)), '--profile', str(PROFILE),
               '--train-until', '2.0'])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    assert 'training frames 200 (not scored), scored 200 frames' in captured.out


def test_standalone_ids_cli_has_the_same_exit_code(tmp_path: Path,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    rc = ids_main(['eval', str(tmp_path / 'missing.log'), '--profile', str(PROFILE)])
    assert 'missing.log' in _one_error(capsys, rc)


@pytest.mark.parametrize('argv', [
    ['--debug', 'ids', 'eval', 'MISSING', '--profile', str(PROFILE)],
    ['ids', 'eval', 'MISSING', '--profile', str(PROFILE), '--debug'],
])
def test_debug_shows_the_traceback_everywhere(tmp_path: Path, argv: list[str]) -> None:
    argv = [str(tmp_path / 'missing.log') if a == 'MISSING' else a for a in argv]
    with pytest.raises(LogFormatError):
        main(argv)


def test_debug_on_a_bad_scenario_raises(tmp_path: Path) -> None:
    scenario = _scenario(tmp_path, attacks=[{**ATTACK, 'type': 'meteor'}])
    with pytest.raises(Exception, match=r"attacks\[0\]\.type") as info:
        main(['--debug', 'run', '--mode', 'inprocess', '--scenario', str(scenario), '--out',
              str(tmp_path / 'run')])
    assert isinstance(info.value.__cause__, IdsError)
