"""Node parameters and help by hand (issue 11, items 12 and 15): real node processes, real DDS.

Type mistakes are one `error:` line with exit code 2; `--help` lists the parameters without
starting ROS; a running supervisor shows the values in effect (`ros2 param get`) and every
parameter's descriptor (`ros2 param describe`), its clients derived from the scenario.
"""

from __future__ import annotations

import os
import subprocess
import time
from pathlib import Path
from typing import Any, Iterator

import pytest
import rclpy
from graph_helpers import ISOLATED_ENV
from rcl_interfaces.msg import ParameterType
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.task import Future

from simdat_ids.demo import DEMO_SCENARIO_PATH
from simdat_supervisor.run.graph_runner import executable

pytestmark = pytest.mark.usefixtures('no_leftovers')
DEADLINE_S = 120.0
SUPERVISOR = ('simdat_supervisor', 'supervisor')
BRAKE = ('simdat_vehicle', 'brake')
SUPERVISOR_PARAMS = ('scenario', 'output_dir', 'seed', 'duration_s', 'tick_period_s', 'clients',
                     'stall_timeout_s', 'stall_policy', 'startup_timeout_s', 'interconnect',
                     'mode', 'can_interface', 'can_channel', 'can_options', 'cpu_wake_latency_us')


def _run(node: tuple[str, str], *args: str, domain_id: int) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, **ISOLATED_ENV, 'ROS_DOMAIN_ID': str(domain_id)}
    return subprocess.run([str(executable(*node)), *args], capture_output=True, text=True,
                          timeout=DEADLINE_S, env=env)


@pytest.mark.parametrize('node, param, message', [
    (SUPERVISOR, 'clients:=brake', 'clients: expected a string array, e.g. clients:=[brake,bus]'
     ", got a string 'brake'"),
    (SUPERVISOR, 'clients:=[]', 'clients: no value (an empty list has no type)'),
    (SUPERVISOR, 'clients:=[brake,brake]', 'clients: a client is listed twice'),
    (SUPERVISOR, 'seed:=abc', "seed: expected an integer, e.g. seed:=42, got a string 'abc'"),
    (SUPERVISOR, 'seed:=-3', 'seed: -3 is below the minimum (range 0 .. 9223372036854775807)'),
    (SUPERVISOR, 'duration_s:=5', 'duration_s: expected a double, e.g. duration_s:=5.0, got an '
     'integer 5'),
    (SUPERVISOR, 'tick_period_s:=-1.0', 'tick_period_s: -1.0 is below the minimum (range 0.001 '
     '.. 1)'),
    (SUPERVISOR, 'scenario:=/nonexistent.yaml', '/nonexistent.yaml'),
    (SUPERVISOR, 'cpu_wake_latency_us:=-2', 'cpu_wake_latency_us: -2 is below the minimum '
     '(range -1 .. 2147483647)'),
    (BRAKE, 'step_delay_s:=-1.0', 'step_delay_s: -1.0 is below the minimum (range 0 .. 3600)'),
    (BRAKE, 'exit_on_run_end:=3', 'exit_on_run_end: expected a bool'),
    (BRAKE, 'mode:=sync', "mode: 'sync' is not one of lockstep, async"),
])
def test_parameter_mistakes_are_one_line(node: tuple[str, str], param: str, message: str,
                                         tmp_path: Path, domain_id: int) -> None:
    result = _run(node, '--ros-args', '-p', param, '-p', f'output_dir:={tmp_path / "r"}',
                  domain_id=domain_id)
    assert result.returncode == 2, result.stdout + result.stderr
    lines = (result.stdout + result.stderr).strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('error: ') and message in lines[0], lines
    assert not (tmp_path / 'r').exists()


@pytest.mark.parametrize('node, params', [(SUPERVISOR, SUPERVISOR_PARAMS),
                                          (BRAKE, ('scenario', 'step_delay_s',
                                                   'exit_on_run_end', 'mode'))])
@pytest.mark.parametrize('args', [('--help',), ('--ros-args', '--help')])
def test_help_lists_every_parameter(node: tuple[str, str], params: tuple[str, ...],
                                    args: tuple[str, ...], domain_id: int) -> None:
    result = _run(node, *args, domain_id=domain_id)
    assert result.returncode == 0 and result.stderr == '', result.stderr
    listed = [line.split()[0] for line in result.stdout.splitlines()
              if line.startswith('  ') and not line.startswith('   ')]
    assert listed == list(params)
    assert result.stdout.startswith(f'usage: {node[1]} [--ros-args -p NAME:=VALUE ...]')


