"""Forensic-bus faults: error frames, retransmission, TEC/REC, error-passive, bus-off and
recovery (ISO 11898-1), the bus-off attack, determinism (issue 13 §2)."""

from __future__ import annotations

import hashlib
import random

from simdat_supervisor.can.bus_faults import (
    BUS_OFF,
    ERROR_ACTIVE,
    ERROR_PASSIVE,
    RECESSIVE_RUN_BITS,
    RECOVERY_RUNS,
    FaultModel,
)
from simdat_supervisor.can.forensic_bus import ForensicBus
from simdat_vehicle.can.frame import CanFrame

BIT_NS = 2_000
MS = 1_000_000


def _traffic(ticks: int, period_ns: int = MS) -> list[list[CanFrame]]:
    """Two senders, one frame each per ms."""
    out = []
    for k in range(ticks):
        frames = []
        for t in range(k * 20 * MS, (k + 1) * 20 * MS, period_ns):
            frames.append(CanFrame(0x100, bytes(range(8)), sender='a', queued_time_ns=t))
            frames.append(CanFrame(0x200, bytes(8), sender='b', queued_time_ns=t + 1000))
        out.append(frames)
    return out


def _run(bus: ForensicBus, ticks: int) -> list:
    windows = []
    for k, frames in enumerate(_traffic(ticks)):
        bus.submit(frames)
        windows.append(bus.advance((k + 1) * 20 * MS))
    return windows


def test_no_fault_model_is_the_lossless_bus() -> None:
    a = _run(ForensicBus(), 5)
    b = _run(ForensicBus(faults=FaultModel(bit_error_rate=0.0)), 5)
    assert [w.frames for w in a] == [w.frames for w in b]
    assert all(not w.errors for w in b)


def test_bit_errors_are_retransmitted_and_counted() -> None:
    faults = FaultModel(bit_error_rate=1e-4, seed=3)
    windows = _run(ForensicBus(faults=faults), 50)
    errors = [e for w in windows for e in w.errors]
    delivered = [f for w in windows for f in w.frames]
    assert errors and not any(e.forced for e in errors)
    # every frame still arrives once (retransmission), in order per id
    sent = [(f.arbitration_id, f.queued_time_ns) for ticks in _traffic(50) for f in ticks]
    assert sorted((f.arbitration_id, f.queued_time_ns) for f in delivered) == sorted(sent)
    assert windows[-1].nodes[0].state == ERROR_ACTIVE  # rare errors: counters recover


def test_same_seed_same_errors_other_seed_other_errors() -> None:
    def errors(seed: int) -> list:
        return [e for w in _run(ForensicBus(faults=FaultModel(1e-4, seed)), 20)
                for e in w.errors]
    assert errors(5) == errors(5)
    assert errors(5) != errors(6)


def test_bus_off_attack_passive_then_bus_off_then_recovery() -> None:
    faults = FaultModel(seed=1, bus_off_victims=frozenset({'a'}))
    bus = ForensicBus(faults=faults)
    traffic = _traffic(3)
    bus.submit(traffic[0])
    window = bus.advance(20 * MS)
    victim = faults.nodes['a']
    forced = [e for e in window.errors if e.forced]
    # 16 errors to pass 127, 32 to pass 255 (8 per error, no successes in between); on this
    # mostly idle bus the victim recovers within ms and is attacked again
    assert victim.bus_off_count >= 1 and len(forced) == 32 * victim.bus_off_count
    # from error-passive on, the attacker's dominant copy is delivered (labelled 'attacker')
    copies = [f for f in window.frames if f.sender == 'attacker']
    assert len(copies) == 16 * victim.bus_off_count and all(f.data == bytes(8) for f in copies)
    count = victim.bus_off_count
    assert not any(f.sender == 'a' for f in window.frames)
    # bus-off: 128 x 11 recessive bits, then error-active with counters 0
    faults.bus_off_victims = frozenset()
    bus.submit(traffic[1])
    window = bus.advance(40 * MS)
    node = {n.node: n for n in window.nodes}['a']
    assert node.state == ERROR_ACTIVE and node.tec == 0 and node.bus_off_count == count
    assert any(f.sender == 'a' for f in window.frames)
    assert RECOVERY_RUNS * RECESSIVE_RUN_BITS == 1408


def test_error_passive_state_is_reported() -> None:
    faults = FaultModel(seed=1, bus_off_victims=frozenset({'a'}))
    bus = ForensicBus(faults=faults)
    bus.submit([CanFrame(0x100, bytes(8), sender='a', queued_time_ns=0)])
    states = []
    for k in range(40):
        window = bus.advance((k + 1) * 200_000)
        states += [n.state for n in window.nodes if n.node == 'a']
    assert ERROR_PASSIVE in states and BUS_OFF in states


def test_fault_windows_pinned_on_random_traffic() -> None:
    # Error frames, retransmissions, suspension and bus-off on random traffic (5 IDs, three
    # senders, releases out of order and in the past), 12 seeds: every window's frames, bits,
    # busy time, errors and counters, hashed. Pinned from the bus as it was before its ready
    # set became per-ID FIFOs (session 5); a change here is a change of the bus model.
    digest = hashlib.sha256()
    errors = bus_off = 0
    for seed in range(12):
        rng = random.Random(seed)
        victims = frozenset({'a'}) if seed % 3 == 0 else frozenset()
        bus = ForensicBus(faults=FaultModel(rng.choice((1e-4, 5e-4, 2e-3)), seed=seed,
                                            bus_off_victims=victims))
        ids = [rng.randrange(0x800) for _ in range(5)]
        for tick in range(80):
            frames = [CanFrame(rng.choice(ids), rng.randbytes(rng.randrange(9)), False,
                               rng.choice('abc'), tick,
                               max(0, tick * MS + rng.randrange(-MS, MS)))
                      for _ in range(rng.choice((0, 2, 8, 20)))]
            bus.submit(frames)
            window = bus.advance((tick + 1) * MS)
            digest.update(repr((window.frames, window.bits, window.busy_ns, window.errors,
                                window.nodes)).encode())
            errors += len(window.errors)
        digest.update(repr(bus.pending_count).encode())
        bus_off += any(node.state == BUS_OFF for node in window.nodes)
    assert errors > 500 and bus_off > 0  # work for the fault paths (777 errors, 3 bus-off)
    assert digest.hexdigest()[:16] == '1b05926bf0b2f4fe'
