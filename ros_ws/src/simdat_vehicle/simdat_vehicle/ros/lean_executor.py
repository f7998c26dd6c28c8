"""A single-threaded rclpy executor that keeps its wait set and calls callbacks directly.

Why: the lockstep graph wakes every process a few times per tick (the step request, its
response, /clock of ``use_sim_time``). rclpy's ``SingleThreadedExecutor`` rebuilds its whole
wait set on every ``spin_once`` (filters every entity of every node, enters every handle,
allocates a new ``_rclpy.WaitSet``, a Timer for the timeout) and wraps every callback in a
``Task`` coroutine, and a client future's done-callbacks in more Tasks, each one more spin.
Measured last session, that was about 1.3 ms CPU per tick in a client that computes almost
nothing (the bus). rclpy's ``EventsExecutor`` stalls the graph with these wheels.

``LeanExecutor`` builds the wait set once for the nodes' entities and rebuilds it only when
they change (rclpy's ``Node`` calls ``executor.wake()`` on every create/destroy; adding or
removing a node does too). One ``spin_once`` waits once and handles every ready entity
directly: a service request is taken, its callback called and the response sent; a client
response completes the future of its sequence number (done-callbacks run right away, no Task);
a message goes to its subscription's callback. Everything a node has is served, the parameter
services (``ros2 param get/set/list``) and the /clock subscription included. The QoS event
handlers rclpy gives every publisher and subscription (warnings of an incompatible QoS or
type; 22 in the supervisor) join the wait set at most every ``EVENT_POLL_S`` of wall time:
their status stays set until taken, so a warning comes at most that much later. The /clock
subscription of ``use_sim_time`` (rclpy's TimeSource; best effort, depth 1) is treated alike:
it joins the wait set, and is taken, at most every ``EVENT_POLL_S`` (the latest /clock then;
depth 1 keeps no other). A node's ROS time so follows /clock within ``EVENT_POLL_S`` of wall
time, idle or busy; no model reads it (time travels in the step request). Taking /clock on
every wake, as before, cost a take from shared memory and TimeSource's callback once a tick
in every process: 45-80 us CPU per tick each (per-section thread CPU timers, one-off, not
committed). A callback that returns a coroutine (``async def``), QoS events and
``create_task`` work still run as rclpy Tasks. The pattern is the one of rclpy's own
``wait_for_message``: ``_rclpy.WaitSet`` from ``rclpy.impl.implementation_singleton``.

Single-threaded only: callbacks run one after the other in the thread that spins, so callback
groups never overlap. ``SIMDAT_EXECUTOR=single`` (or ``events``) selects rclpy's executors
instead, for comparison (``make_executor``).
"""

from __future__ import annotations

import inspect
import os
import time
from dataclasses import dataclass, field
from typing import Any, Callable

from rclpy.event_handler import EventHandler
from rclpy.exceptions import InvalidHandle
from rclpy.executors import Executor, ExternalShutdownException, TimeoutObject
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.subscription import Subscription
from rclpy.task import Future, Task
from rclpy.time_source import TimeSource
from rclpy.utilities import timeout_sec_to_nsec
from rclpy.waitable import NumberOfEntities

from simdat_vehicle.ros.msg_conversion import default_factory

EXECUTOR_ENV = 'SIMDAT_EXECUTOR'
EXECUTORS = ('lean', 'single', 'events')
EVENT_POLL_S = 0.25
"""Wall-clock period [s] at which QoS event handlers join the wait set."""


