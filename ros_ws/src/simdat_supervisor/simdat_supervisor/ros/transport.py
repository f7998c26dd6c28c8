"""The lockstep transport over ROS 2: concurrent step-service calls and the ack barrier."""

from __future__ import annotations

import importlib
import os
import time
from typing import Any, Callable, Mapping

from rcl_interfaces.msg import ParameterType
from rcl_interfaces.srv import GetParameters
from rclpy.client import Client
from rclpy.executors import Executor
from rclpy.node import Node
from rclpy.task import Future

from simdat_supervisor.errors import ConfigError, SimdatError, StallError
from simdat_supervisor.lockstep.engine import Ahead
from simdat_supervisor.run.clients import ClientSpec
from simdat_supervisor.run.interrupt import RunInterrupted
from simdat_vehicle.can.frame import CanFrame
from simdat_vehicle.errors import VehicleError
from simdat_vehicle.protocol.step import (
    StepRequest,
    StepResult,
    check_ack,
    check_scenario_digest,
)
from simdat_vehicle.ros.msg_conversion import (
    frame_columns,
    frame_from_msg,
    frame_to_msg,
    frames_from_columns,
    from_msg,
    has_frame_columns,
    set_frame_columns,
    world_to_msg,
)
from simdat_vehicle.ros.step_service_node import COLUMNS_PARAM, DIGEST_PARAM

STALL_POLICIES = ('wait', 'abort')
_SPIN_SLICE_S = 0.05


def wait_until_found(node: Node, executor: Executor, missing: Callable[[], list[str]],
                     timeout_s: float) -> None:
    """Spin until ``missing()`` is empty, naming what is still missing every 2 s.

    ``timeout_s`` <= 0 waits forever; otherwise a StallError names what never appeared.
    """
    start = last_report = time.monotonic()
    while True:
        names = missing()
        if not names:
            return
        now = time.monotonic()
        if timeout_s > 0.0 and now - start > timeout_s:
            raise StallError(f'clients not found after {timeout_s:.0f} s: {", ".join(names)}')
        if now - last_report >= 2.0:
            node.get_logger().info(f'waiting for clients: {", ".join(names)}')
            last_report = now
        executor.spin_once(timeout_sec=_SPIN_SLICE_S)


def refuse_other_supervisors(node: Node, executor: Executor, clock_topic: str,
                             settle_s: float = 1.0) -> None:
    """ConfigError if another supervisor (a second /clock publisher) is on this domain.

    Two lockstep runs on one ROS_DOMAIN_ID would step each other's clients. Called once the
    clients are found (discovery has reached them, so it has reached a running supervisor
    too), after ``settle_s`` more of wall-clock spinning for late discovery.
    """
    deadline = time.monotonic() + settle_s
    while True:
        publishers = node.count_publishers(clock_topic)   # ours included
        if publishers > 1:
            domain = os.environ.get('ROS_DOMAIN_ID', '0')
            raise ConfigError(f'another supervisor is running on ROS_DOMAIN_ID={domain} '
                              f'({publishers - 1} other {clock_topic} publisher); two lockstep '
                              'runs on one domain would step each other\'s clients: give this '
                              'run its own ROS_DOMAIN_ID (simdat run does) or stop the other')
        if time.monotonic() >= deadline:
            return
        executor.spin_once(timeout_sec=_SPIN_SLICE_S)


def service_class(type_name: str) -> Any:
    """'simdat_msgs/srv/BrakeStep' -> the generated service class."""
    package, _, name = type_name.split('/')
    return getattr(importlib.import_module(f'{package}.srv'), name)


def columns_pay(spec: ClientSpec) -> bool:
    """Whether a client that reads the frame_columns form is sent it: only one that takes
    every frame (the bus, the ids). With a filtered handful, the 16 arrays cost more than the
    frame objects they save (bench/step_path.py: the bus 76 -> 32 us per request, the brake
    29 -> 31)."""
    return spec.rx_ids is None


