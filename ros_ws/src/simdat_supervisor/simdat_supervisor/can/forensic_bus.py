"""Forensic Mode: a deterministic, sequential, lossless classic CAN bus in simulated time.

Model (ISO 11898-1 arbitration, one segment; errors and fault confinement when a
``FaultModel`` is given, see bus_faults):

- A frame becomes eligible at its release time ``queued_time_ns``.
- Whenever the bus is idle (after the 3-bit intermission of the previous frame, or at the first
  release after a quiet period) an arbitration starts at that instant. Every frame released at
  or before that instant takes part; the lowest arbitration field wins (``arbitration_key``:
  base ID, then RTR/SRR, IDE, extension ID), so a standard frame beats an extended frame with
  the same base ID. Losers and frames released while the bus is busy wait for the next idle.
- The winner occupies the bus for its exact length (``can_bits.frame_bits``: header, data, CRC,
  the actual stuff bits of its content, delimiters, ACK, EOF, intermission) at one bit time of
  ``10**9 // bitrate_bps`` ns. It is delivered at the end of its EOF field, i.e. 3 bit times
  before the bus becomes idle again.
- Equal arbitration fields (two senders with the same ID, which real CAN turns into a bit error
  in the data field) are ordered deterministically: earlier release first, then submission
  order. This keeps each ID a FIFO.

Times are integer nanoseconds; nothing depends on wall time, hashing or dict order.
"""

from __future__ import annotations

import heapq
from bisect import insort
from collections import deque
from dataclasses import dataclass
from typing import Iterable

from simdat_supervisor.can.bits import (
    INTERMISSION_BITS,
    LENGTH8_TABLES,
    HeaderState,
    arbitration_key,
    bits_after_header,
    data_frame_bits,
    header_state,
)
from simdat_supervisor.can.bus_faults import (
    ERROR_DELIMITER_BITS,
    ERROR_FLAG_BITS,
    ERROR_PASSIVE,
    RECESSIVE_RUN_BITS,
    SUSPEND_TRANSMISSION_BITS,
    ErrorEvent,
    FaultModel,
    NodeSnapshot,
)
from simdat_supervisor.errors import ConfigError, InterconnectError
from simdat_vehicle.can.frame import CanFrame

NS_PER_S = 1_000_000_000
# Frame lengths by content: per (ID, DLC, IDE) its header state and the lengths of its first
# _MAX_PAYLOADS payloads (steady signals and alive counters repeat; an ID with more payloads
# than that drops its cache and computes every length), for up to _MAX_IDS of them (then
# started afresh), so memory stays bounded whatever the traffic (an ID fuzzer).
_MAX_IDS = 4096
_MAX_PAYLOADS = 64


@dataclass(frozen=True, slots=True)
class BusWindow:
    """What the bus did in the simulated interval [start_ns, end_ns).

    ``frames`` are the frames whose end of frame fell in (start_ns, end_ns], in bus order, with
    ``bus_time_ns`` set. ``bits`` is the total length of those frames (stuff bits and
    intermission included). ``busy_ns`` is the time inside the interval during which the bus
    carried any frame, intermission included, so ``load`` stays within [0, 1].
    """

    start_ns: int
    end_ns: int
    frames: tuple[CanFrame, ...]
    bits: int
    busy_ns: int
    errors: tuple[ErrorEvent, ...] = ()
    """Error frames that ended in the window (fault model only)."""
    nodes: tuple[NodeSnapshot, ...] = ()
    """Every node's error counters at the window end (fault model only)."""

    @property
    def load(self) -> float:
        """Busy time over window length [0..1]; 0 for an empty window."""
        length_ns = self.end_ns - self.start_ns
        return self.busy_ns / length_ns if length_ns > 0 else 0.0


