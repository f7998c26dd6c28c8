"""Forensic bus: arbitration order, exact delays, lossless FIFO delivery, load figures."""

from __future__ import annotations

import dataclasses
import random
from collections import defaultdict
from itertools import pairwise

import pytest

from simdat_supervisor.can import forensic_bus
from simdat_supervisor.can.bits import arbitration_key, data_frame_bits
from simdat_supervisor.can.forensic_bus import BusWindow, ForensicBus
from simdat_supervisor.errors import ConfigError, InterconnectError
from simdat_vehicle.can.frame import CanFrame

BIT_NS = 2_000  # 500 kbit/s
DATA = bytes.fromhex('0102030405060708')


def _frame(can_id: int, release_ns: int = 0, data: bytes = DATA, extended: bool = False,
           sender: str = 'ecu') -> CanFrame:
    return CanFrame(can_id, data, extended, sender=sender, tick=0, queued_time_ns=release_ns)


def _eof_ns(start_ns: int, frame: CanFrame) -> int:
    bits = data_frame_bits(frame.arbitration_id, frame.data, frame.is_extended_id)
    return start_ns + (bits - 3) * BIT_NS


def _end_ns(start_ns: int, frame: CanFrame) -> int:
    return _eof_ns(start_ns, frame) + 3 * BIT_NS


def test_single_frame_exact_time() -> None:
    bus = ForensicBus()
    frame = _frame(0, 10_000, b'')
    bus.submit([frame])
    window = bus.advance(1_000_000)
    assert window.frames == (frame.delivered(10_000 + 50 * BIT_NS),)  # 53 bits incl. IFS
    assert (window.bits, window.busy_ns) == (53, 53 * BIT_NS)
    assert window.load == pytest.approx(53 * BIT_NS / 1_000_000)
    assert bus.pending_count == 0


def test_lowest_identifier_wins_and_losers_retry_back_to_back() -> None:
    bus = ForensicBus()
    a, b, c = _frame(0x300), _frame(0x100), _frame(0x200)
    bus.submit([a, b, c])
    window = bus.advance(20_000_000)
    assert [f.arbitration_id for f in window.frames] == [0x100, 0x200, 0x300]
    t_b = _eof_ns(0, b)
    t_c = _eof_ns(_end_ns(0, b), c)
    t_a = _eof_ns(_end_ns(_end_ns(0, b), c), a)
    assert [f.bus_time_ns for f in window.frames] == [t_b, t_c, t_a]


def test_frame_released_while_busy_waits_even_if_dominant() -> None:
    bus = ForensicBus()
    low, high = _frame(0x300, 0), _frame(0x001, 2 * BIT_NS)  # released after SOF of 0x300
    bus.submit([low, high])
    frames = bus.advance(20_000_000).frames
    assert [f.arbitration_id for f in frames] == [0x300, 0x001]
    assert frames[1].bus_time_ns == _eof_ns(_end_ns(0, low), high)


def test_release_at_idle_instant_joins_arbitration() -> None:
    bus = ForensicBus()
    first = _frame(0x300, 0)
    t1 = _end_ns(0, first)  # bus idle again
    second = _frame(0x100, t1)
    bus.submit([first, _frame(0x200, 1_000), second, _frame(0x050, _end_ns(t1, second))])
    ids = [f.arbitration_id for f in bus.advance(20_000_000).frames]
    assert ids == [0x300, 0x100, 0x050, 0x200]


def test_standard_beats_extended_with_same_base_id() -> None:
    bus = ForensicBus()
    bus.submit([_frame(0x100 << 18, extended=True), _frame(0x100)])
    frames = bus.advance(20_000_000).frames
    assert [f.is_extended_id for f in frames] == [False, True]


def test_equal_identifiers_earlier_release_then_submission_order() -> None:
    bus = ForensicBus()
    late = _frame(0x100, 100, sender='b')
    first, second = _frame(0x100, 50, sender='c'), _frame(0x100, 50, sender='a')
    bus.submit([_frame(0x7FF, 0), late])
    bus.submit([first, second])
    frames = bus.advance(20_000_000).frames
    assert [f.sender for f in frames] == ['ecu', 'c', 'a', 'b']


def test_frame_across_window_end_is_delivered_next_window() -> None:
    bus = ForensicBus()
    frame = _frame(0x123, 0)
    bus.submit([frame])
    eof = _eof_ns(0, frame)
    first = bus.advance(eof - 1)
    assert first.frames == () and bus.pending_count == 1
    assert first.busy_ns == eof - 1 and first.load == 1.0
    second = bus.advance(eof + 2 * BIT_NS)
    assert second.frames == (frame.delivered(eof),)
    assert second.busy_ns == 1 + 2 * BIT_NS  # last ns of EOF and two intermission bits
    assert bus.advance(eof + 10 * BIT_NS).busy_ns == BIT_NS  # last intermission bit
    assert bus.pending_count == 0