class RosTransport:
    """Sends REQUEST(k) to every client concurrently and waits for all Ack(c, k).

    A client that has not answered after ``stall_timeout_s`` of wall time is reported by
    name; with policy 'wait' the clock is held and the report repeats, with 'abort' a
    StallError ends the run. Wall time is used for this diagnostic only. ``stop_requested``
    (a Ctrl-C) ends the wait with RunInterrupted: the tick in flight is not committed.
    """

    def __init__(self, node: Node, executor: Executor, specs: tuple[ClientSpec, ...],
                 stall_timeout_s: float, stall_policy: str,
                 stop_requested: Callable[[], bool] = lambda: False) -> None:
        if stall_policy not in STALL_POLICIES:
            raise SimdatError(f'stall_policy: {stall_policy!r} is not one of {STALL_POLICIES}')
        self._node = node
        self._executor = executor
        self._specs = specs
        self._stall_timeout_s = stall_timeout_s
        self._stall_policy = stall_policy
        self._stop_requested = stop_requested
        self._clients: dict[str, Client] = {
            spec.name: node.create_client(service_class(spec.service_type), spec.service_name)
            for spec in specs}
        self._messages: dict[str, Any] = {}   # one request message per client, reused
        # Clients whose frame_columns parameter read true (check_scenarios); an outside node
        # gets CanFrame[]. Of those, only the ones columns pay for (columns_pay).
        self.columnar: frozenset[str] = frozenset()
        self._columns = {spec.name: columns_pay(spec) for spec in specs}

    def missing_services(self) -> list[str]:
        """Clients whose step service is not available yet."""
        return [name for name, client in self._clients.items() if not client.service_is_ready()]

    def wait_for_services(self, timeout_s: float) -> None:
        """Block until every declared client serves its step service (any start order)."""
        wait_until_found(self._node, self._executor, self.missing_services, timeout_s)

    def check_scenarios(self, scenario_digest: str, timeout_s: float = 5.0) -> None:
        """Before anything is recorded: refuse a client that runs another scenario.

        Reads each client node's read-only ``scenario_digest`` parameter (its node name is
        its client name). A client whose parameter service does not answer within
        ``timeout_s`` (a remapped node name) is checked by its first acknowledgement instead.
        The same answer says whether the client reads the frame_columns form (``columnar``).
        """
        # One get_parameters client per node, destroyed after the check: left alive, every
        # spin of the run would wait on it (an AsyncParameterClient would leave six).
        askers = {spec.name: self._node.create_client(GetParameters,
                                                      f'/{spec.name}/get_parameters')
                  for spec in self._specs}
        futures: dict[str, Future] = {}
        deadline = time.monotonic() + timeout_s
        try:
            while time.monotonic() < deadline:
                for name, asker in askers.items():
                    if name not in futures and asker.service_is_ready():
                        futures[name] = asker.call_async(
                            GetParameters.Request(names=[DIGEST_PARAM, COLUMNS_PARAM]))
                if len(futures) == len(askers) and all(f.done() for f in futures.values()):
                    break
                self._executor.spin_once(timeout_sec=_SPIN_SLICE_S)
        finally:
            for asker in askers.values():
                self._node.destroy_client(asker)
        columnar = set()
        for name in sorted(futures):
            future = futures[name]
            values = future.result().values if future.done() else []
            if (len(values) > 1 and values[1].type == ParameterType.PARAMETER_BOOL
                    and values[1].bool_value):
                columnar.add(name)
            if values and values[0].type == ParameterType.PARAMETER_STRING:
                try:
                    check_scenario_digest(name, scenario_digest, values[0].string_value)
                except VehicleError as err:
                    raise ConfigError(str(err)) from err
        self.columnar = frozenset(columnar)

    runs_ahead = True
    """``step_all`` takes ``ahead=`` (engine.Transport): its work runs during the wait."""

    def step_all(self, requests: Mapping[str, StepRequest],
                 while_waiting: Callable[[], None] = lambda: None,
                 ahead: Ahead | None = None) -> dict[str, StepResult[Any]]:
        """Send every step request concurrently and spin until every response (the ack) is in.

        Each world view (with or without the actors, see LockstepEngine) and each rx frame is
        converted once per tick; each client's request message is reused from tick to tick
        (rclpy serialises it inside ``call_async``). ``ahead``: run with that client's result
        as soon as its ack is in (an ack that would be refused runs nothing here, and is
        refused below in client order, as without it).
        """
        first = requests[self._specs[0].name]
        cache = RequestCache()
        futures: dict[str, Future] = {}
        for spec in self._specs:
            client = self._clients[spec.name]
            msg = self._messages.get(spec.name)
            if msg is None:
                msg = self._messages[spec.name] = client.srv_type.Request()
            futures[spec.name] = client.call_async(
                fill_request(msg, requests[spec.name], cache,
                             self._columns[spec.name] and spec.name in self.columnar))
        while_waiting()  # the previous commit is written while the clients compute
        early: dict[str, StepResult[Any]] = {}
        self._await(first.tick, futures, self._ahead(ahead, requests, futures, early))
        return {spec.name: early[spec.name] if spec.name in early else
                self._result(spec, requests[spec.name], futures[spec.name].result())
                for spec in self._specs}

    def _ahead(self, ahead: Ahead | None, requests: Mapping[str, StepRequest],
               futures: dict[str, Future], early: dict[str, StepResult[Any]]
               ) -> Callable[[], None]:
        """A poll for ``_await``: runs ``ahead`` once its client's future is done."""
        if ahead is None or ahead.client not in futures:
            return lambda: None
        spec = next(s for s in self._specs if s.name == ahead.client)
        future = futures[ahead.client]
        todo = [ahead]

        def poll() -> None:
            if not todo or not future.done():
                return
            job = todo.pop()
            try:
                result = self._result(spec, requests[spec.name], future.result())
            except SimdatError:
                return   # refused after the wait, in client order
            early[spec.name] = result
            job.run(result)
        return poll

    def _await(self, tick: int, futures: dict[str, Future],
               poll: Callable[[], None] = lambda: None) -> None:
        deadline = time.monotonic() + self._stall_timeout_s
        while True:
            poll()
            pending = [name for name, future in futures.items() if not future.done()]
            if not pending:
                return
            if self._stop_requested():
                for name in pending:
                    self._clients[name].remove_pending_request(futures[name])
                raise RunInterrupted(f'tick {tick}: stopped while waiting for '
                                     f'{", ".join(pending)} (not committed)')
            if time.monotonic() > deadline:
                names = ', '.join(pending)
                if self._stall_policy == 'abort':
                    for name in pending:
                        self._clients[name].remove_pending_request(futures[name])
                    raise StallError(f'tick {tick}: no acknowledgement from {names} after '
                                     f'{self._stall_timeout_s:g} s (stall_policy=abort)')
                self._node.get_logger().warning(
                    f'tick {tick}: clock held, waiting for {names} '
                    f'(> {self._stall_timeout_s:g} s)')
                deadline = time.monotonic() + self._stall_timeout_s
            self._executor.spin_once(timeout_sec=_SPIN_SLICE_S)

    @staticmethod
    def _result(spec: ClientSpec, request: StepRequest, response: Any) -> StepResult[Any]:
        return ack_result(spec, request, response)


