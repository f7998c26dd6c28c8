"""The supervisor core: REQUEST -> COMPUTE -> COMMIT with the ack barrier of eq. (1).

ROS-free. The transport decides how requests reach clients (direct calls in ``inprocess``
mode, step services in ``lockstep`` mode); everything committed is produced here, from acked
data only, in a fixed order, so the recording does not depend on the transport.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any, Callable, Mapping, NamedTuple, Protocol

from simdat_supervisor.can.forensic_bus import BusWindow, ForensicBus
from simdat_supervisor.errors import SimdatError
from simdat_supervisor.lockstep.tick_phases import TickPhases
from simdat_vehicle.can.frame import CanFrame
from simdat_vehicle.protocol.step import SequencedClient, StepClient, StepRequest, StepResult
from simdat_vehicle.protocol.world import WorldState


def _nothing() -> None:
    pass


class Ahead(NamedTuple):
    """Work the engine hands a transport: ``run(result)`` once ``client``'s Ack(c, k) is in."""

    client: str
    run: Callable[[StepResult[Any]], None]


class Transport(Protocol):
    """How requests reach the clients: direct calls (in-process) or step services (lockstep).

    A transport whose ``runs_ahead`` is true also takes ``ahead=`` in ``step_all``: it calls
    ``ahead.run`` with that client's result as soon as that ack is in, while the others still
    compute (at most once per call; never if that ack is refused).
    """

    def step_all(self, requests: Mapping[str, StepRequest],
                 while_waiting: Callable[[], None] = _nothing,
                 ahead: Ahead | None = None) -> Mapping[str, StepResult[Any]]:
        """Send REQUEST(k) to every client and return once every Ack(c, k) is in.

        ``while_waiting`` runs once after the requests are out, while the clients compute;
        ``ahead`` (passed only if ``runs_ahead``) once its client's ack is in.
        """
        ...


class Backend(Protocol):
    """The scenario backend: ground truth of the world, one tick at a time."""

    def step(self, tick: int, brake_decel_mps2: float) -> WorldState:
        """The world at ``tick``, the ego braking at the committed deceleration [m/s^2]."""
        ...


class Recorder(Protocol):
    """Where committed ticks go (the run recorder, or a collector in tests)."""

    def record_tick(self, world: WorldState, results: Mapping[str, StepResult[Any]],
                    window: BusWindow, tick_period_ns: int) -> None:
        """Record committed tick k: the world, every client's result and the bus window."""
        ...


class InProcessTransport:
    """Calls the same client cores directly: no DDS, same step functions, same bytes."""

    runs_ahead = False  # one thread computes everything: nothing to overlap

    def __init__(self, clients: Mapping[str, StepClient[Any]]) -> None:
        self._clients = {name: SequencedClient(clients[name]) for name in sorted(clients)}

    def step_all(self, requests: Mapping[str, StepRequest],
                 while_waiting: Callable[[], None] = _nothing,
                 ahead: Ahead | None = None) -> dict[str, StepResult[Any]]:
        """Step every client core in sorted order; the acks are the return values (``ahead``
        runs right after its client's step)."""
        while_waiting()
        results = {}
        for name, client in self._clients.items():
            results[name] = client.step(requests[name])
            if ahead is not None and name == ahead.client:
                ahead.run(results[name])
        return results


@dataclass(frozen=True, slots=True)
class Commit:
    """What COMMIT(k) produced, handed to observers (topics, progress)."""

    world: WorldState
    results: Mapping[str, StepResult[Any]]
    window: BusWindow