class ParamCaller:
    """`ros2 param get/describe/set` through rclpy's parameter client, in the test's context."""

    def __init__(self, domain_id: int, target: str) -> None:
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node(f'param_caller_{target}', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.client = AsyncParameterClient(self.node, target)

    def wait(self, future: Future | None = None) -> Any:
        deadline = time.monotonic() + DEADLINE_S
        while not (future.done() if future is not None else self.client.services_are_ready()):
            assert time.monotonic() < deadline, 'no answer'
            self.executor.spin_once(timeout_sec=0.1)
        return future.result() if future is not None else None

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


@pytest.fixture
def waiting_supervisor(tmp_path: Path, domain_id: int) -> Iterator[subprocess.Popen[str]]:
    """A supervisor started by hand on the demo (it has attacks), waiting for its clients."""
    env = {**os.environ, **ISOLATED_ENV, 'ROS_DOMAIN_ID': str(domain_id)}
    proc = subprocess.Popen([str(executable(*SUPERVISOR)), '--ros-args', '-p',
                             f'scenario:={DEMO_SCENARIO_PATH}', '-p',
                             f'output_dir:={tmp_path / "run"}'], env=env, text=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    yield proc
    proc.send_signal(2)
    try:
        proc.wait(timeout=20)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


def test_supervisor_shows_values_in_effect_and_descriptors(
        waiting_supervisor: subprocess.Popen[str], domain_id: int) -> None:
    caller = ParamCaller(domain_id, 'supervisor')
    try:
        caller.wait()
        got = caller.wait(caller.client.get_parameters(['tick_period_s', 'duration_s',
                                                        'clients']))
        tick_period, duration, clients = got.values
        assert tick_period.double_value == 0.02  # the scenario's, not a 0.0 placeholder
        assert duration.double_value == 30.0
        assert list(clients.string_array_value) == ['attacker', 'brake', 'bus', 'ids',
                                                    'powertrain', 'sensor']
        described = caller.wait(caller.client.describe_parameters(list(SUPERVISOR_PARAMS)))
        by_name = {d.name: d for d in described.descriptors}
        assert all(by_name[name].description for name in SUPERVISOR_PARAMS)
        assert all(by_name[name].read_only for name in SUPERVISOR_PARAMS)
        period = by_name['tick_period_s']
        assert period.type == ParameterType.PARAMETER_DOUBLE
        assert (period.floating_point_range[0].from_value,
                period.floating_point_range[0].to_value) == (0.001, 1.0)
        assert by_name['seed'].integer_range[0].from_value == 0
        assert 'wait, abort' in by_name['stall_policy'].additional_constraints
    finally:
        caller.close()
    assert waiting_supervisor.poll() is None  # still waiting for its clients


def test_client_step_delay_is_validated_when_set_at_run_time(domain_id: int) -> None:
    env = {**os.environ, **ISOLATED_ENV, 'ROS_DOMAIN_ID': str(domain_id)}
    proc = subprocess.Popen([str(executable(*BRAKE))], env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    caller = ParamCaller(domain_id, 'brake')
    try:
        caller.wait()
        bad, good = caller.wait(caller.client.set_parameters([
            Parameter('step_delay_s', value=-1.0), Parameter('step_delay_s', value=0.25)
        ])).results
        assert not bad.successful and 'step_delay_s' in bad.reason
        assert good.successful
        got = caller.wait(caller.client.get_parameters(['step_delay_s']))
        assert got.values[0].double_value == 0.25
        read_only = caller.wait(caller.client.set_parameters([
            Parameter('scenario', value='/tmp/other.yaml')])).results[0]
        assert not read_only.successful
    finally:
        caller.close()
        proc.send_signal(2)
        proc.wait(timeout=20)


def test_an_unknown_parameter_is_named_not_silently_ignored(domain_id: int) -> None:
    env = {**os.environ, **ISOLATED_ENV, 'ROS_DOMAIN_ID': str(domain_id)}
    proc = subprocess.Popen([str(executable(*BRAKE)), '--ros-args', '-p', 'step_dealy_s:=1.0'],
                            env=env, text=True, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT)
    try:
        assert proc.stdout is not None
        for line in proc.stdout:  # the warning comes before the node starts serving
            if 'serving /simdat/brake/step' in line:
                pytest.fail('no warning before the node served')
            if "unknown parameter 'step_dealy_s' ignored (see brake --help)" in line:
                break
        else:
            pytest.fail('the node exited without the warning')
    finally:
        proc.send_signal(2)
        proc.communicate(timeout=20)
