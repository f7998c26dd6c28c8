"""The ECU transmit scheduler: send types from the DBC, the ECU's clock and task jitter,
alive counters, encoding.

Tick protocol: the ECU samples its state once per tick k and queues, for tick k, every frame
whose transmit instant falls in [k Δ, (k + 1) Δ) of simulated time; that instant (the ECU's
local schedule mapped through its oscillator, plus release jitter, see ``ecu_timing``) is the
frame's ``queued_time_ns``, at which the forensic bus lets it into arbitration.

Send types (DBC ``GenMsgSendType``): *cyclic* messages go out on ``GenMsgCycleTime`` after
``GenMsgStartDelayTime``; *event* messages go out when one of their ``GenSigSendType =
OnChange*`` signals changes (raw value after DBC scaling), no sooner than ``GenMsgDelayTime``
after the previous transmission, followed by ``GenMsgNrOfRepetition`` repetitions every
``GenMsgCycleTimeFast``; *cyclic-and-event* messages do both (the cyclic timer keeps running,
as AUTOSAR COM's mixed transmission mode does).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Mapping

import numpy as np

from simdat_vehicle.can.database import MessageSpec, VehicleNetwork
from simdat_vehicle.can.e2e import next_counter
from simdat_vehicle.can.ecu_timing import (
    NS_PER_MS,
    CyclicSchedule,
    EcuTiming,
    EcuTimingParams,
    default_ecu_timing,
)
from simdat_vehicle.can.frame import CanFrame, make_frame
from simdat_vehicle.can.secoc import SecOcSender

_NO_VALUES: Mapping[str, float] = MappingProxyType({})


@dataclass
class _EventState:
    """Event-triggered transmission state of one message."""

    rng: np.random.Generator
    last_values: tuple[int, ...] | None = None
    pending_ns: list[int] = field(default_factory=list)  # repetitions still to send


class CyclicTransmitter:
    """Queues every message an ECU sends, by its DBC send type, on the ECU's own clock.

    The ECU samples its state once per tick; messages released more than once in a tick
    (10 ms messages in a 20 ms tick) carry the same values with successive alive counters.
    ``timing`` defaults to the packaged, fitted parameters (``config/ecu_timing.yaml``);
    ``EcuTimingParams.ideal()`` gives the exact DBC schedule.
    """

    def __init__(self, network: VehicleNetwork, ecu: str, sender: str,
                 timing: EcuTimingParams | None = None) -> None:
        self.network = network
        self.ecu = ecu
        self.sender = sender
        self.timing_params = timing if timing is not None else default_ecu_timing()
        self.specs: tuple[MessageSpec, ...] = network.specs_sent_by(ecu)
        self._counters: dict[str, int] = {}
        self._event_scaling: dict[str, tuple[tuple[str, float, float], ...]] = {}
        self.reset(0)

    def reset(self, seed: int = 0) -> None:
        """Start a run: counters from 0, the ECU's clock and jitter streams from ``seed``."""
        self._counters = {}
        self.timing = EcuTiming(self.timing_params, self.ecu, seed)
        self._cyclic: dict[str, CyclicSchedule] = {
            s.name: self.timing.cyclic(s.name, s.cycle_time_ns, s.start_delay_ns)
            for s in self.specs if s.cyclic}
        self._events: dict[str, _EventState] = {
            s.name: _EventState(self.timing.event_rng(s.name))
            for s in self.specs if s.event_triggered}
        self._last_tx_ns: dict[str, int] = {}
        # What frames() visits per message, in spec order: (spec, cyclic schedule or None,
        # event state or None).
        self._plan = tuple((s, self._cyclic.get(s.name), self._events.get(s.name))
                           for s in self.specs)

    def _raw_values(self, spec: MessageSpec, values: Mapping[str, float]) -> tuple[int, ...]:
        scaling = self._event_scaling.get(spec.name)
        if scaling is None:
            message = self.network.database.get_message_by_name(spec.name)
            scaling = self._event_scaling[spec.name] = tuple(
                (name, float(message.get_signal_by_name(name).offset),
                 float(message.get_signal_by_name(name).scale))
                for name in spec.event_signals)
        out = []
        for name, offset, scale in scaling:
            value = float(values.get(name, 0.0))
            out.append(0 if math.isnan(value) else int(round((value - offset) / scale)))
        return tuple(out)

    def _event_releases(self, spec: MessageSpec, state: _EventState, start_ns: int,
                        end_ns: int, values: Mapping[str, float]) -> list[int]:
        raw = self._raw_values(spec, values)
        changed = state.last_values is not None and raw != state.last_values
        state.last_values = raw
        if changed:
            bound_ns = self.timing_params.event_jitter_ms * NS_PER_MS
            jitter = float(state.rng.random()) * bound_ns if self.timing_params.enabled else 0
            first = start_ns + int(round(jitter))
            state.pending_ns = [first + k * spec.fast_cycle_ns
                                for k in range(1 + (spec.repetitions if spec.fast_cycle_ns
                                                    else 0))]
        due = [t for t in state.pending_ns if t < end_ns]
        state.pending_ns = [t for t in state.pending_ns if t >= end_ns]
        return due

    def frames(self, tick: int, tick_period_ns: int,
               signals: Mapping[str, Mapping[str, float]],
               secoc: SecOcSender | None = None) -> tuple[CanFrame, ...]:
        """Frames released in ``tick``; SecOC messages are authenticated with ``secoc``."""
        start_ns = tick * tick_period_ns
        end_ns = start_ns + tick_period_ns
        frames = []
        counters = self._counters
        encode = self.network.encode
        for spec, schedule, event in self._plan:
            values = signals.get(spec.name, _NO_VALUES)
            releases = (schedule.releases_before(end_ns)
                        if schedule is not None and schedule.due_ns < end_ns else [])
            if event is not None:
                releases.extend(self._event_releases(spec, event, start_ns, end_ns, values))
            if not releases:
                continue
            if len(releases) > 1:
                releases.sort()
            name = spec.name
            last = self._last_tx_ns.get(name)
            for release_ns in releases:
                if release_ns < start_ns:
                    release_ns = start_ns
                if last is not None and release_ns < last + spec.delay_time_ns:
                    release_ns = last + spec.delay_time_ns  # GenMsgDelayTime holds it back
                    if release_ns >= end_ns:
                        continue  # the next cyclic instance carries the value
                counter = counters.get(name, 0)
                data = encode(name, values, counter,
                              secoc=secoc if spec.secoc else None, tick=tick)
                counters[name] = next_counter(counter)
                frames.append(make_frame(spec.frame_id, data, sender=self.sender, tick=tick,
                                         queued_time_ns=release_ns))
                last = release_ns
            if last is not None:
                self._last_tx_ns[name] = last
        if len(frames) > 1:
            frames.sort(key=_queue_order)
        return tuple(frames)


def _queue_order(frame: CanFrame) -> tuple[int, int]:
    return frame.queued_time_ns, frame.arbitration_id
