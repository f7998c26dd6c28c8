"""Attack generators: the pure core of the attacker ECU.

Configured from a list of dicts ``{type, start_tick, duration_ticks, ...params}``. Per tick,
``Attacker.step(tick, tick_period_ns, rx_frames, rng)`` returns the frames to queue (sender
'attacker', queued inside the tick), the ECU the bus must silence (suspension) and labels.
Spoofs are protocol-correct: they copy the victim's last frame, continue its alive counter and
recompute its E2E CRC.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from simdat_ids.e2e_crc import e2e_crc
from simdat_ids.errors import ProfileError
from simdat_vehicle.can_frame import CanFrame

ATTACK_TYPES = (
    'flooding', 'fuzzing', 'replay', 'suspension', 'rpm_spoof', 'speed_spoof', 'brake_spoof',
    'ghost_target', 'secoc_forgery', 'secoc_replay',
)
# Frame layouts of the SimDAT DBC used by the spoofs: id, counter (byte, shift), CRC byte.
ENGINE_ID, WHEEL_ID, BRAKE_ID, AEB_ID, RADAR_ID = 0x100, 0x1A0, 0xC0, 0xA0, 0x200
_COUNTER = {ENGINE_ID: (5, 0), BRAKE_ID: (6, 4), AEB_ID: (2, 4)}
_CRC_BYTE = {ENGINE_ID: 7, BRAKE_ID: 7, AEB_ID: 3}
SENDER = 'attacker'


@dataclass(frozen=True)
class AttackSpec:
    type: str
    start_tick: int
    duration_ticks: int
    params: Mapping[str, Any] = field(default_factory=dict)

    def active(self, tick: int) -> bool:
        return self.start_tick <= tick < self.start_tick + self.duration_ticks


@dataclass(frozen=True)
class TickOutput:
    frames: tuple[CanFrame, ...]
    suspended_ecu: str | None
    labels: tuple[int, ...]  # per frame: index of the attack in the config that made it


def parse_attacks(config: Sequence[Mapping[str, Any]]) -> tuple[AttackSpec, ...]:
    out = []
    for k, item in enumerate(config):
        where = f'attacks[{k}]'
        kind = item.get('type')
        if kind not in ATTACK_TYPES:
            raise ProfileError(f'{where}.type: {kind!r} not one of {", ".join(ATTACK_TYPES)}')
        try:
            start, dur = int(item['start_tick']), int(item['duration_ticks'])
        except (KeyError, TypeError, ValueError) as err:
            raise ProfileError(f'{where}: start_tick and duration_ticks must be ints') from err
        params = {k2: v for k2, v in item.items() if k2 not in ('type', 'start_tick',
                                                                   'duration_ticks')}
        out.append(AttackSpec(str(kind), start, dur, params))
    return tuple(out)


def _set_counter(data: bytearray, frame_id: int, value: int) -> None:
    byte, shift = _COUNTER[frame_id]
    data[byte] = (data[byte] & ~(0xF << shift) & 0xFF) | ((value % 15) << shift)


def _counter(data: bytes, frame_id: int) -> int:
    byte, shift = _COUNTER[frame_id]
    return (data[byte] >> shift) & 0xF


def _seal(data: bytearray, frame_id: int) -> bytes:
    crc_at = _CRC_BYTE.get(frame_id)
    if crc_at is not None:
        data[crc_at] = e2e_crc(frame_id, bytes(data[:crc_at]))
    return bytes(data)


class Attacker:
    """Stateful only in what it has seen on the bus (last frame per id, recorded frames)."""

    def __init__(self, attacks: Sequence[AttackSpec]) -> None:
        self.attacks = tuple(attacks)
        self._last: dict[int, CanFrame] = {}
        self._recorded: list[CanFrame] = []

    def step(
        self, tick: int, tick_period_ns: int, rx_frames: Sequence[CanFrame],
        rng: np.random.Generator,
    ) -> TickOutput:
        for f in rx_frames:
            if f.sender != SENDER:
                self._last[f.arbitration_id] = f
        t0 = tick * tick_period_ns
        frames: list[CanFrame] = []
        labels: list[int] = []
        suspended = None
        for k, spec in enumerate(self.attacks):
            p = spec.params
            if spec.type == 'replay' and not spec.active(tick) and tick < spec.start_tick:
                self._recorded.extend(f for f in rx_frames if f.sender != SENDER)
            if not spec.active(tick):
                continue
            made = self._make(spec, tick, t0, tick_period_ns, rng)
            if spec.type == 'suspension':
                suspended = str(p.get('ecu', 'POWERTRAIN'))
            frames.extend(made)
            labels.extend([k] * len(made))
        return TickOutput(tuple(frames), suspended, tuple(labels))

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
            # Replays the recording in order, one recorded tick's worth per tick.
            per_tick = max(1, len(self._recorded) // max(1, spec.start_tick))
            off = (tick - spec.start_tick) * per_tick
            chunk = [self._recorded[(off + i) % len(self._recorded)] for i in range(per_tick)]
            return [self._frame(f.arbitration_id, f.data, tick, t0 + i * dt // len(chunk))
                    for i, f in enumerate(chunk)]
        if kind == 'suspension':
            return []
        if kind in ('rpm_spoof', 'speed_spoof', 'brake_spoof', 'ghost_target',
                    'secoc_forgery', 'secoc_replay'):
            return self._spoof(kind, p, tick, t0, dt, rng)
        raise ProfileError(f'unknown attack type {kind!r}')

    def _spoof(
        self, kind: str, p: Mapping[str, Any], tick: int, t0: int, dt: int,
        rng: np.random.Generator,
    ) -> list[CanFrame]:
        fid = {'rpm_spoof': ENGINE_ID, 'speed_spoof': WHEEL_ID, 'brake_spoof': BRAKE_ID,
               'ghost_target': RADAR_ID, 'secoc_forgery': AEB_ID, 'secoc_replay': AEB_ID}[kind]
        last = self._last.get(fid)
        if last is None:
            return []
        data = bytearray(last.data.ljust(8, b'\0'))
        if kind == 'rpm_spoof':
            raw = int(round(float(p.get('rpm', 6000.0)) / 0.25))
            data[0:2] = raw.to_bytes(2, 'little')
        elif kind == 'speed_spoof':
            raw = int(round(float(p.get('speed_kmh', 120.0)) / 0.01))
            for w in range(4):
                data[2 * w : 2 * w + 2] = raw.to_bytes(2, 'little')
        elif kind == 'brake_spoof':
            raw = int(round(float(p.get('pressure_pa', 1.5e7)) / 1000))
            data[0:2] = raw.to_bytes(2, 'little')
        elif kind == 'ghost_target':
            raw = int(round(float(p.get('range_m', 8.0)) / 0.01))
            data[0:2] = raw.to_bytes(2, 'little')
            data[5] |= 0x10  # ObjValid (bit 44)
        elif kind == 'secoc_forgery':
            data[0:2] = int(round(float(p.get('decel_mps2', 9.0)) / 0.001)).to_bytes(2, 'little')
            data[2] |= 0x01
            data[5:8] = rng.integers(0, 256, 3, dtype=np.uint8).tobytes()  # guessed MAC
        # secoc_replay: the last authentic PDU, freshness and MAC unchanged.
        if fid in _COUNTER and kind != 'secoc_replay':
            _set_counter(data, fid, _counter(last.data, fid) + 1)
            sealed = _seal(data, fid)
        else:
            sealed = bytes(data)
        # Right after the victim's frame would be due: half a tick into the tick.
        return [self._frame(fid, sealed[: len(last.data)], tick, t0 + dt // 2)]
