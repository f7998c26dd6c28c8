"""LeanExecutor (simdat_vehicle/ros/lean_executor.py) serves what rclpy's executor serves.

Real rclpy, real DDS, each test its own Context and domain: service calls and responses,
parameter services (what `ros2 param get/set/list` calls), topics, timers, entities created
or destroyed after the first spin (the cached wait set is rebuilt), ``async def`` callbacks,
``create_task`` and ``spin_until_future_complete``, and shutdown of the context.
"""

from __future__ import annotations

import threading
import time
from typing import Any, Callable, Iterator

import pytest
import rclpy
from builtin_interfaces.msg import Time
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.executors import ExternalShutdownException
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from std_msgs.msg import String

from simdat_msgs.srv import BrakeStep
from simdat_vehicle.ros.lean_executor import LeanExecutor, make_executor

DEADLINE_S = 60.0


class Graph:
    """A server node and a caller node in one context, spun by one LeanExecutor."""

    def __init__(self, domain_id: int) -> None:
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.server = rclpy.create_node('lean_server', context=self.context)
        self.caller = rclpy.create_node('lean_caller', context=self.context)
        self.executor = LeanExecutor(context=self.context)
        self.executor.add_node(self.server)
        self.executor.add_node(self.caller)

    def spin_until(self, done: Callable[[], bool], what: str) -> None:
        deadline = time.monotonic() + DEADLINE_S
        while not done():
            assert time.monotonic() < deadline, f'never happened: {what}'
            self.executor.spin_once(timeout_sec=0.05)

    def call(self, client: Any, request: Any) -> Any:
        self.spin_until(client.service_is_ready, f'{client.srv_name} available')
        future = client.call_async(request)
        self.spin_until(future.done, f'{client.srv_name} response')
        return future.result()

    def close(self) -> None:
        self.executor.shutdown()
        self.server.destroy_node()
        self.caller.destroy_node()
        rclpy.try_shutdown(context=self.context)


@pytest.fixture
def graph(domain_id: int) -> Iterator[Graph]:
    g = Graph(domain_id)
    yield g
    g.close()


def _echo_tick(request: Any, response: Any) -> Any:
    response.tick = request.tick + 1
    response.error = 'echo'
    return response


def test_service_calls_are_answered_in_order_of_their_sequence_numbers(graph: Graph) -> None:
    graph.server.create_service(BrakeStep, '/lean/step', _echo_tick)
    client = graph.caller.create_client(BrakeStep, '/lean/step')
    graph.spin_until(client.service_is_ready, 'service available')
    futures = [client.call_async(BrakeStep.Request(tick=k)) for k in range(5)]
    graph.spin_until(lambda: all(f.done() for f in futures), 'five responses')
    assert [f.result().tick for f in futures] == [1, 2, 3, 4, 5]
    assert {f.result().error for f in futures} == {'echo'}
    assert not client._pending_requests   # done-callbacks ran: nothing left pending


def test_parameter_services_answer_get_set_and_list(graph: Graph) -> None:
    graph.server.declare_parameter('step_delay_s', 0.0)
    params = AsyncParameterClient(graph.caller, 'lean_server')
    graph.spin_until(lambda: params.services_are_ready(), 'parameter services')
    listed = params.list_parameters()
    graph.spin_until(listed.done, 'list_parameters')
    assert 'step_delay_s' in listed.result().result.names
    setting = params.set_parameters([Parameter('step_delay_s', value=0.25)])
    graph.spin_until(setting.done, 'set_parameters')
    assert setting.result().results[0].successful
    got = params.get_parameters(['step_delay_s'])
    graph.spin_until(got.done, 'get_parameters')
    assert got.result().values[0].double_value == 0.25
    assert graph.server.get_parameter('step_delay_s').value == 0.25


def test_entities_created_and_destroyed_after_spinning_are_served(graph: Graph) -> None:
    received: list[str] = []
    graph.server.create_subscription(String, '/lean/topic', lambda m: received.append(m.data),
                                     10)
    publisher = graph.caller.create_publisher(String, '/lean/topic', 10)
    graph.spin_until(lambda: publisher.get_subscription_count() > 0, 'subscriber matched')
    publisher.publish(String(data='one'))
    graph.spin_until(lambda: received == ['one'], 'first message')
    # A service and a client created now: the cached wait set must be rebuilt to see them.
    service = graph.server.create_service(BrakeStep, '/lean/late', _echo_tick)
    client = graph.caller.create_client(BrakeStep, '/lean/late')
    assert graph.call(client, BrakeStep.Request(tick=41)).tick == 42
    graph.caller.destroy_client(client)
    graph.server.destroy_service(service)
    publisher.publish(String(data='two'))   # the rebuilt wait set still serves the rest
    graph.spin_until(lambda: received == ['one', 'two'], 'second message')