@dataclass
class _WaitPlan:
    """The entities of one wait set, with their handles and a pointer -> entity map each."""

    wait_set: Any
    subscriptions: list[tuple[Any, Any]] = field(default_factory=list)
    clients: list[tuple[Any, Any]] = field(default_factory=list)
    services: list[tuple[Any, Any]] = field(default_factory=list)
    timers: list[tuple[Any, Any]] = field(default_factory=list)
    guards: list[tuple[Any, Any]] = field(default_factory=list)
    waitables: list[Any] = field(default_factory=list)
    """Waitables other than QoS event handlers: in every wait."""
    events: list[Any] = field(default_factory=list)
    """QoS event handlers: in a wait at most every EVENT_POLL_S."""
    clocks: list[tuple[Any, Any]] = field(default_factory=list)
    """TimeSource /clock subscriptions: waited on and taken as the events."""
    events_due_s: float = 0.0
    """time.monotonic() at which the event handlers join the wait set again."""
    events_in: bool = False
    """Whether the last wait had the event handlers (only then may they be asked)."""
    by_pointer: dict[tuple[str, int], Any] = field(default_factory=dict)


class LeanExecutor(Executor):
    """rclpy ``Executor`` with a cached wait set and direct (Task-free) synchronous dispatch.

    ``spin_once(timeout_sec)`` waits at most ``timeout_sec`` seconds (None: forever) and then
    handles *every* entity that is ready, not only one; callers that loop on a condition are
    unaffected. ``spin()`` and ``spin_until_future_complete()`` are rclpy's.
    """

    def __init__(self, *, context: Any = None) -> None:
        super().__init__(context=context)
        self._plan: _WaitPlan | None = None
        # Fresh responses without the generated __init__ (msg_conversion.default_factory).
        self._responses: dict[type, Callable[[], Any]] = {}

    # --- invalidation: rclpy wakes the executor whenever a node's entities change ----------

    def wake(self) -> None:
        """An entity was created or destroyed (or a future completed): rebuild the wait set."""
        self._plan = None
        super().wake()

    def add_node(self, node: Any) -> bool:
        """Add a node; its entities join the wait set at the next spin."""
        self._plan = None
        return super().add_node(node)

    def remove_node(self, node: Any) -> None:
        """Remove a node; its entities leave the wait set at the next spin."""
        self._plan = None
        super().remove_node(node)

    def shutdown(self, timeout_sec: float | None = None) -> bool:
        """rclpy's shutdown; the cached wait set (holding the executor's guards) goes too."""
        self._plan = None
        return super().shutdown(timeout_sec)

    # --- spinning --------------------------------------------------------------------------

    def spin_once(self, timeout_sec: float | None = None) -> None:
        """Wait up to ``timeout_sec`` [s] (None or < 0: forever) and handle all ready work."""
        self._spin_once(timeout_sec)

    def spin_once_until_future_complete(self, future: Future,
                                        timeout_sec: float | TimeoutObject | None = None
                                        ) -> None:
        """One wait as ``spin_once``; returns at once if ``future`` is already done."""
        if not future.done():
            self._spin_once(timeout_sec)

    def _spin_once(self, timeout_sec: float | TimeoutObject | None) -> None:
        if self._is_shutdown:
            return
        if not self._context.ok():
            raise ExternalShutdownException()
        if isinstance(timeout_sec, TimeoutObject):
            timeout_sec = timeout_sec.timeout
        timeout_ns = timeout_sec_to_nsec(timeout_sec)
        self._run_tasks()
        plan = self._plan
        if plan is None:
            plan = self._plan = self._build_plan()
        try:
            self._wait(plan, timeout_ns)
        except InvalidHandle:  # an entity was destroyed under us: rebuild next time
            self._plan = None
            return
        if self._is_shutdown:
            return
        if not self._context.ok():
            raise ExternalShutdownException()
        self._dispatch(plan)
        self._run_tasks()   # a Task awaiting a future completed just now resumes at once

    def _run_tasks(self) -> None:
        """Run (or resume) every pending Task once (rclpy's create_task, async callbacks)."""
        if not self._tasks:
            return
        with self._tasks_lock:
            tasks = list(self._tasks)
        for task, _entity, _node in tasks:
            if not task.executing() and not task.done():
                task()
                if task.exception() is not None:
                    self._drop_done_tasks()
                    raise task.exception()
        self._drop_done_tasks()

    def _drop_done_tasks(self) -> None:
        with self._tasks_lock:
            self._tasks = [t for t in self._tasks if not (t[0].done() or t[0].cancelled())]

    def _spawn(self, coroutine: Any, then: Callable[[Any], None] | None = None) -> None:
        """Finish an ``async def`` callback as a Task (``then`` gets its result)."""
        async def finish() -> None:
            result = await coroutine
            if then is not None:
                then(result)
        task = Task(finish, executor=self)
        with self._tasks_lock:
            self._tasks.append((task, None, None))
        task()
        if task.exception() is not None:
            raise task.exception()

    # --- the wait set ----------------------------------------------------------------------

    def _build_plan(self) -> _WaitPlan:
        nodes = self.get_nodes()
        subscriptions = [s for n in nodes for s in n.subscriptions]
        clients = [c for n in nodes for c in n.clients]
        services = [s for n in nodes for s in n.services]
        timers = [t for n in nodes for t in n.timers]
        guards = [g for n in nodes for g in n.guards] + [self._guard, self._sigint_gc]
        waitables = [w for n in nodes for w in n.waitables]
        count = NumberOfEntities(len(subscriptions), len(guards), len(timers), len(clients),
                                 len(services))
        for waitable in waitables:
            count += waitable.get_num_entities()
        plan = _WaitPlan(_rclpy.WaitSet(
            count.num_subscriptions, count.num_guard_conditions, count.num_timers,
            count.num_clients, count.num_services, count.num_events, self._context.handle))
        for kind, entities, target in (
                ('subscription', subscriptions, plan.subscriptions),
                ('client', clients, plan.clients), ('service', services, plan.services),
                ('timer', timers, plan.timers), ('guard_condition', guards, plan.guards)):
            for entity in entities:
                handle = entity.handle
                target.append((entity, handle))
                plan.by_pointer[(kind, handle.pointer)] = entity
        plan.clocks = [(s, h) for s, h in plan.subscriptions if _is_time_source(s)]
        plan.subscriptions = [(s, h) for s, h in plan.subscriptions if not _is_time_source(s)]
        plan.waitables = [w for w in waitables if not isinstance(w, EventHandler)]
        plan.events = [w for w in waitables if isinstance(w, EventHandler)]
        return plan

    @staticmethod
    def _wait(plan: _WaitPlan, timeout_ns: int) -> None:
        wait_set = plan.wait_set
        wait_set.clear_entities()   # rcl_wait leaves only the ready ones: refill every time
        for _, handle in plan.subscriptions:
            wait_set.add_subscription(handle)
        for _, handle in plan.clients:
            wait_set.add_client(handle)
        for _, handle in plan.services:
            wait_set.add_service(handle)
        for _, handle in plan.timers:
            wait_set.add_timer(handle)
        for _, handle in plan.guards:
            wait_set.add_guard_condition(handle)
        for waitable in plan.waitables:
            waitable.add_to_wait_set(wait_set)
        plan.events_in = False
        if plan.events or plan.clocks:
            now = time.monotonic()
            if now >= plan.events_due_s:
                for _, handle in plan.clocks:
                    wait_set.add_subscription(handle)
                for event in plan.events:
                    event.add_to_wait_set(wait_set)
                plan.events_in = True
                plan.events_due_s = now + EVENT_POLL_S
            else:  # wake by the time they are due, so an idle node still reports them
                due_ns = int((plan.events_due_s - now) * 1e9) + 1
                timeout_ns = due_ns if timeout_ns < 0 else min(timeout_ns, due_ns)
        wait_set.wait(timeout_ns)

    # --- dispatch --------------------------------------------------------------------------

    def _dispatch(self, plan: _WaitPlan) -> None:
        wait_set = plan.wait_set
        for waitable in plan.waitables + plan.events if plan.events_in else plan.waitables:
            if waitable.is_ready(wait_set):   # rare: rclpy's own coroutine path
                data = waitable.take_data()
                self._spawn(waitable.execute(data))
        if plan.events_in:   # /clock with the events only (module docstring)
            for clock_sub, _ in plan.clocks:   # ready or not: a take that finds nothing is cheap
                self._take_message(clock_sub)
        entity_of = plan.by_pointer
        for pointer in wait_set.get_ready_entities('timer'):
            timer = entity_of[('timer', pointer)]
            if timer.handle.is_timer_ready():   # rclpy's workaround for cancelled timers
                timer.handle.call_timer()
                self._call(timer, timer.callback)
        for pointer in wait_set.get_ready_entities('subscription'):
            sub = entity_of[('subscription', pointer)]
            if not _is_time_source(sub):   # taken above
                self._take_message(sub)
        for pointer in wait_set.get_ready_entities('guard_condition'):
            guard = entity_of[('guard_condition', pointer)]
            if guard.callback is not None:
                self._call(guard, guard.callback)
        for pointer in wait_set.get_ready_entities('client'):
            self._take_response(entity_of[('client', pointer)])
        for pointer in wait_set.get_ready_entities('service'):
            self._serve(entity_of[('service', pointer)])

    def _call(self, entity: Any, callback: Callable[..., Any], *args: Any,
              then: Callable[[Any], None] | None = None) -> None:
        """Run one callback in its callback group; a coroutine result finishes as a Task."""
        group = entity.callback_group
        if not group.beginning_execution(entity):
            return   # its (mutually exclusive) group is busy with an unfinished Task
        try:
            result = callback(*args)
        finally:
            group.ending_execution(entity)
        if inspect.iscoroutine(result):
            self._spawn(result, then)
        elif then is not None:
            then(result)

    def _take_message(self, sub: Any) -> None:
        try:
            msg_info = sub.handle.take_message(sub.msg_type, sub.raw)
        except InvalidHandle:
            return
        if msg_info is None:
            return
        if sub._callback_type is Subscription.CallbackType.MessageOnly:
            self._call(sub, sub.callback, msg_info[0])
        else:
            self._call(sub, sub.callback, *msg_info)

    @staticmethod
    def _take_response(client: Any) -> None:
        try:
            header, response = client.handle.take_response(client.srv_type.Response)
        except InvalidHandle:
            return
        if header is None:
            return
        try:
            future = client.get_pending_request(header.request_id.sequence_number)
        except KeyError:   # the request was given up (stall abort, Ctrl-C)
            return
        future.set_result(response)   # no executor on the future: done-callbacks run now

    def _serve(self, srv: Any) -> None:
        try:
            request, header = srv.handle.service_take_request(srv.srv_type.Request)
        except InvalidHandle:
            return
        if header is None:
            return
        make = self._responses.get(srv.srv_type)
        if make is None:
            make = self._responses[srv.srv_type] = default_factory(srv.srv_type.Response)
        self._call(srv, srv.callback, request, make(),
                   then=lambda response: srv.send_response(response, header))