class LockstepEngine:
    """The supervisor core: runs ticks through a transport and commits each when every client acked
    it."""
    def __init__(self, *, seed: int, tick_period_ns: int, backend: Backend,
                 transport: Transport, clients: tuple[str, ...], bus: ForensicBus,
                 recorder: Recorder, suspended_senders: frozenset[str] = frozenset(),
                 rx_filters: Mapping[str, frozenset[int] | None] | None = None,
                 scenario_digest: str = '', actor_clients: frozenset[str] | None = None,
                 phases: TickPhases | None = None) -> None:
        self.seed = seed
        self.scenario_digest = scenario_digest  # sent with every request, checked in the acks
        self.tick_period_ns = tick_period_ns
        self.backend = backend
        self.transport = transport
        self.clients = tuple(sorted(clients))
        self.bus = bus
        self.recorder = recorder
        self.suspended_senders = suspended_senders
        # Each client receives the delivered frames its acceptance filter passes (None: all).
        self.rx_filters = dict(rx_filters or {})
        # Lean requests: only these clients get the world's actors (None: every client); the
        # others get the same snapshot without them, which they never read.
        self.actor_clients = actor_clients
        self.phases = phases  # a benchmark's per-phase wall times; None measures nothing
        self.committed_ticks = 0
        # (first tick, end tick, victim client) of bus-off attacks the bus carries out
        self.bus_off_schedule: tuple[tuple[int, int, str], ...] = ()

    def run(self, ticks: int, on_commit: Callable[[Commit], None] | None = None,
            should_stop: Callable[[], bool] = lambda: False) -> int:
        """Run ticks 0..ticks-1; returns the number of committed ticks.

        ``should_stop`` is polled before each tick (a Ctrl-C turned into a request): the run
        then ends at that tick boundary, with every committed tick written.

        Recording and observer output of COMMIT(k) run while the clients compute tick k + 1:
        they read committed data only, so the bytes are the same, and the supervisor's I/O
        no longer adds to the tick time. On any exit every committed tick is written.
        """
        rx: tuple[CanFrame, ...] = ()
        brake_decel_mps2 = 0.0
        pending: Callable[[], None] = _Once()
        phases = self.phases
        # The world of tick k + 1 depends on tick k only through the brake's ack (Jacobi
        # coupling): a transport that can (runs_ahead) steps the backend with it as soon as
        # that ack is in, while the other clients still compute. Same inputs, same world; a
        # tick that is not committed (abort, Ctrl-C) drops it unused.
        runs_ahead = bool(getattr(self.transport, 'runs_ahead', False)) and \
            'brake' in self.clients
        stepped: list[WorldState] = []
        ahead_s = [0.0]

        def step_ahead(next_tick: int, brake: StepResult[Any]) -> None:
            begin = phases.clock() if phases is not None else 0.0
            stepped.append(self.backend.step(next_tick, float(brake.state.decel_mps2)))
            if phases is not None:
                ahead_s[0] = phases.clock() - begin
                phases.add('backend', ahead_s[0])
        try:
            for tick in range(ticks):
                if should_stop():
                    break
                start = phases.clock() if phases is not None else 0.0
                world = stepped.pop() if stepped else self.backend.step(tick, brake_decel_mps2)
                ahead_s[0] = 0.0
                timed = None
                if phases is not None:
                    pending = timed = _Timed(phases, pending, start)
                requests = self._requests(tick, world, rx, tick == ticks - 1)
                if runs_ahead and tick + 1 < ticks:
                    results = self.transport.step_all(
                        requests, pending, ahead=Ahead('brake', _Bound(step_ahead, tick + 1)))
                else:
                    results = self.transport.step_all(requests, pending)
                pending()  # a transport that never called it still writes tick k - 1 first
                acked = phases.clock() if phases is not None else 0.0
                commit = self._commit(tick, world, results)
                self.committed_ticks = tick + 1
                if phases is not None and timed is not None:
                    phases.add('wait', acked - timed.waited_from - ahead_s[0])
                    phases.add('commit', phases.clock() - acked)
                    phases.ticks = tick + 1
                pending = _Once(self._write, commit, on_commit)
                rx = commit.window.frames
                brake = results.get('brake')
                brake_decel_mps2 = float(brake.state.decel_mps2) if brake is not None else 0.0
        finally:
            pending()
        return self.committed_ticks

    def _write(self, commit: Commit, on_commit: Callable[[Commit], None] | None) -> None:
        self.recorder.record_tick(commit.world, commit.results, commit.window,
                                  self.tick_period_ns)
        if on_commit is not None:
            on_commit(commit)

    def _requests(self, tick: int, world: WorldState, rx: tuple[CanFrame, ...],
                  last_tick: bool = False) -> dict[str, StepRequest]:
        lean = world if self.actor_clients is None or not world.actors else replace(
            world, actors=())
        requests = {}
        for name in self.clients:
            accepted = self.rx_filters.get(name)
            frames = rx if accepted is None else tuple(
                f for f in rx if f.arbitration_id in accepted)
            view = world if self.actor_clients is None or name in self.actor_clients else lean
            requests[name] = StepRequest(tick, self.seed, self.tick_period_ns, view, frames,
                                         self.scenario_digest, last_tick)
        return requests

    def _commit(self, tick: int, world: WorldState,
                results: Mapping[str, StepResult[Any]]) -> Commit:
        missing = [name for name in self.clients if name not in results]
        if missing:  # a transport bug, never a policy: eq. (1) forbids committing
            raise SimdatError(f'tick {tick}: no acknowledgement from {", ".join(missing)}')
        start_ns = tick * self.tick_period_ns
        end_ns = start_ns + self.tick_period_ns
        suspended = set(self.suspended_senders)
        attacker = results.get('attacker')
        if attacker is not None and attacker.state.suspended_ecu:
            suspended.add(attacker.state.suspended_ecu)  # the suspension attack silences it
        queued = []
        for name in self.clients:
            for frame in results[name].tx_frames:
                if not start_ns <= frame.queued_time_ns < end_ns:
                    raise SimdatError(f'{name}: frame 0x{frame.arbitration_id:X} queued at '
                                      f'{frame.queued_time_ns} ns, outside tick {tick}')
                if frame.sender not in suspended:
                    queued.append(frame)
        faults = getattr(self.bus, 'faults', None)
        if faults is not None:
            faults.bus_off_victims = frozenset(
                victim for first, end, victim in self.bus_off_schedule if first <= tick < end)
        self.bus.submit(queued)
        window = self.bus.advance(end_ns)
        ordered = {name: results[name] for name in self.clients}
        return Commit(world, ordered, window)


class _Bound:
    """``func(first, result)`` as a function of ``result`` (the step-ahead of one tick)."""

    def __init__(self, func: Callable[[int, StepResult[Any]], None], first: int) -> None:
        self._func = func
        self._first = first

    def __call__(self, result: StepResult[Any]) -> None:
        self._func(self._first, result)


class _Once:
    """A deferred call that runs at most once (the write-back of the last commit)."""

    def __init__(self, func: Callable[..., None] | None = None, *args: Any) -> None:
        self._func = func
        self._args = args

    def __call__(self) -> None:
        func, self._func = self._func, None
        if func is not None:
            func(*self._args)


class _Timed:
    """The deferred write of the last commit, timed; it runs once the requests are out."""

    def __init__(self, phases: TickPhases, write: Callable[[], None], start: float) -> None:
        self._phases = phases
        self._write = write
        self._start = start
        self._stepped = phases.clock()
        phases.add('backend', self._stepped - start)
        self.waited_from = -1.0  # when the wait for the acks began (after the write)

    def __call__(self) -> None:
        if self.waited_from >= 0.0:
            return
        sent = self._phases.clock()
        self._phases.add('send', sent - self._stepped)
        self._write()
        self.waited_from = self._phases.clock()
        # The write overlaps the clients' compute: it counts as write, not as wait.
        self._phases.add('write', self.waited_from - sent)