class _Stamping:
    """CanFrame's slot layout without its frozen ``__setattr__``, to build stamped copies.

    A delivered frame is built as a ``_Stamping`` with plain slot stores and then becomes a
    CanFrame by ``__class__`` assignment (CPython allows it between identical slot layouts and
    raises TypeError otherwise, so a changed CanFrame cannot be copied wrongly): no checks and
    no type() call, as ``CanFrame.__new__`` does it; test_forensic_bus checks the layout.
    """

    __slots__ = ('arbitration_id', 'data', 'is_extended_id', 'sender', 'tick',
                 'queued_time_ns', 'bus_time_ns')
    arbitration_id: int
    data: bytes
    is_extended_id: bool
    sender: str
    tick: int
    queued_time_ns: int
    bus_time_ns: int


_NEW = object.__new__


def _stamped(frame: CanFrame, bus_time_ns: int) -> CanFrame:
    """``frame.delivered(bus_time_ns)`` at a fifth of the cost of ``dataclasses.replace``.

    The fields were checked when ``frame`` was built. ``advance`` inlines this.
    """
    copy = _NEW(_Stamping)
    copy.arbitration_id = frame.arbitration_id
    copy.data = frame.data
    copy.is_extended_id = frame.is_extended_id
    copy.sender = frame.sender
    copy.tick = frame.tick
    copy.queued_time_ns = frame.queued_time_ns
    copy.bus_time_ns = bus_time_ns
    copy.__class__ = CanFrame  # type: ignore[assignment]
    return copy  # type: ignore[return-value]


def bit_time_ns(bitrate_bps: int) -> int:
    """Exact bit time in ns; the bit rate must divide 1 s (500 kbit/s -> 2000 ns)."""
    if bitrate_bps <= 0 or NS_PER_S % bitrate_bps:
        raise ConfigError(f'bitrate_bps={bitrate_bps}: must be a positive divisor of 10^9 '
                          'so that the bit time is an integer number of ns')
    return NS_PER_S // bitrate_bps


