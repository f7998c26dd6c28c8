"""CanFrame: built in ``__new__`` on a twin slot layout, yet a plain frozen dataclass."""

from __future__ import annotations

import copy
import dataclasses
import pickle

import pytest

from simdat_vehicle.can import frame as frame_module
from simdat_vehicle.can.frame import NOT_SENT_NS, CanFrame, make_frame


def test_fields_defaults_and_value_semantics() -> None:
    frame = CanFrame(0x123, b'\x01\x02', sender='ecu', queued_time_ns=5)
    assert (frame.arbitration_id, frame.data, frame.is_extended_id, frame.sender, frame.tick,
            frame.queued_time_ns, frame.bus_time_ns) == (0x123, b'\x01\x02', False, 'ecu', 0,
                                                        5, NOT_SENT_NS)
    assert type(frame) is CanFrame and frame.dlc == 2
    same = CanFrame(arbitration_id=0x123, data=b'\x01\x02', sender='ecu', queued_time_ns=5)
    assert frame == same and hash(frame) == hash(same)
    assert frame != dataclasses.replace(frame, tick=1)
    assert dataclasses.asdict(frame)['sender'] == 'ecu'
    assert frame.delivered(99) == CanFrame(0x123, b'\x01\x02', False, 'ecu', 0, 5, 99)


def test_frozen_and_copyable() -> None:
    frame = CanFrame(0x1ABCDE12, b'\xff' * 8, True, 'x', 3, 4, 5)
    with pytest.raises(dataclasses.FrozenInstanceError):
        frame.tick = 1  # type: ignore[misc]
    for twin in (copy.copy(frame), copy.deepcopy(frame), pickle.loads(pickle.dumps(frame))):
        assert type(twin) is CanFrame and twin == frame


def test_user_input_still_validated() -> None:
    with pytest.raises(ValueError, match='CAN id 0x800 out of range'):
        CanFrame(0x800, b'')
    with pytest.raises(ValueError, match='out of range'):
        CanFrame(-1, b'')
    with pytest.raises(ValueError, match='9 data bytes > 8'):
        CanFrame(0x1, bytes(9))
    assert CanFrame(0x1FFFFFFF, b'', True).is_extended_id


def test_twin_layout_matches() -> None:
    # __new__ fills a _Unfrozen and re-classes it: CPython refuses unequal layouts, this
    # keeps the field lists equal too
    names = tuple(f.name for f in dataclasses.fields(CanFrame))
    assert frame_module._Unfrozen.__slots__ == CanFrame.__slots__ == names


def test_make_frame_is_the_constructor() -> None:
    for args, kwargs in (((0x123, b'\x01'), {'sender': 'ecu', 'tick': 2, 'queued_time_ns': 7}),
                         ((0x1ABCDE12, b'', True, 'a', 1, 2, 3), {}),
                         ((0x7FF, bytes(8)), {})):
        made = make_frame(*args, **kwargs)
        assert type(made) is CanFrame and made == CanFrame(*args, **kwargs)
        assert hash(made) == hash(CanFrame(*args, **kwargs))
    for bad in ((0x800, b''), (1, bytes(9))):
        with pytest.raises(ValueError) as made_error:
            make_frame(*bad)
        with pytest.raises(ValueError) as built_error:
            CanFrame(*bad)
        assert str(made_error.value) == str(built_error.value)
