"""The lockstep client contract shared by every ECU core (DESIGN.md, tick protocol).

A client computes tick k from its own state and the request only: the world snapshot of tick k
and the frames the bus delivered during tick k - 1 (Jacobi coupling). ``reset`` is called at
tick 0 with the run seed, so a client process can serve several runs in a row.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from typing import Generic, Protocol, TypeVar

import numpy as np

from simdat_vehicle.can.frame import CanFrame
from simdat_vehicle.errors import RunMismatchError, TickSequenceError
from simdat_vehicle.protocol.world import WorldState

StateT = TypeVar('StateT')

DEFAULT_TICK_PERIOD_NS = 20_000_000


@dataclass(frozen=True, slots=True)
class StepRequest:
    """REQUEST(k): the tick, the run seed, the period [ns], the world snapshot and the rx frames of
    tick k-1."""
    tick: int
    seed: int
    tick_period_ns: int
    world: WorldState
    rx_frames: tuple[CanFrame, ...] = ()
    scenario_digest: str = ''
    """SHA-256 (hex) of the supervisor's scenario (scenario/digest.py); '' = not checked."""
    last_tick: bool = False
    """True on the run's last planned tick: a client that holds back judgements (the IDS's
    clock-offset blocks) gives them now, since no later request comes."""

    @property
    def time_ns(self) -> int:
        """Start of the tick in simulated nanoseconds."""
        return self.tick * self.tick_period_ns


@dataclass(frozen=True, slots=True)
class StepResult(Generic[StateT]):
    """COMPUTE(k)'s answer, the ack: frames queued for the bus and the client's state."""
    tx_frames: tuple[CanFrame, ...]
    state: StateT


class StepClient(Protocol[StateT]):
    """What the supervisor drives, in-process or behind a step service."""

    name: str

    def reset(self, seed: int) -> None:
        """Start a run from ``seed`` (called at tick 0)."""

    def step(self, request: StepRequest) -> StepResult[StateT]:
        """Compute one tick from the client's own state and ``request`` only."""


def component_seed_sequence(seed: int, component: str) -> np.random.SeedSequence:
    """The run seed's child stream for one component, keyed by its stable name.

    The key is a hash of the name, not a spawn index, so adding a component never shifts the
    streams of the others.
    """
    key = int.from_bytes(hashlib.sha256(component.encode()).digest()[:8], 'little')
    return np.random.SeedSequence(entropy=seed, spawn_key=(key,))


def component_rng(seed: int, component: str) -> np.random.Generator:
    """A PCG64 generator on the component's child stream of the run seed."""
    return np.random.Generator(np.random.PCG64(component_seed_sequence(seed, component)))


def check_scenario_digest(client: str, expected: str, got: str) -> None:
    """Raise RunMismatchError naming the client and both digests unless ``got == expected``."""
    if got != expected:
        raise RunMismatchError(
            f'{client}: runs scenario digest {got or "(none)"}, the supervisor\'s is '
            f'{expected}: start {client} with the supervisor\'s scenario (-p scenario:=FILE)')


def check_ack(client: str, request: StepRequest, scenario_digest: str, seed: int) -> None:
    """The supervisor's side of the handshake: the ack must name the request's run.

    Raises RunMismatchError naming the client and both digests (or both seeds).
    """
    if request.scenario_digest:
        check_scenario_digest(client, request.scenario_digest, scenario_digest)
    if seed != request.seed:
        raise RunMismatchError(f'{client}: runs seed {seed}, the supervisor\'s is '
                               f'{request.seed} (another supervisor reset it?)')


class SequencedClient(Generic[StateT]):
    """Enforces the tick sequence for a client core, in-process and behind a service alike.

    Tick 0 re-initialises the core from the run seed; any other tick must follow the last one
    and carry the same seed, so a skipped or repeated tick is an error instead of a silent
    divergence. With ``scenario_digest`` (a client process that loaded its own scenario file)
    a request naming another scenario is refused before anything is computed. A core that
    failed inside a step accepts only tick 0 (a new run) afterwards: its state is unknown.
    """

    def __init__(self, core: StepClient[StateT], scenario_digest: str | None = None) -> None:
        self.core = core
        self.name = core.name
        self.scenario_digest = scenario_digest
        self.seed: int | None = None
        """The seed of the last reset (tick 0); None before the first run."""
        self._last_tick: int | None = None

    def check(self, request: StepRequest) -> None:
        """Raise (and compute nothing) if ``request`` does not belong to this client's run."""
        if self.scenario_digest is not None and request.scenario_digest != self.scenario_digest:
            raise RunMismatchError(
                f'{self.name}: request for scenario digest {request.scenario_digest or "(none)"}'
                f', this client runs {self.scenario_digest}')
        if request.tick == 0:
            return
        if self._last_tick is None or request.tick != self._last_tick + 1:
            raise TickSequenceError(
                f'{self.name}: got tick {request.tick} after '
                f'{"none" if self._last_tick is None else self._last_tick}')
        if request.seed != self.seed:
            raise RunMismatchError(f'{self.name}: request with seed {request.seed} in a run '
                                   f'of seed {self.seed}')

    def step(self, request: StepRequest) -> StepResult[StateT]:
        """Check ``request`` (raise before computing), then step the core (reset at tick 0)."""
        self.check(request)
        if request.tick == 0:
            self._last_tick = None
            self.seed = request.seed
            self.core.reset(request.seed)
        try:
            result = self.core.step(request)
        except BaseException:
            self._last_tick = None  # the core's state is unknown: only a new run may follow
            raise
        self._last_tick = request.tick
        return result
