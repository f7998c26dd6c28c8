"""Nodes run by hand (issue 11, items 11 and 14): real node processes, real DDS, real rclpy.

A bad step request is answered with an error and the node keeps serving; a client of another
scenario is refused by the supervisor, which names it and both digests: before the run when
the client's scenario_digest parameter answers, else at its first acknowledgement.
"""

from __future__ import annotations

import os
import subprocess
import time
from pathlib import Path
from typing import Any, Iterator

import pytest
import rclpy
from graph_helpers import GRAPH_TIMEOUT_S, ISOLATED_ENV, SHORT_SCENARIO, config
from rclpy.executors import SingleThreadedExecutor

from simdat_msgs.srv import BrakeStep
from simdat_supervisor.run.graph_runner import LockstepGraph, executable
from simdat_vehicle.scenario.config import DEFAULT_SCENARIO_PATH
from simdat_vehicle.scenario.digest import scenario_digest

pytestmark = pytest.mark.usefixtures('no_leftovers')
DEADLINE_S = 120.0
TICK_NS = 20_000_000


@pytest.fixture
def brake_node(domain_id: int) -> Iterator[subprocess.Popen[str]]:
    """The brake node from its installed executable (what `ros2 run simdat_vehicle brake` runs)."""
    env = {**os.environ, **ISOLATED_ENV, 'ROS_DOMAIN_ID': str(domain_id)}
    proc = subprocess.Popen([str(executable('simdat_vehicle', 'brake'))], env=env, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    yield proc
    proc.send_signal(2)
    try:
        proc.communicate(timeout=20)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()


class StepCaller:
    """A real rclpy client of /simdat/brake/step in the test's own context."""

    def __init__(self, domain_id: int) -> None:
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node('caller', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.client = self.node.create_client(BrakeStep, '/simdat/brake/step')

    def wait_for_service(self) -> None:
        deadline = time.monotonic() + DEADLINE_S
        while not self.client.service_is_ready():
            assert time.monotonic() < deadline, 'the brake node never served'
            self.executor.spin_once(timeout_sec=0.1)

    def call(self, **fields: Any) -> Any:
        request = BrakeStep.Request()
        for key, value in fields.items():
            setattr(request, key, value)
        future = self.client.call_async(request)
        deadline = time.monotonic() + DEADLINE_S
        while not future.done():
            assert time.monotonic() < deadline, 'no response'
            self.executor.spin_once(timeout_sec=0.1)
        return future.result()

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def test_bad_step_requests_are_answered_and_the_node_keeps_serving(
        brake_node: subprocess.Popen[str], domain_id: int) -> None:
    digest = scenario_digest(DEFAULT_SCENARIO_PATH)
    caller = StepCaller(domain_id)
    try:
        caller.wait_for_service()
        # `ros2 service call /simdat/brake/step simdat_msgs/srv/BrakeStep "{tick: 5}"`
        bare = caller.call(tick=5)
        assert 'scenario digest (none)' in bare.error and bare.scenario_digest == digest
        skipped = caller.call(tick=5, scenario_digest=digest, tick_period_ns=TICK_NS)
        assert skipped.error == 'brake: got tick 5 after none'
        assert brake_node.poll() is None
        first = caller.call(tick=0, seed=9, scenario_digest=digest, tick_period_ns=TICK_NS)
        assert first.error == '' and first.tick == 0 and first.seed == 9
        assert first.state.tick == 0
        other_seed = caller.call(tick=1, seed=8, scenario_digest=digest, tick_period_ns=TICK_NS)
        assert 'seed 8 in a run of seed 9' in other_seed.error and other_seed.seed == 9
        second = caller.call(tick=1, seed=9, scenario_digest=digest, tick_period_ns=TICK_NS)
        assert second.error == '' and second.state.tick == 1
    finally:
        caller.close()
    assert brake_node.poll() is None, 'the node died'


def test_supervisor_refuses_a_client_of_another_scenario(tmp_path: Path,
                                                         domain_id: int) -> None:
    # The brake node started as the README used to show it: no -p scenario:= (default drive).
    cfg = config(tmp_path / 'mismatch', clients=('brake', 'sensor'))
    lines: list[str] = []
    with LockstepGraph(cfg, domain_id=domain_id, env=ISOLATED_ENV, log=lines.append,
                       client_params={'brake': {'scenario': str(DEFAULT_SCENARIO_PATH)}}
                       ) as graph:
        graph.start_clients()
        graph.start_supervisor()
        result = graph.wait_supervisor(GRAPH_TIMEOUT_S)
    assert result.returncode == 2, lines[-20:]
    errors = [line for line in lines if line.startswith('[supervisor]') and 'error: ' in line]
    assert len(errors) == 1, lines[-20:]
    assert 'brake: runs scenario digest ' + scenario_digest(DEFAULT_SCENARIO_PATH) in errors[0]
    assert scenario_digest(SHORT_SCENARIO) in errors[0]
    assert 'sensor' not in errors[0]
    assert not cfg.output_dir.exists()  # refused before anything was recorded


def test_a_renamed_client_of_another_scenario_is_refused_at_its_first_ack(
        tmp_path: Path, domain_id: int) -> None:
    # Renamed (-r __node:=...), the brake node's scenario_digest parameter is not where the
    # supervisor looks before the run: the digest in its first acknowledgement refuses it.
    cfg = config(tmp_path / 'renamed', clients=('brake', 'sensor'))
    env = {**os.environ, **ISOLATED_ENV, 'ROS_DOMAIN_ID': str(domain_id)}
    brake = subprocess.Popen([str(executable('simdat_vehicle', 'brake')), '--ros-args', '-r',
                              '__node:=brake_renamed', '-p', 'exit_on_run_end:=true'],
                             env=env, text=True, stdout=subprocess.PIPE,
                             stderr=subprocess.STDOUT)
    lines: list[str] = []
    try:
        with LockstepGraph(cfg, domain_id=domain_id, env=ISOLATED_ENV,
                           log=lines.append) as graph:
            graph.start_clients(['sensor'])
            graph.start_supervisor()
            result = graph.wait_supervisor(GRAPH_TIMEOUT_S)
        brake_log, _ = brake.communicate(timeout=60)  # it ends with the run
    finally:
        if brake.poll() is None:
            brake.kill()
            brake.communicate()
    assert result.returncode == 2, lines[-20:]
    errors = [line for line in lines if line.startswith('[supervisor]') and 'error: ' in line]
    assert len(errors) == 1 and 'brake: runs scenario digest ' + scenario_digest(
        DEFAULT_SCENARIO_PATH) in errors[0], lines[-20:]
    assert 'tick 0 refused' in brake_log and brake.returncode == 0


def test_the_frame_columns_form_answers_as_the_canframe_form(
        brake_node: subprocess.Popen[str], domain_id: int) -> None:
    # The .srv's two frame forms (frame_columns): the same request in each gives the same
    # acknowledgement; a request in both forms at once is refused; the supervisor's
    # parameter read marks the node as one that takes columns.
    from simdat_supervisor.ros.transport import RosTransport
    from simdat_supervisor.run.clients import client_specs
    from simdat_vehicle.can.frame import CanFrame
    from simdat_vehicle.ros.msg_conversion import (
        frame_columns,
        frame_from_msg,
        frame_to_msg,
        frames_from_columns,
    )
    digest = scenario_digest(DEFAULT_SCENARIO_PATH)
    rx = [CanFrame(0x1A0, bytes(range(8)), False, 'powertrain', 0, 100, 900),
          CanFrame(0x12345, b'\x01', True, 'sensor', 0, 200, 1800),
          CanFrame(0x7FF, b'', False, '', 0, 300, 2500)]
    caller = StepCaller(domain_id)
    try:
        caller.wait_for_service()
        names = ('rx_tick', 'rx_queued_time_ns', 'rx_bus_time_ns', 'rx_arbitration_id',
                 'rx_is_extended_id', 'rx_dlc', 'rx_data', 'rx_sender')
        columns = dict(zip(names, frame_columns(rx), strict=True))
        answers: dict[bool, list[Any]] = {False: [], True: []}
        for use_columns in (False, True):   # tick 0 resets the node: both runs start afresh
            for tick in range(8):
                common = {'tick': tick, 'seed': 9, 'scenario_digest': digest,
                          'tick_period_ns': TICK_NS}
                answers[use_columns].append(
                    caller.call(**common, frame_columns=True, **columns) if use_columns else
                    caller.call(**common, rx_frames=[frame_to_msg(f) for f in rx]))
        sent = 0
        for classic, columnar in zip(answers[False], answers[True], strict=True):
            assert classic.error == columnar.error == ''
            assert not columnar.tx_frames and not len(classic.tx_tick)
            assert tuple(map(frame_from_msg, classic.tx_frames)) == frames_from_columns(
                columnar, 'tx_')
            assert classic.state == columnar.state
            sent += len(classic.tx_frames)
        assert sent > 0   # the brake ECU sends within 8 ticks: the tx columns were compared
        common = {'tick': 8, 'seed': 9, 'scenario_digest': digest, 'tick_period_ns': TICK_NS}
        both = caller.call(**common, frame_columns=True, rx_frames=[frame_to_msg(rx[0])],
                           **columns)
        assert 'rx_frames is not empty' in both.error
        unset = caller.call(**common, **columns)
        assert 'frame_columns is false' in unset.error
        transport = RosTransport(caller.node, caller.executor, client_specs(['brake']), 60.0,
                                 'abort')
        transport.wait_for_services(DEADLINE_S)
        transport.check_scenarios(digest, timeout_s=DEADLINE_S)
        assert transport.columnar == {'brake'}
    finally:
        caller.close()
    assert brake_node.poll() is None, 'the node died'
