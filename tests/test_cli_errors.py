"""Bad input to `simdat run` and to the nodes: one line naming the problem, exit code 2."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from graph_helpers import SHORT_SCENARIO

from simdat_supervisor.run.graph_runner import executable

pytestmark = pytest.mark.usefixtures('no_leftovers')


def _simdat(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, '-m', 'simdat_supervisor.cli', *args],
                          capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize('args, message', [
    (['--clients', 'brake,foo'], "clients: unknown client 'foo'"),
    (['--scenario', '/nonexistent/drive.yaml'], '/nonexistent/drive.yaml'),
    (['--tick-period', '5'], 'tick_period_s: 5.0 must be in'),
    (['--seed', '-3'], 'seed: -3 is not in'),
])
def test_run_rejects_bad_input_in_one_line(tmp_path: Path, args: list[str],
                                           message: str) -> None:
    result = _simdat('run', '--scenario', str(SHORT_SCENARIO), '--out', str(tmp_path / 'r'),
                     *args)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('error: ') and message in lines[0], lines
    assert not (tmp_path / 'r').exists()


def test_bad_scenario_value_names_the_key(tmp_path: Path) -> None:
    bad = tmp_path / 'bad.yaml'
    bad.write_text(SHORT_SCENARIO.read_text().replace('duration_s: 2.0', 'duration_s: -1'))
    result = _simdat('run', '--mode', 'inprocess', '--scenario', str(bad), '--out',
                     str(tmp_path / 'r'))
    assert result.returncode == 2
    assert 'duration_s' in result.stderr and result.stderr.count('\n') == 1


@pytest.mark.parametrize('param, message', [
    ('stall_policy:=never', "stall_policy: 'never' is not one of wait, abort"),
    ('clients:=[brake,bogus]', "clients: unknown client 'bogus'"),
])
def test_supervisor_node_rejects_bad_parameters(tmp_path: Path, domain_id: int, param: str,
                                               message: str) -> None:
    command = [str(executable('simdat_supervisor', 'supervisor')), '--ros-args', '-p', param,
               '-p', f'output_dir:={tmp_path / "r"}']
    result = subprocess.run(command, capture_output=True, text=True, timeout=120,
                            env={**os.environ, 'ROS_DOMAIN_ID': str(domain_id)})
    assert result.returncode == 2
    assert message in result.stdout + result.stderr