class RequestCache:
    """The messages of one tick shared by every client's request: world views, rx frames (as
    messages, and as columns per frame tuple: the bus and the ids get the same one)."""

    def __init__(self) -> None:
        self.worlds: dict[int, Any] = {}
        self.frames: dict[CanFrame, Any] = {}
        self.columns: dict[int, tuple[Any, ...]] = {}


def fill_request(msg: Any, request: StepRequest, cache: RequestCache,
                 columns: bool = False) -> Any:
    """Write REQUEST(k) into a client's reused request message; returns ``msg``.

    Each world view (with or without the actors) and each rx frame is converted once per tick
    (``cache``, one per tick). ``columns``: the frames go in the rx_* columns (the .srv's
    frame_columns form), rx_frames stays empty.
    """
    msg.tick = request.tick
    msg.seed = request.seed
    msg.tick_period_ns = request.tick_period_ns
    msg.scenario_digest = request.scenario_digest
    if hasattr(msg, 'last_tick'):  # only the IDS protocol carries it (IdsStep.srv)
        msg.last_tick = request.last_tick
    world = cache.worlds.get(id(request.world))
    if world is None:
        world = cache.worlds[id(request.world)] = world_to_msg(request.world, request.time_ns)
    msg.world = world
    msg.frame_columns = columns
    if columns:
        frames = request.rx_frames
        found = cache.columns.get(id(frames))
        if found is None:
            found = cache.columns[id(frames)] = frame_columns(frames)
        set_frame_columns(msg, 'rx_', found)
        msg.rx_frames = []
        return msg
    converted = cache.frames
    msg.rx_frames = [converted[f] if f in converted else converted.setdefault(f, frame_to_msg(f))
                     for f in request.rx_frames]
    return msg


def ack_result(spec: ClientSpec, request: StepRequest, response: Any) -> StepResult[Any]:
    """Ack(c, k) from a step response, or the error that refuses it (naming the client)."""
    tick = request.tick
    if response is None:
        raise SimdatError(f'{spec.name}: no acknowledgement for tick {tick}')
    try:  # a client of another scenario or seed is refused by name, before its error
        check_ack(spec.name, request, response.scenario_digest, response.seed)
    except VehicleError as err:
        raise ConfigError(str(err)) from err
    if response.error:
        raise SimdatError(f'{spec.name}: refused tick {tick}: {response.error}')
    if response.tick != tick:
        raise SimdatError(f'{spec.name}: acknowledgement for tick {response.tick}, '
                          f'expected {tick}')
    if has_frame_columns(response, 'tx_'):
        if response.tx_frames:
            raise SimdatError(f'{spec.name}: tick {tick}: frames in both tx_frames and the '
                              'tx_* columns (one form only)')
        try:
            frames = frames_from_columns(response, 'tx_')
        except (VehicleError, ValueError) as err:   # ValueError: CanFrame's id or dlc check
            raise SimdatError(f'{spec.name}: tick {tick}: {err}') from err
    else:
        frames = tuple(map(frame_from_msg, response.tx_frames))
    return StepResult(frames, from_msg(response.state, spec.state_class))