def test_delivered_exactly_at_window_end() -> None:
    bus = ForensicBus()
    frame = _frame(0x123, 0)
    bus.submit([frame])
    assert bus.advance(_eof_ns(0, frame)).frames == (frame.delivered(_eof_ns(0, frame)),)


def test_no_arbitration_is_decided_at_or_after_window_end() -> None:
    bus = ForensicBus()
    bus.submit([_frame(0x300, 1_000)])
    assert bus.advance(1_000).frames == ()
    bus.submit([_frame(0x100, 1_000)])  # same instant, submitted with the next tick
    assert [f.arbitration_id for f in bus.advance(2_000_000).frames] == [0x100, 0x300]


def test_late_frame_starts_at_window_start() -> None:
    bus = ForensicBus()
    assert bus.advance(1_000_000).frames == ()
    frame = _frame(0x10, 5)  # released in the past: cannot change the previous window
    bus.submit([frame])
    assert bus.advance(2_000_000).frames == (frame.delivered(_eof_ns(1_000_000, frame)),)


def test_lossless_fifo_under_full_load() -> None:
    rng = random.Random(7)
    bus = ForensicBus()
    tick_ns = 20_000_000
    submitted: dict[int, list[CanFrame]] = defaultdict(list)
    delivered: list[CanFrame] = []
    loads = []
    for tick in range(90):
        if tick < 40:  # ~130 % offered load, then drain
            new = []
            for _ in range(150):
                can_id = rng.choice((0x080, 0x100, 0x101, 0x2A0, 0x7FF))
                data = bytes(rng.randrange(256) for _ in range(rng.randrange(9)))
                release = tick * tick_ns + rng.randrange(tick_ns)
                new.append(CanFrame(can_id, data, queued_time_ns=release, tick=tick))
            new.sort(key=lambda f: f.queued_time_ns)
            for frame in new:
                submitted[frame.arbitration_id].append(frame)
            bus.submit(new)
        window = bus.advance((tick + 1) * tick_ns)
        loads.append(window.load)
        delivered.extend(window.frames)
        assert window.bits == sum(data_frame_bits(f.arbitration_id, f.data) for f in window.frames)
    assert bus.pending_count == 0
    assert len(delivered) == sum(len(v) for v in submitted.values())
    for can_id, frames in submitted.items():
        mine = [f for f in delivered if f.arbitration_id == can_id]
        assert [dataclasses.replace(f, bus_time_ns=-1) for f in mine] == frames  # FIFO per ID
    for before, after in pairwise(delivered):
        bits = data_frame_bits(after.arbitration_id, after.data)
        assert after.bus_time_ns - before.bus_time_ns >= bits * BIT_NS  # no overlap
    for frame in delivered:
        bits = data_frame_bits(frame.arbitration_id, frame.data)
        assert frame.bus_time_ns - (bits - 3) * BIT_NS >= frame.queued_time_ns
    assert all(load == 1.0 for load in loads[1:40])
    assert loads[-1] == 0.0  # drained: idle windows report 0


def test_deterministic_replay() -> None:
    def run() -> list[BusWindow]:
        rng = random.Random(3)
        bus = ForensicBus(250_000)
        out = []
        for tick in range(10):
            bus.submit(CanFrame(rng.randrange(0x800), bytes(rng.randrange(9)),
                                queued_time_ns=tick * 1_000_000 + rng.randrange(1_000_000))
                       for _ in range(30))
            out.append(bus.advance((tick + 1) * 1_000_000))
        return out
    assert run() == run()


def test_stamp_copies_every_field() -> None:
    names = [f.name for f in dataclasses.fields(CanFrame)]
    assert names == ['arbitration_id', 'data', 'is_extended_id', 'sender', 'tick',
                     'queued_time_ns', 'bus_time_ns']
    frame = CanFrame(0x1234567, b'\x01', True, 'x', 9, 77)
    stamped = forensic_bus._stamped(frame, 1234)
    assert type(stamped) is CanFrame and stamped == frame.delivered(1234)
    assert hash(stamped) == hash(frame.delivered(1234))
    # the copy is built in a twin slot layout and re-classed: the layouts must stay equal
    assert forensic_bus._Stamping.__slots__ == CanFrame.__slots__ == tuple(names)
    with pytest.raises(dataclasses.FrozenInstanceError):
        stamped.bus_time_ns = 0  # type: ignore[misc]