class ForensicBus:
    """Bit-accurate arbitration of submitted frames, advanced window by window."""

    def __init__(self, bitrate_bps: int = 500_000, faults: FaultModel | None = None) -> None:
        self.bitrate_bps = bitrate_bps
        self.faults = faults
        self._errors: list[ErrorEvent] = []
        self._idle_counted_ns = 0
        self.bit_time_ns = bit_time_ns(bitrate_bps)
        # Not yet released: (queued_time_ns, seq, key, bits, frame).
        self._future: list[tuple[int, int, int, int, CanFrame]] = []
        # Released and waiting for arbitration, per arbitration field (key): a FIFO of
        # (queued_time_ns, seq, bits, frame) in that order, and a heap of the keys whose FIFO
        # is not empty. The winner is the lowest key's first frame: the (key, release, seq)
        # order one heap of every frame gave, at a pop and a push on a heap of IDs, not frames.
        self._keys: list[int] = []
        self._queues: dict[int, deque[tuple[int, int, int, CanFrame]]] = {}
        self._seq = 0
        self._lengths: dict[int, tuple[HeaderState, dict[bytes, int] | None]] = {}
        # On the bus but not yet delivered: (frame, eof_ns, bits).
        self._in_flight: tuple[CanFrame, int, int] | None = None
        # The bus is busy until here (end of the last frame's intermission).
        self._idle_ns = 0
        self._window_start_ns = 0

    @property
    def pending_count(self) -> int:
        """Frames submitted but not yet delivered (waiting, or on the bus across a window end)."""
        return (len(self._future) + sum(map(len, self._queues.values()))
                + (self._in_flight is not None))

    @property
    def time_ns(self) -> int:
        """End of the last simulated window."""
        return self._window_start_ns

    def submit(self, frames: Iterable[CanFrame]) -> None:
        """Queue frames at their release time ``queued_time_ns`` (``bus_time_ns`` is ignored).

        A frame released before the end of the last window cannot change the past: it takes
        part in the first arbitration of the next window.
        """
        future, keys, queues, push = self._future, self._keys, self._queues, heapq.heappush
        lengths = self._lengths
        unpack8, pair6, pair4, pair2, pair0, stuff16, stuff15 = LENGTH8_TABLES
        # Every arbitration still to come starts at or after the end of the last window.
        eligible_ns = self._window_start_ns
        seq = self._seq
        for frame in frames:
            release_ns = frame.queued_time_ns
            if release_ns < 0:
                raise InterconnectError(
                    f'CAN id 0x{frame.arbitration_id:X} from {frame.sender!r}: '
                    f'negative queued_time_ns {release_ns}')
            can_id, extended, data = frame.arbitration_id, frame.is_extended_id, frame.data
            # arbitration_key(can_id, False) and bits.header_key inlined: the hot path
            key = arbitration_key(can_id, True) if extended else can_id << 21
            lane = can_id << 5 | len(data) << 1 | extended
            known = lengths.get(lane)
            if known is None:
                known = self._known(can_id, len(data), extended)
            header, cache = known
            bits = cache.get(data) if cache is not None else None
            if bits is None:
                if len(data) == 8:
                    # bits_after_header(header, data) inlined for 8 data bytes: once per frame
                    crc, state, bits = header
                    a, b, c, d = unpack8(data)
                    crc ^= pair6[a] ^ pair4[b] ^ pair2[c] ^ pair0[d]
                    step = stuff16[state << 16 | a]
                    bits += step >> 3
                    step = stuff16[(step & 7) << 16 | b]
                    bits += step >> 3
                    step = stuff16[(step & 7) << 16 | c]
                    bits += step >> 3
                    step = stuff16[(step & 7) << 16 | d]
                    bits += (step >> 3) + (stuff15[(step & 7) << 15 | crc] >> 3)
                else:
                    bits = bits_after_header(header, data)
                if cache is not None:
                    if len(cache) < _MAX_PAYLOADS:
                        cache[data] = bits
                    else:  # its payloads do not repeat: the ID stops paying for a cache
                        lengths[lane] = (header, None)
            if release_ns <= eligible_ns:
                # self._put_ready(key, entry) inlined: the hot path
                entry = (release_ns, seq, bits, frame)
                queue = queues.get(key)
                if not queue:
                    if queue is None:
                        queue = self._new_queue(key)
                    push(keys, key)
                    queue.append(entry)
                elif release_ns >= queue[-1][0]:  # and a larger seq: entry > queue[-1]
                    queue.append(entry)
                else:
                    insort(queue, entry)
            else:
                push(future, (release_ns, seq, key, bits, frame))
            seq += 1
        self._seq = seq

    def _new_queue(self, key: int) -> deque[tuple[int, int, int, CanFrame]]:
        """An empty FIFO for ``key``; past _MAX_IDS keys the empty ones are dropped first."""
        queues = self._queues
        if len(queues) >= _MAX_IDS:
            for idle in [k for k, queue in queues.items() if not queue]:
                del queues[idle]
        queue = queues[key] = deque()
        return queue

    def _put_ready(self, key: int, entry: tuple[int, int, int, CanFrame]) -> None:
        """Queue a released ``entry`` (release, seq, bits, frame) for arbitration."""
        queue = self._queues.get(key)
        if not queue:
            if queue is None:
                queue = self._new_queue(key)
            heapq.heappush(self._keys, key)
            queue.append(entry)
        elif entry > queue[-1]:
            queue.append(entry)
        else:
            insort(queue, entry)

    def _known(self, can_id: int, dlc: int,
               extended: bool) -> tuple[HeaderState, dict[bytes, int] | None]:
        """The length cache entry of (ID, DLC, IDE), made on first use."""
        if len(self._lengths) >= _MAX_IDS:
            self._lengths.clear()
        known = self._lengths[can_id << 5 | dlc << 1 | extended] = (
            header_state(can_id, dlc, extended), {})
        return known

    def advance(self, end_ns: int) -> BusWindow:
        """Simulate the bus from the end of the previous window up to ``end_ns``.

        Frames whose end of frame is <= end_ns are returned; a frame still on the bus at
        end_ns is delivered by a later call, and waiting frames stay pending.
        """
        start_ns = self._window_start_ns
        if end_ns < start_ns:
            raise InterconnectError(f'advance({end_ns}): before the previous window end '
                                    f'{start_ns} ns')
        bit_ns = self.bit_time_ns
        tail_ns = INTERMISSION_BITS * bit_ns
        future, keys, queues = self._future, self._keys, self._queues
        pop, push = heapq.heappop, heapq.heappush
        delivered: list[CanFrame] = []
        bits = 0
        idle_ns = self._idle_ns
        # Whatever of the previous frame (rest of it, or its intermission) lies in this window.
        busy_ns = max(0, min(idle_ns, end_ns) - start_ns)
        if self._in_flight is not None:
            frame, eof_ns, frame_bits = self._in_flight
            if eof_ns > end_ns:
                return self._close(start_ns, end_ns, delivered, bits, busy_ns)
            delivered.append(_stamped(frame, eof_ns))
            bits += frame_bits
            self._in_flight = None
        if idle_ns < start_ns:
            idle_ns = start_ns
        faults = self.faults
        append = delivered.append
        # the FIFO that won last: it wins again while the heap of keys is unchanged
        queue: deque[tuple[int, int, int, CanFrame]] | None = None
        while True:
            now_ns = idle_ns
            if not keys:
                if not future:
                    break
                if future[0][0] > now_ns:
                    now_ns = future[0][0]
            if now_ns >= end_ns:
                break  # frames submitted later may still join this arbitration
            while future and future[0][0] <= now_ns:
                release_ns, seq, key, frame_bits, frame = pop(future)
                # self._put_ready(key, entry) inlined: once per frame released in a window
                entry = (release_ns, seq, frame_bits, frame)
                released = queues.get(key)
                if not released:
                    if released is None:
                        released = self._new_queue(key)
                    push(keys, key)
                    released.append(entry)
                    queue = None
                elif entry > released[-1]:
                    released.append(entry)
                else:
                    insort(released, entry)
            if queue is None:
                queue = queues[keys[0]]
            entry = queue.popleft()
            if not queue:
                key = pop(keys)
                queue = None
            _, _, frame_bits, frame = entry
            if faults is not None:
                if queue is not None:  # not emptied: its key is still the heap's first
                    key = keys[0]
                verdict = self._fault(key, entry, now_ns, idle_ns, end_ns)
                if verdict is not None:
                    idle_ns, extra_busy, copy = verdict
                    busy_ns += extra_busy
                    if copy is not None:
                        frame, frame_bits = copy
                    else:
                        continue
            idle_ns = now_ns + frame_bits * bit_ns
            eof_ns = idle_ns - tail_ns
            if eof_ns > end_ns:
                busy_ns += (idle_ns if idle_ns < end_ns else end_ns) - now_ns
                self._in_flight = (frame, eof_ns, frame_bits)
                break
            busy_ns += (idle_ns if idle_ns < end_ns else end_ns) - now_ns
            # _stamped(frame, eof_ns) inlined: once per frame of the run
            stamped = _NEW(_Stamping)
            stamped.arbitration_id = frame.arbitration_id
            stamped.data = frame.data
            stamped.is_extended_id = frame.is_extended_id
            stamped.sender = frame.sender
            stamped.tick = frame.tick
            stamped.queued_time_ns = frame.queued_time_ns
            stamped.bus_time_ns = eof_ns
            stamped.__class__ = CanFrame  # type: ignore[assignment]
            append(stamped)  # type: ignore[arg-type]
            bits += frame_bits
        if self.faults is not None:
            self._count_idle(idle_ns, end_ns)
        self._idle_ns = idle_ns
        return self._close(start_ns, end_ns, delivered, bits, busy_ns)

    def _close(self, start_ns: int, end_ns: int, delivered: list[CanFrame], bits: int,
               busy_ns: int) -> BusWindow:
        self._window_start_ns = end_ns
        if self.faults is None:
            return BusWindow(start_ns, end_ns, tuple(delivered), bits, busy_ns)
        errors, self._errors = tuple(self._errors), []
        return BusWindow(start_ns, end_ns, tuple(delivered), bits, busy_ns, errors,
                         self.faults.snapshot())

    def _count_idle(self, from_ns: int, to_ns: int) -> None:
        """Idle bus between two instants: one recessive run per 11 bit times."""
        assert self.faults is not None
        start = max(from_ns, self._idle_counted_ns)
        if to_ns > start:
            self.faults.recessive_runs((to_ns - start) // (RECESSIVE_RUN_BITS * self.bit_time_ns))
            self._idle_counted_ns = to_ns

    def _fault(self, key: int, entry: tuple[int, int, int, CanFrame], now_ns: int,
               idle_ns: int, end_ns: int) -> tuple[int, int, tuple[CanFrame, int] | None] | None:
        """Fault confinement of the arbitration winner ``entry`` starting at ``now_ns``.

        None: transmit it normally. Otherwise (new idle time, busy ns inside the window, the
        frame to transmit instead or None when the bus did not carry a data frame to its end).
        """
        faults = self.faults
        assert faults is not None
        _, seq, frame_bits, frame = entry
        bit_ns = self.bit_time_ns
        self._count_idle(idle_ns, now_ns)
        node = faults.node(frame.sender)
        if node.bus_off:
            node.dropped += 1
            return now_ns, 0, None
        if node.suspend_until_ns > now_ns:  # error-passive: suspend transmission
            heapq.heappush(self._future, (node.suspend_until_ns, seq, key, frame_bits, frame))
            return now_ns, 0, None
        error, forced, position = faults.draw_error(frame.sender, frame_bits)
        if not error:
            faults.on_success(frame.sender)
            if node.state == ERROR_PASSIVE:
                node.suspend_until_ns = now_ns + (frame_bits + SUSPEND_TRANSMISSION_BITS) * bit_ns
            return None
        passive = node.state == ERROR_PASSIVE
        faults.on_error(frame.sender)
        if forced and passive:
            # the victim's passive error flag is recessive: the attacker's copy goes through
            copy = CanFrame(frame.arbitration_id, bytes(len(frame.data)), frame.is_extended_id,
                            'attacker', frame.tick, frame.queued_time_ns)
            faults.on_success('attacker')
            self._errors.append(ErrorEvent(now_ns + frame_bits * bit_ns, frame.sender,
                                           frame.arbitration_id, True))
            self._requeue(key, entry, node.bus_off)
            return now_ns, 0, (copy, data_frame_bits(copy.arbitration_id, copy.data,
                                                     copy.is_extended_id))
        if forced:
            faults.on_error('attacker')  # the victim's active flag destroys the attacker's too
        hit = 1 + int(position * max(1, frame_bits - INTERMISSION_BITS - 1))
        error_end_ns = now_ns + (hit + ERROR_FLAG_BITS + ERROR_DELIMITER_BITS) * bit_ns
        new_idle = error_end_ns + INTERMISSION_BITS * bit_ns
        self._errors.append(ErrorEvent(error_end_ns, frame.sender, frame.arbitration_id,
                                       forced))
        faults.recessive_runs(1)  # error delimiter + intermission
        self._idle_counted_ns = max(self._idle_counted_ns, new_idle)
        self._requeue(key, entry, node.bus_off)
        if node.state == ERROR_PASSIVE:
            node.suspend_until_ns = new_idle + SUSPEND_TRANSMISSION_BITS * bit_ns
        return new_idle, min(new_idle, end_ns) - now_ns, None

    def _requeue(self, key: int, entry: tuple[int, int, int, CanFrame], bus_off: bool) -> None:
        """Automatic retransmission, unless the sender just went bus-off."""
        if bus_off:
            assert self.faults is not None
            self.faults.node(entry[3].sender).dropped += 1
        else:
            self._put_ready(key, entry)
