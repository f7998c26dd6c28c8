"""An extra load ECU (client ``ecu_<x>``): more client nodes and more frames on the bus.

For growth measurements (bench/scaling.py, client-count axis): the client transmits, once per
tick at the tick start, one frame of each configured DBC message of the scenario's vehicle,
encoded through the DBC (cantools) with zero signal values, its own alive counter per
message and the E2E CRC filled in (SecOC MACs stay zero: it holds no key). It reads no frames
and no world. By default it sends every message the vehicle's ECUs schedule, so each extra
ECU adds that many frames per tick on the vehicle's own ids (the IDS sees a second sender).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from simdat_supervisor.errors import ConfigError
from simdat_vehicle.can.database import VehicleNetwork
from simdat_vehicle.can.e2e import next_counter
from simdat_vehicle.can.frame import make_frame
from simdat_vehicle.errors import NetworkError
from simdat_vehicle.protocol.step import StepRequest, StepResult
from simdat_vehicle.scenario.config import ScenarioConfig
from simdat_vehicle.vehicle_params import DEFAULT_PRESET, load_preset

ECU_CLIENT_NAME = re.compile(r'^ecu_[a-z0-9_]+$')
"""Names of extra load ECU clients (``ecu_1``, ``ecu_front`` ...)."""


@dataclass(frozen=True, slots=True)
class EcuState:
    """Load ECU state of one tick (mirror of simdat_msgs/msg/EcuState): frames it queued."""

    tick: int
    frames_queued: int = 0
    frames_total: int = 0


def parse_messages(text: str) -> tuple[str, ...]:
    """DBC message names from a comma-separated list ('' = the default set)."""
    return tuple(name.strip() for name in text.split(',') if name.strip())


class EcuClient:
    """Transmits the configured DBC messages once per tick (zero signals, live counters)."""

    rx_ids: frozenset[int] | None = frozenset()  # reads no frame

    def __init__(self, scenario: ScenarioConfig | None = None, *, ecu_name: str = 'ecu_1',
                 messages: str = '') -> None:
        if not ECU_CLIENT_NAME.match(ecu_name):
            raise ConfigError(f'ecu_name: {ecu_name!r} is not an extra ECU client name '
                              '(ecu_<x>, lower case)')
        self.name = ecu_name
        preset = scenario.vehicle if scenario is not None else DEFAULT_PRESET
        network = VehicleNetwork.for_vehicle(load_preset(preset).can)
        names = parse_messages(messages)
        if names:
            try:
                specs = [network.spec(name) for name in names]
            except NetworkError as err:
                raise ConfigError(f'{ecu_name}: messages: {err}') from err
        else:  # what the vehicle's own ECUs schedule
            specs = [s for ecu in network.transmitters for s in network.specs_sent_by(ecu)]
        self._network = network
        self._specs = tuple(sorted(specs, key=lambda s: (s.frame_id, s.name)))
        self._counters = [0] * len(self._specs)
        self._total = 0

    @property
    def messages(self) -> tuple[str, ...]:
        """The DBC messages sent every tick, by ascending CAN id."""
        return tuple(s.name for s in self._specs)

    def reset(self, seed: int) -> None:
        """Start a run: counters from 0 (nothing here is random)."""
        del seed
        self._counters = [0] * len(self._specs)
        self._total = 0

    def step(self, request: StepRequest) -> StepResult[EcuState]:
        """Queue one frame of each message at the start of tick k."""
        start_ns = request.time_ns
        frames = []
        for k, spec in enumerate(self._specs):
            counter = self._counters[k]
            data = self._network.encode(spec.name, {}, counter, tick=request.tick)
            self._counters[k] = next_counter(counter)
            frames.append(make_frame(spec.frame_id, data, sender=self.name, tick=request.tick,
                                     queued_time_ns=start_ns))
        self._total += len(frames)
        return StepResult(tuple(frames), EcuState(request.tick, len(frames), self._total))