def test_errors() -> None:
    with pytest.raises(ConfigError, match='bitrate_bps=300000'):
        ForensicBus(300_000)
    bus = ForensicBus(1_000_000)
    assert bus.bit_time_ns == 1_000
    bus.advance(100)
    with pytest.raises(InterconnectError, match='before the previous window end'):
        bus.advance(50)
    with pytest.raises(InterconnectError, match='negative queued_time_ns'):
        bus.submit([CanFrame(1, b'', queued_time_ns=-5)])
    assert BusWindow(0, 0, (), 0, 0).load == 0.0


def test_length_cache_stays_bounded_and_exact() -> None:
    # An ID fuzzer (5 000 extended IDs) and one ID with 300 payloads: the bus's length cache
    # is capped (4096 IDs, 64 payloads each) and every frame still takes its exact length.
    rng = random.Random(14)
    frames = [_frame(rng.randrange(1 << 29), data=rng.randbytes(8), extended=True)
              for _ in range(5_000)]
    frames += [_frame(0x7FF, data=bytes((n & 0xFF, n >> 8, 0, 0))) for n in range(300)]
    bus = ForensicBus()
    bus.submit(frames)
    lengths = bus._lengths
    assert len(lengths) <= forensic_bus._MAX_IDS
    assert all(known[1] is None or len(known[1]) <= forensic_bus._MAX_PAYLOADS
               for known in lengths.values())
    assert lengths[0x7FF << 5 | 4 << 1][1] is None  # 300 payloads: it dropped its cache
    window = bus.advance(3 * 10 ** 9)  # 5 300 frames of <= 160 bits
    assert len(window.frames) == len(frames)
    start_ns = 0
    for delivered in window.frames:
        assert delivered.bus_time_ns == _eof_ns(start_ns, delivered)
        start_ns = _end_ns(start_ns, delivered)
    assert window.bits == sum(data_frame_bits(f.arbitration_id, f.data, f.is_extended_id)
                              for f in frames)


def _reference_windows(ticks: list[list[CanFrame]], tick_ns: int) -> list[list[CanFrame]]:
    """The arbitration rules of the module docstring, by a plain scan over a list."""
    pending: list[tuple[int, int, int, CanFrame]] = []  # (key, release, seq, frame)
    seq, idle_ns, in_flight = 0, 0, None
    out = []
    for tick, frames in enumerate(ticks):
        start_ns, end_ns = tick * tick_ns, (tick + 1) * tick_ns
        for frame in frames:
            pending.append((arbitration_key(frame.arbitration_id, frame.is_extended_id),
                            frame.queued_time_ns, seq, frame))
            seq += 1
        delivered = []
        if in_flight is not None and in_flight[1] <= end_ns:
            delivered.append(in_flight[0].delivered(in_flight[1]))
            in_flight = None
        while in_flight is None and pending:
            now_ns = max(idle_ns, start_ns, min(entry[1] for entry in pending))
            if now_ns >= end_ns:
                break
            winner = min(entry for entry in pending if entry[1] <= now_ns)
            pending.remove(winner)
            frame = winner[3]
            idle_ns = now_ns + BIT_NS * data_frame_bits(frame.arbitration_id, frame.data,
                                                        frame.is_extended_id)
            if idle_ns - 3 * BIT_NS > end_ns:
                in_flight = (frame, idle_ns - 3 * BIT_NS)
            else:
                delivered.append(frame.delivered(idle_ns - 3 * BIT_NS))
        out.append(delivered)
    return out


@pytest.mark.parametrize('seed', range(6))
def test_arbitration_equals_plain_reference(seed: int) -> None:
    # Random traffic: few IDs (long same-ID FIFOs), standard and extended frames with the same
    # base ID, several senders per ID, releases out of submission order and in the past,
    # bursts that saturate the bus and quiet windows.
    rng = random.Random(seed)
    base_ids = [rng.randrange(0x800) for _ in range(6)]
    tick_ns = 1_000_000
    ticks = []
    for tick in range(60):
        count = rng.choice((0, 1, 3, 10, 25))
        frames = []
        for _ in range(count):
            base = rng.choice(base_ids)
            extended = rng.random() < 0.3
            can_id = base << 18 | rng.choice((0, 1, 0x3FFFF)) if extended else base
            release_ns = max(0, tick * tick_ns + rng.randrange(-2 * tick_ns, tick_ns))
            frames.append(CanFrame(can_id, rng.randbytes(rng.randrange(9)), extended,
                                   rng.choice('abc'), tick, release_ns))
        ticks.append(frames)
    bus = ForensicBus()
    got = []
    for tick, frames in enumerate(ticks):
        bus.submit(frames)
        got.append(list(bus.advance((tick + 1) * tick_ns).frames))
    assert got == _reference_windows(ticks, tick_ns)
    assert sum(map(len, got)) + bus.pending_count == sum(map(len, ticks))
