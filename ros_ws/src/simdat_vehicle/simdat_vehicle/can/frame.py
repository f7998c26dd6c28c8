"""The CAN frame as every core module sees it (mirror of simdat_msgs/CanFrame)."""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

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

    def __init__(self, arbitration_id: int, data: bytes, is_extended_id: bool = False,
                 sender: str = '', tick: int = 0, queued_time_ns: int = 0,
                 bus_time_ns: int = NOT_SENT_NS) -> None:
        # Hand-written: every frame of a run is built at least twice (queued, delivered), and
        # the slot setters cost half of the frozen dataclass's object.__setattr__ calls.
        limit = MAX_EXTENDED_ID if is_extended_id else MAX_STANDARD_ID
        if not 0 <= arbitration_id <= limit:
            raise ValueError(f'CAN id 0x{arbitration_id:X} out of range (max 0x{limit:X})')
        if len(data) > 8:
            raise ValueError(f'CAN id 0x{arbitration_id:X}: {len(data)} data bytes > 8')
        _SET_ID(self, arbitration_id)
        _SET_DATA(self, data)
        _SET_EXTENDED(self, is_extended_id)
        _SET_SENDER(self, sender)
        _SET_TICK(self, tick)
        _SET_QUEUED(self, queued_time_ns)
        _SET_BUS_TIME(self, bus_time_ns)

    @property
    def dlc(self) -> int:
        """Data length code: the number of data bytes (0-8, classic CAN)."""
        return len(self.data)

    def delivered(self, bus_time_ns: int) -> CanFrame:
        """The same frame stamped with its end-of-frame time on the bus."""
        return replace(self, bus_time_ns=bus_time_ns)


# The slots' own setters (they bypass the frozen __setattr__, which only guards users).
_SET_ID, _SET_DATA, _SET_EXTENDED, _SET_SENDER, _SET_TICK, _SET_QUEUED, _SET_BUS_TIME = (
    vars(CanFrame)[f.name].__set__ for f in fields(CanFrame))
