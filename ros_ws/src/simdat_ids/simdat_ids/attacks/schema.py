"""Schema models of a scenario's ``attacks:`` entries (pydantic v2, simdat_vehicle.schema base).

One model per attack type, chosen by ``type``; unknown parameters, fractional ticks, NaN and
out-of-range values are refused with the entry's path (``attacks[0].start_tick``). Defaults
stay in the catalogue (the attacker applies them); a model records only what the file says,
so the recorded bytes do not depend on this module.

Stated limits: ``frames_per_tick`` <= MAX_FRAMES_PER_TICK per entry, at most
MAX_ATTACK_FRAMES frames injected by all entries of a run, and at most MAX_BACKLOG_FRAMES
queued beyond the bus capacity (checked against the run by :func:`check_attacks` before any
process starts).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, Literal

from pydantic import Field

from simdat_ids.attacks.spoofs import unsupported
from simdat_ids.errors import ScenarioConfigError
from simdat_vehicle.can.database import VehicleNetwork
from simdat_vehicle.schema import ConfigModel, validate_config

MAX_FRAMES_PER_TICK = 1000
"""Most frames one flooding/fuzzing/replay entry may queue per tick (a 500 kbit/s bus carries
about 80 frames of 8 bytes in a 20 ms tick; more only grows the queue)."""
MAX_ATTACK_FRAMES = 2_000_000
"""Most frames all attack entries of one run may plan to inject (~200 MB of recording)."""
MAX_BACKLOG_FRAMES = 100_000
"""Most frames the attacks of a run may queue beyond what the bus can carry: the backlog
waits in memory and slows arbitration (bench/flood_backlog.py prints what it costs)."""
MAX_REPLAY_DELAY_TICKS = 63
"""Deepest secoc_replay delay: the attacker keeps the last 64 frames of each id."""
DEFAULT_FRAMES_PER_TICK = {'flooding': 40, 'fuzzing': 4}
"""Catalogue defaults, used here only to plan the injected frame count."""

Finite = float  # ConfigModel refuses NaN and inf on every float field


class AttackEntry(ConfigModel):
    """Keys every attack entry has: its type, when it starts and for how long [ticks]."""

    type: str  # each attack model narrows it to its own Literal (the discriminator)
    start_tick: int = Field(ge=0)
    duration_ticks: int = Field(ge=1)


class Flooding(AttackEntry):
    """Highest-priority frames at a fixed rate (bus load / denial of service)."""

    type: Literal['flooding']
    frames_per_tick: int = Field(40, ge=1, le=MAX_FRAMES_PER_TICK)
    id: int = Field(0x000, ge=0, le=0x7FF)
    """11-bit CAN identifier of the flood (0x000 wins every arbitration)."""


class Fuzzing(AttackEntry):
    """Random identifiers and payloads."""

    type: Literal['fuzzing']
    frames_per_tick: int = Field(4, ge=1, le=MAX_FRAMES_PER_TICK)


class Replay(AttackEntry):
    """Traffic recorded before start_tick, sent again in order."""

    type: Literal['replay']
    frames_per_tick: int = Field(1, ge=1, le=MAX_FRAMES_PER_TICK)
    """Default: one recorded tick's worth of frames per tick."""


class Suspension(AttackEntry):
    """An ECU silenced (the bus drops its frames)."""

    type: Literal['suspension']
    ecu: str = 'powertrain'
    """A transmitting node of the DBC (case-insensitive), checked against the network."""


class RpmSpoof(AttackEntry):
    """Engine speed overridden in ENGINE_DATA (a masquerade by default)."""

    type: Literal['rpm_spoof']
    masquerade: bool = True
    rpm: Finite = 6500.0
    ramp_s: float = Field(0.0, ge=0.0)
    """Masquerade: time to ramp from the victim's last value to ``rpm`` [s]; 0 = constant."""


class SpeedSpoof(AttackEntry):
    """Wheel and vehicle speeds overridden (a masquerade by default)."""

    type: Literal['speed_spoof']
    masquerade: bool = True
    speed_kmh: Finite = 150.0
    ramp_s: float = Field(0.0, ge=0.0)
    """Masquerade: time to ramp from the victim's last values to ``speed_kmh`` [s]."""


class BrakeSpoof(AttackEntry):
    """Brake line pressure and deceleration overridden in BRAKE_STATUS."""

    type: Literal['brake_spoof']
    masquerade: bool = False
    pressure_pa: Finite = 1.5e7
    decel_mps2: Finite = 9.0


class GhostTarget(AttackEntry):
    """A radar object that is not there."""

    type: Literal['ghost_target']
    range_m: Finite = 8.0
    range_rate_mps: Finite = -10.0
    valid: Finite = 1.0


class SecocForgery(AttackEntry):
    """An AEB command with a guessed MAC."""

    type: Literal['secoc_forgery']
    decel_mps2: Finite = 9.0
    active: Finite = 1.0


class SecocReplay(AttackEntry):
    """A captured authentic AEB PDU sent again ``delay_ticks`` frames later."""

    type: Literal['secoc_replay']
    delay_ticks: int = Field(0, ge=0, le=MAX_REPLAY_DELAY_TICKS)


class BusOff(AttackEntry):
    """Forced bit errors on an ECU's frames until it is bus-off (the forensic bus does it)."""

    type: Literal['bus_off']
    ecu: str = 'brake'
    """A transmitting node of the DBC (case-insensitive), checked against the network."""