def test_timers_async_callbacks_tasks_and_spin_until_future_complete(graph: Graph) -> None:
    fired: list[int] = []
    timer = graph.server.create_timer(0.01, lambda: fired.append(1))
    graph.spin_until(lambda: len(fired) >= 3, 'three timer callbacks')
    timer.cancel()
    inner = graph.caller.create_client(BrakeStep, '/lean/inner')
    graph.server.create_service(BrakeStep, '/lean/inner', _echo_tick)

    async def outer_cb(request: Any, response: Any) -> Any:   # awaits another service
        inner_response = await inner.call_async(BrakeStep.Request(tick=request.tick * 10))
        response.tick = inner_response.tick
        return response
    graph.server.create_service(BrakeStep, '/lean/outer', outer_cb)
    outer = graph.caller.create_client(BrakeStep, '/lean/outer')
    graph.spin_until(inner.service_is_ready, 'inner service')
    assert graph.call(outer, BrakeStep.Request(tick=3)).tick == 31
    task = graph.executor.create_task(lambda: 'done')
    graph.executor.spin_until_future_complete(task, timeout_sec=DEADLINE_S)
    assert task.result() == 'done'
    future = outer.call_async(BrakeStep.Request(tick=4))
    graph.executor.spin_until_future_complete(future, timeout_sec=DEADLINE_S)
    assert future.result().tick == 41


def test_qos_events_are_reported_also_to_an_idle_node(graph: Graph) -> None:
    # A reliable subscription to a best-effort publisher: the incompatible-QoS event handler
    # joins the wait set only every EVENT_POLL_S, and even with nothing else to wake for.
    events: list[Any] = []
    graph.server.create_subscription(
        String, '/lean/qos', lambda _: None,
        QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE),
        event_callbacks=SubscriptionEventCallbacks(incompatible_qos=events.append))
    graph.caller.create_publisher(
        String, '/lean/qos', QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
    deadline = time.monotonic() + DEADLINE_S
    unblock = threading.Timer(DEADLINE_S, graph.executor.wake)   # a missed event fails
    unblock.start()
    try:
        while not events and time.monotonic() < deadline:
            graph.executor.spin_once(timeout_sec=None)   # blocks: only the event can end it
    finally:
        unblock.cancel()
    assert events and events[0].total_count >= 1, 'no incompatible-QoS event'


def test_use_sim_time_follows_clock_without_waking_for_it(graph: Graph) -> None:
    graph.server.set_parameters([Parameter('use_sim_time', value=True)])
    clock_pub = graph.caller.create_publisher(
        Clock, '/clock', QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
    graph.spin_until(lambda: clock_pub.get_subscription_count() > 0, '/clock matched')
    graph.server.create_service(BrakeStep, '/lean/now', lambda request, response: (
        setattr(response, 'tick', graph.server.get_clock().now().nanoseconds // 10**9)
        or response))
    client = graph.caller.create_client(BrakeStep, '/lean/now')
    graph.spin_until(client.service_is_ready, 'service available')
    for sec in (7, 8, 9):   # /clock, then requests: served with that clock once it is in
        clock_pub.publish(Clock(clock=Time(sec=sec)))
        deadline = time.monotonic() + DEADLINE_S
        while graph.call(client, BrakeStep.Request()).tick != sec:
            assert time.monotonic() < deadline, f'the node never saw /clock {sec} s'
    clock_pub.publish(Clock(clock=Time(sec=20)))   # an idle node still takes it
    deadline = time.monotonic() + DEADLINE_S
    while graph.server.get_clock().now().nanoseconds != 20 * 10**9:
        assert time.monotonic() < deadline, 'the node never took /clock'
        graph.executor.spin_once(timeout_sec=None)


def test_a_shut_down_context_ends_the_spin(graph: Graph) -> None:
    graph.server.create_service(BrakeStep, '/lean/step', _echo_tick)
    graph.executor.spin_once(timeout_sec=0.01)
    rclpy.shutdown(context=graph.context)
    with pytest.raises(ExternalShutdownException):
        graph.executor.spin_once(timeout_sec=0.01)


def test_simdat_executor_selects_rclpy_executors(monkeypatch: pytest.MonkeyPatch) -> None:
    from rclpy.executors import SingleThreadedExecutor
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        for choice, kind in (('lean', LeanExecutor), ('single', SingleThreadedExecutor)):
            monkeypatch.setenv('SIMDAT_EXECUTOR', choice)
            executor = make_executor(context)
            assert type(executor) is kind
            executor.shutdown()
        monkeypatch.setenv('SIMDAT_EXECUTOR', 'events')
        executor = make_executor(context, events=False)   # the supervisor's: never events
        assert type(executor) is SingleThreadedExecutor
        executor.shutdown()
        monkeypatch.setenv('SIMDAT_EXECUTOR', 'fast')
        with pytest.raises(ValueError, match='SIMDAT_EXECUTOR'):
            make_executor(context)
    finally:
        rclpy.try_shutdown(context=context)
