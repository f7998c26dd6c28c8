"""The CAN frame as every core module sees it (mirror of simdat_msgs/CanFrame)."""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import partial

MAX_STANDARD_ID = 0x7FF
MAX_EXTENDED_ID = 0x1FFFFFFF
NOT_SENT_NS = -1


@dataclass(frozen=True, slots=True, init=False)
class CanFrame:
    """A classic CAN 2.0 data frame.

    Times are simulated nanoseconds. ``bus_time_ns`` is the end of the frame on the bus as
    decided by arbitration; it is ``NOT_SENT_NS`` while the frame is only queued.
    ``sender`` is ground truth (who really sent it): an IDS must never read it.
    """

    arbitration_id: int
    data: bytes
    is_extended_id: bool = False
    sender: str = ''
    tick: int = 0
    queued_time_ns: int = 0
    bus_time_ns: int = NOT_SENT_NS

    def __new__(cls, arbitration_id: int, data: bytes, is_extended_id: bool = False,
                sender: str = '', tick: int = 0, queued_time_ns: int = 0,
                bus_time_ns: int = NOT_SENT_NS) -> CanFrame:
        """A checked frame: the ID within 11 (or 29, extended) bits, at most 8 data bytes."""
        # Hand-written, and in __new__: every frame of a run is built at least twice (queued,
        # delivered). Plain slot stores on a twin layout, then __class__ assignment (CPython
        # checks that the layouts are equal), cost a third of the frozen slots' setters, and
        # no __init__ is left for type() to call.
        limit = MAX_EXTENDED_ID if is_extended_id else MAX_STANDARD_ID
        if not 0 <= arbitration_id <= limit:
            raise ValueError(f'CAN id 0x{arbitration_id:X} out of range (max 0x{limit:X})')
        if len(data) > 8:
            raise ValueError(f'CAN id 0x{arbitration_id:X}: {len(data)} data bytes > 8')
        frame = _NEW(_Unfrozen)
        frame.arbitration_id = arbitration_id
        frame.data = data
        frame.is_extended_id = is_extended_id
        frame.sender = sender
        frame.tick = tick
        frame.queued_time_ns = queued_time_ns
        frame.bus_time_ns = bus_time_ns
        frame.__class__ = cls  # type: ignore[assignment]
        return frame  # type: ignore[return-value]

    def __getnewargs__(self) -> tuple[int, bytes, bool, str, int, int, int]:
        """The constructor's arguments, for copy and pickle (``__new__`` needs them)."""
        return (self.arbitration_id, self.data, self.is_extended_id, self.sender, self.tick,
                self.queued_time_ns, self.bus_time_ns)

    @property
    def dlc(self) -> int:
        """Data length code: the number of data bytes (0-8, classic CAN)."""
        return len(self.data)

    def delivered(self, bus_time_ns: int) -> CanFrame:
        """The same frame stamped with its end-of-frame time on the bus."""
        return replace(self, bus_time_ns=bus_time_ns)


class _Unfrozen:
    """CanFrame's slot layout without its frozen ``__setattr__``: ``__new__`` fills one."""

    __slots__ = CanFrame.__slots__
    arbitration_id: int
    data: bytes
    is_extended_id: bool
    sender: str
    tick: int
    queued_time_ns: int
    bus_time_ns: int


_NEW = object.__new__


make_frame = partial(CanFrame.__new__, CanFrame)
"""``CanFrame(...)``: the same arguments, checks and result, for producers on a hot path.

A plain call skips ``type()``'s call protocol, which turns keyword arguments into a dict and
back: with keywords about 0.2 us of the constructor's 0.47 (bench/bus.py prints both).
"""
