"""Attack generators: the pure core of the attacker ECU.

Configured from a list of dicts ``{type, start_tick, duration_ticks, ...params}``. Per tick,
``Attacker.step(tick, tick_period_ns, rx_frames, rng)`` returns the frames to queue (sender
'attacker', queued inside the tick), the client the bus must silence and per-frame labels.

Spoofs are protocol-correct: they decode the victim's last frame through the DBC, change the
attacked signals, continue its alive counter and re-encode it (E2E CRC included) through the
shared VehicleNetwork. A *masquerade* (default for rpm_spoof and speed_spoof) silences the
victim ECU and sends every message of it on its DBC schedule, so period, counter, CRC and
ranges stay right and only physics can tell.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from simdat_ids.attacks.schema import validate_attacks
from simdat_ids.attacks.spoofs import Spoof, spoof_of
from simdat_vehicle.can.database import MessageSpec, VehicleNetwork, release_times_ns
from simdat_vehicle.can.e2e import next_counter
from simdat_vehicle.can.frame import CanFrame

ATTACK_TYPES = (
    'flooding', 'fuzzing', 'replay', 'suspension', 'rpm_spoof', 'speed_spoof', 'brake_spoof',
    'ghost_target', 'secoc_forgery', 'secoc_replay', 'bus_off',
)
# Attacks the forensic bus itself carries out (physical layer), configured from the scenario:
# the attacker client only reports them. bus_off: forced bit errors on the victim ECU's frames.
BUS_ATTACKS = ('bus_off',)
SENDER = 'attacker'
_MASQUERADE_DEFAULT = {'rpm_spoof': True, 'speed_spoof': True}


@dataclass(frozen=True)
class AttackSpec:
    """One configured attack: its type, start tick, duration in ticks and parameters."""
    type: str
    start_tick: int
    duration_ticks: int
    params: Mapping[str, Any] = field(default_factory=dict)

    def active(self, tick: int) -> bool:
        """Whether the attack is on at tick."""
        return self.start_tick <= tick < self.start_tick + self.duration_ticks

    @property
    def masquerade(self) -> bool:
        """Whether a spoof silences its victim ECU and sends all its messages on schedule."""
        return bool(self.params.get('masquerade', _MASQUERADE_DEFAULT.get(self.type, False)))


@dataclass(frozen=True)
class TickOutput:
    """What the attacker queues in one tick: frames, the ECU it silences and the label of each
    frame."""
    frames: tuple[CanFrame, ...]
    suspended_ecu: str | None
    labels: tuple[int, ...]  # per frame: index of the attack in the config that made it


def parse_attacks(config: Sequence[Mapping[str, Any]], source: str = '<memory>',
                  network: VehicleNetwork | None = None) -> tuple[AttackSpec, ...]:
    """Attack specs of a scenario's ``attacks:`` list, validated by attacks.schema.

    ``params`` holds only the keys the file gives (the defaults above apply to the rest).
    Raises ScenarioConfigError('<file>: attacks[k].<key>: <reason>').
    """
    out = []
    for entry in validate_attacks(config, source, network):
        params = {k: v for k, v in entry.model_dump(exclude_unset=True).items()
                  if k not in ('type', 'start_tick', 'duration_ticks')}
        out.append(AttackSpec(entry.type, entry.start_tick, entry.duration_ticks, params))
    return tuple(out)


def _ramped(start: float, goal: float, share: float) -> float:
    """``goal`` exactly once the ramp is complete, else the point ``share`` of the way."""
    return goal if share >= 1.0 else start + (goal - start) * share


def bus_off_schedule(attacks: Sequence[AttackSpec]) -> tuple[tuple[int, int, str], ...]:
    """(first tick, end tick, victim client) of every bus-off attack, in config order."""
    return tuple((a.start_tick, a.start_tick + a.duration_ticks,
                  client_of(str(a.params.get('ecu', 'brake'))))
                 for a in attacks if a.type == 'bus_off')


def client_of(ecu: str) -> str:
    """Lockstep client name of a DBC node (POWERTRAIN -> powertrain)."""
    return ecu.strip().lower()


class Attacker:
    """Stateful only in what it has seen on the bus and in the counters it continues."""

    def __init__(self, attacks: Sequence[AttackSpec], network: VehicleNetwork | None = None
                 ) -> None:
        self.attacks = tuple(attacks)
        self.network = network or VehicleNetwork.load()
        self._by_id = {m.frame_id: m.name for m in self.network.database.messages}
        self._last: dict[int, CanFrame] = {}
        self._history: dict[int, list[CanFrame]] = {}
        self._recorded: list[CanFrame] = []
        self._counter: dict[str, int] = {}  # next alive counter per spoofed message

    def step(
        self, tick: int, tick_period_ns: int, rx_frames: Sequence[CanFrame],
        rng: np.random.Generator,
    ) -> TickOutput:
        """The frames of every active attack for tick, after learning from tick k-1's frames."""
        for f in rx_frames:
            if f.sender != SENDER:
                self._last[f.arbitration_id] = f
                hist = self._history.setdefault(f.arbitration_id, [])
                hist.append(f)
                del hist[:-64]  # enough for secoc_replay delays of ~1 s of 20 ms frames
                name = self._by_id.get(f.arbitration_id)
                if name is not None:  # a genuine frame resets the counter we would continue
                    self._counter.pop(name, None)
        t0 = tick * tick_period_ns
        frames: list[CanFrame] = []
        labels: list[int] = []
        suspended = None
        for k, spec in enumerate(self.attacks):
            if spec.type == 'replay' and tick < spec.start_tick:
                self._recorded.extend(f for f in rx_frames if f.sender != SENDER)
            if not spec.active(tick):
                continue
            made = self._make(spec, tick, t0, tick_period_ns, rng)
            if spec.type == 'suspension':
                suspended = client_of(str(spec.params.get('ecu', 'powertrain')))
            elif spec.masquerade:
                suspended = client_of(self.network.spec(self._spoof(spec.type).message).sender)
            frames.extend(made)
            labels.extend([k] * len(made))
        order = sorted(range(len(frames)), key=lambda i: (frames[i].queued_time_ns,
                                                          frames[i].arbitration_id))
        return TickOutput(tuple(frames[i] for i in order), suspended,
                          tuple(labels[i] for i in order))

    def _frame(self, frame_id: int, data: bytes, tick: int, t_ns: int) -> CanFrame:
        return CanFrame(frame_id, data, sender=SENDER, tick=tick, queued_time_ns=t_ns)

    def _make(
        self, spec: AttackSpec, tick: int, t0: int, dt: int, rng: np.random.Generator
    ) -> list[CanFrame]:
        p = spec.params
        kind = spec.type
        if kind == 'flooding':
            n = int(p.get('frames_per_tick', 40))
            fid = int(p.get('id', 0x000))
            return [self._frame(fid, bytes(8), tick, t0 + i * dt // n) for i in range(n)]
        if kind == 'fuzzing':
            n = int(p.get('frames_per_tick', 4))
            ids = rng.integers(0, 0x800, n)
            pays = rng.integers(0, 256, (n, 8), dtype=np.uint8)
            return [self._frame(int(ids[i]), pays[i].tobytes(), tick, t0 + i * dt // n)
                    for i in range(n)]
        if kind == 'replay':
            if not self._recorded:
                return []
            # Replays the recording in order, one recorded tick's worth per tick by default.
            per_tick = int(p.get('frames_per_tick',
                                 max(1, len(self._recorded) // max(1, spec.start_tick))))
            off = (tick - spec.start_tick) * per_tick
            chunk = [self._recorded[(off + i) % len(self._recorded)] for i in range(per_tick)]
            return [self._frame(f.arbitration_id, f.data, tick, t0 + i * dt // len(chunk))
                    for i, f in enumerate(chunk)]
        if kind in ('suspension', 'bus_off'):
            return []  # bus_off: the forensic bus forces the errors (bus_off_schedule)
        if kind == 'secoc_replay':
            return self._secoc_replay(spec, tick, t0, dt)
        if spec.masquerade:
            return self._masquerade(spec, tick, dt)
        spoof = self._spoof(kind)
        frame = self._spoofed(spoof, p, rng)
        if frame is None:
            return []
        # Half a tick in: between the victim's own releases, so it competes on the bus.
        return [self._frame(self.network.spec(spoof.message).frame_id, frame, tick,
                            t0 + dt // 2)]

    def _spoof(self, kind: str) -> Spoof:
        spoof = spoof_of(kind, self.network)
        if spoof is None:  # validate_attacks refused the scenario already
            raise ValueError(f'{kind} has no victim message on {self.network.source}')
        return spoof

    def _next_counter(self, spec: MessageSpec, last: CanFrame) -> int:
        if spec.name not in self._counter and spec.counter_signal is not None:
            seen = self.network.decode(spec.frame_id, last.data).get(spec.counter_signal, 0.0)
            self._counter[spec.name] = next_counter(int(seen))
        counter = self._counter.get(spec.name, 0)
        self._counter[spec.name] = next_counter(counter)
        return counter

    def _spoofed(self, spoof: Spoof, p: Mapping[str, Any],
                 rng: np.random.Generator) -> bytes | None:
        """The victim's last frame with the attacked signals changed, re-encoded."""
        spec = self.network.spec(spoof.message)
        last = self._last.get(spec.frame_id)
        if last is None:
            return None
        signals = self.network.decode(spec.frame_id, last.data)
        for override in spoof.overrides:
            for name in override.signals:
                signals[name] = override.value(p)
        data = bytearray(self.network.encode(spoof.message, signals,
                                             self._next_counter(spec, last)))
        layout = spec.secoc_layout
        if layout is not None:
            # No key: keep the last freshness value, guess the MAC.
            fv_at = layout.authentic_bytes
            fv_end = fv_at + layout.freshness_bits // 8
            data[fv_at:fv_end] = last.data[fv_at:fv_end]
            data[fv_end:layout.pdu_bytes] = rng.integers(
                0, 256, layout.pdu_bytes - fv_end, dtype=np.uint8).tobytes()
        return bytes(data)

    def _masquerade(self, spec: AttackSpec, tick: int, dt: int) -> list[CanFrame]:
        """Every message of the silenced victim on its schedule; the attacked one spoofed."""
        spoof = self._spoof(spec.type)
        ecu = self.network.spec(spoof.message).sender
        overrides = dict(spoof.companions) | {spoof.message: spoof.overrides}
        out = []
        for msg in self.network.specs_sent_by(ecu):
            last = self._last.get(msg.frame_id)
            if last is None:
                continue
            for release_ns in release_times_ns(msg, tick, dt):
                signals = self.network.decode(msg.frame_id, last.data)
                share = self._ramp_share(spec, release_ns, dt)
                for override in overrides.get(msg.name, ()):
                    goal = override.value(spec.params)
                    for name in override.signals:
                        signals[name] = _ramped(signals[name], goal, share)
                data = self.network.encode(msg.name, signals, self._next_counter(msg, last))
                out.append(self._frame(msg.frame_id, data, tick, release_ns))
        return out

    @staticmethod
    def _ramp_share(spec: AttackSpec, release_ns: int, dt: int) -> float:
        """How far a ramped masquerade has moved from the victim's last value (0..1).

        ``ramp_s`` (default 0: a constant value from the first frame) is the time from the
        onset to the target value; the victim is silenced, so its last frame stays the
        value the ramp starts from."""
        ramp_s = float(spec.params.get('ramp_s', 0.0))
        if ramp_s <= 0.0:
            return 1.0
        elapsed_s = (release_ns - spec.start_tick * dt) * 1e-9
        return min(max(elapsed_s / ramp_s, 0.0), 1.0)

    def _secoc_replay(self, spec: AttackSpec, tick: int, t0: int, dt: int) -> list[CanFrame]:
        """A captured authentic AEB PDU, unchanged (freshness and MAC of its own tick)."""
        frame_id = self.network.spec('AEB_COMMAND').frame_id
        hist = self._history.get(frame_id, [])
        delay = int(spec.params.get('delay_ticks', 0))
        if not hist:
            return []
        old = hist[max(0, len(hist) - 1 - delay)]
        return [self._frame(frame_id, old.data, tick, t0 + dt // 2)]