ATTACK_MODELS: dict[str, type[AttackEntry]] = {
    'flooding': Flooding, 'fuzzing': Fuzzing, 'replay': Replay, 'suspension': Suspension,
    'rpm_spoof': RpmSpoof, 'speed_spoof': SpeedSpoof, 'brake_spoof': BrakeSpoof,
    'ghost_target': GhostTarget, 'secoc_forgery': SecocForgery, 'secoc_replay': SecocReplay,
    'bus_off': BusOff,
}
"""Model of every attack type, in the catalogue's order (ATTACK_TYPES)."""


def _fail(source: str, key: str, reason: str) -> ScenarioConfigError:
    return ScenarioConfigError(f'{source}: {key}: {reason}')


def validate_attack(item: Any, index: int, source: str = '<memory>',
                    network: VehicleNetwork | None = None) -> AttackEntry:
    """One ``attacks:`` entry validated by the model of its ``type``."""
    where = f'attacks[{index}]'
    if not isinstance(item, Mapping):
        raise _fail(source, where, f'expected a mapping, got {type(item).__name__}')
    kind = item.get('type')
    if 'type' not in item:
        raise _fail(source, f'{where}.type', 'missing (required)')
    model = ATTACK_MODELS.get(kind) if isinstance(kind, str) else None
    if model is None:
        raise _fail(source, f'{where}.type', f'{kind!r} is not one of '
                    f'{", ".join(ATTACK_MODELS)}')
    entry = validate_config(model, dict(item), source, error=ScenarioConfigError,
                            prefix=('attacks', index))
    network = network or VehicleNetwork.load()
    refusal = unsupported(entry.type, network)
    if refusal is not None:
        raise _fail(source, f'{where}.type', refusal)
    if isinstance(entry, (Suspension, BusOff)):
        senders = network.transmitters
        if entry.ecu.strip().upper() not in senders:
            raise _fail(source, f'{where}.ecu', f'{entry.ecu!r} is not a transmitting ECU of '
                        f'the network (one of {", ".join(s.lower() for s in senders)})')
    return entry


def validate_attacks(items: Sequence[Any], source: str = '<memory>',
                     network: VehicleNetwork | None = None) -> tuple[AttackEntry, ...]:
    """Every ``attacks:`` entry validated against the bus of ``network`` (default: the packaged
    simdat DBC); the first bad one raises."""
    network = network or VehicleNetwork.load()
    return tuple(validate_attack(item, k, source, network) for k, item in enumerate(items))


def planned_frames(entry: AttackEntry, ticks: int) -> int:
    """Frames an entry plans to inject in a run of ``ticks`` ticks (flood-type entries)."""
    active = max(0, min(entry.duration_ticks, ticks - entry.start_tick))
    if isinstance(entry, (Flooding, Fuzzing, Replay)):
        per_tick = entry.frames_per_tick if 'frames_per_tick' in entry.model_fields_set \
            else DEFAULT_FRAMES_PER_TICK.get(entry.type, 1)
        return per_tick * active
    return 0


def check_attacks(items: Sequence[Any], scenario_ticks: int, source: str = '<memory>',
                  run_ticks: int | None = None, bus_frames_per_tick: float | None = None,
                  network: VehicleNetwork | None = None) -> tuple[AttackEntry, ...]:
    """Validate the entries against their scenario of ``scenario_ticks`` ticks and plan them.

    None may start after the scenario's end. In a run of ``run_ticks`` ticks (default: the
    whole scenario) they may not plan more than MAX_ATTACK_FRAMES frames, nor (when the bus
    carries at most ``bus_frames_per_tick`` frames per tick) more than MAX_BACKLOG_FRAMES
    beyond it. Spoofs must have their victim message on ``network``'s bus.
    """
    entries = validate_attacks(items, source, network)
    for k, entry in enumerate(entries):
        if entry.start_tick >= scenario_ticks:
            raise _fail(source, f'attacks[{k}].start_tick', f'{entry.start_tick} is after the '
                        f'end of the scenario ({scenario_ticks} ticks)')
    ticks = scenario_ticks if run_ticks is None else run_ticks
    total = sum(planned_frames(entry, ticks) for entry in entries)
    if total > MAX_ATTACK_FRAMES:
        raise _fail(source, 'attacks', f'{total} frames planned, more than the limit of '
                    f'{MAX_ATTACK_FRAMES} per run (lower frames_per_tick or duration_ticks)')
    if bus_frames_per_tick is not None:
        backlog = planned_backlog(entries, ticks, bus_frames_per_tick)
        if backlog > MAX_BACKLOG_FRAMES:
            raise _fail(source, 'attacks', f'{backlog} frames more than the bus can carry '
                        f'(at most {bus_frames_per_tick:.0f} frames per tick) would wait in '
                        f'its queue, more than the limit of {MAX_BACKLOG_FRAMES}')
    return entries


def planned_backlog(entries: Sequence[AttackEntry], ticks: int,
                    bus_frames_per_tick: float) -> int:
    """Frames the entries queue beyond the bus capacity over a run (benign traffic ignored,
    so this is a lower bound)."""
    backlog = 0.0
    for entry in entries:
        active = max(0, min(entry.duration_ticks, ticks - entry.start_tick))
        if active:
            per_tick = planned_frames(entry, ticks) / active
            backlog += max(0.0, per_tick - bus_frames_per_tick) * active
    return int(backlog)


def attacks_cut_off(entries: Sequence[AttackEntry], run_ticks: int) -> list[str]:
    """One line per entry that a run shortened to ``run_ticks`` ticks never starts."""
    return [f'attacks[{k}] ({entry.type}) starts at tick {entry.start_tick}, after the end of '
            f'this run ({run_ticks} ticks): it is not injected'
            for k, entry in enumerate(entries) if entry.start_tick >= run_ticks]