def _is_time_source(sub: Any) -> bool:
    """Whether ``sub`` is the /clock subscription rclpy's TimeSource made for use_sim_time."""
    return isinstance(getattr(sub.callback, '__self__', None), TimeSource)


def make_executor(context: Any = None, *, events: bool = True) -> Executor:
    """The executor of a lockstep node: ``LeanExecutor``, or by ``SIMDAT_EXECUTOR``.

    ``SIMDAT_EXECUTOR=single`` is rclpy's SingleThreadedExecutor, ``events`` rclpy's
    EventsExecutor (stalls the graph with these wheels; kept for comparison). ``events=False``
    (the supervisor: EventsExecutor does not complete client futures from ``spin_once``)
    turns ``events`` into ``single``.
    """
    choice = os.environ.get(EXECUTOR_ENV, 'lean')
    if choice == 'events' and not events:
        choice = 'single'
    if choice == 'lean':
        return LeanExecutor(context=context)
    if choice == 'single':
        from rclpy.executors import SingleThreadedExecutor
        return SingleThreadedExecutor(context=context)
    if choice == 'events':
        from rclpy.experimental.events_executor import EventsExecutor
        return EventsExecutor(context=context)
    raise ValueError(f'{EXECUTOR_ENV}={choice!r}: expected one of {", ".join(EXECUTORS)}')
