"""The generated and written-out converters of the step path give what the reflective ones
give."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from rclpy.serialization import deserialize_message, serialize_message

from simdat_msgs.msg import CanFrame as CanFrameMsg
from simdat_msgs.msg import WorldState as WorldStateMsg
from simdat_msgs.srv import BrakeStep
from simdat_vehicle.can.frame import CanFrame
from simdat_vehicle.errors import CodecError
from simdat_vehicle.protocol.conversion import to_dataclass_reflective
from simdat_vehicle.protocol.world import Actor, WorldState
from simdat_vehicle.ros.msg_conversion import (
    default_factory,
    frame_columns,
    frame_from_msg,
    frame_to_msg,
    frames_from_columns,
    from_msg,
    has_frame_columns,
    set_frame_columns,
    to_msg,
    to_msg_reflective,
    world_from_msg,
    world_to_msg,
)

FLOATS = st.floats(allow_nan=True, allow_infinity=True, width=64)
FRAMES = st.builds(
    CanFrame, arbitration_id=st.integers(0, 0x7FF), data=st.binary(max_size=8),
    is_extended_id=st.just(False), sender=st.text(max_size=12), tick=st.integers(0, 2 ** 40),
    queued_time_ns=st.integers(0, 2 ** 62), bus_time_ns=st.integers(-1, 2 ** 62))
ACTORS = st.builds(Actor, id=st.integers(0, 2 ** 32 - 1), x_m=FLOATS, y_m=FLOATS,
                   speed_mps=FLOATS, heading_rad=FLOATS, length_m=FLOATS,
                   lane_index=st.integers(-2 ** 31, 2 ** 31 - 1))
WORLDS = st.builds(WorldState, tick=st.integers(0, 2 ** 40), ego_x_m=FLOATS,
                   ego_speed_mps=FLOATS, ego_accel_mps2=FLOATS, road_grade_rad=FLOATS,
                   lead_present=st.booleans(), lead_range_m=FLOATS,
                   lead_range_rate_mps=FLOATS, rain_mm_h=FLOATS, fog_visibility_m=FLOATS,
                   actors=st.lists(ACTORS, max_size=4).map(tuple))


def _same(a: object, b: object) -> bool:
    """Field-wise equality with NaN equal to NaN (repr keeps every float exactly)."""
    return repr(a) == repr(b)


@settings(deadline=None)  # no timing in tests: a loaded machine is slow
@given(FRAMES)
def test_frames_convert_as_the_reflective_path(frame: CanFrame) -> None:
    fast, slow = frame_to_msg(frame), to_msg_reflective(frame, CanFrameMsg)
    assert fast == slow == to_msg(frame, CanFrameMsg)
    assert frame_from_msg(fast) == from_msg(slow, CanFrame) == frame
    assert to_dataclass_reflective(slow, CanFrame) == frame


@settings(deadline=None)  # no timing in tests: a loaded machine is slow
@given(WORLDS, st.integers(0, 2 ** 62))
def test_worlds_convert_as_the_reflective_path(world: WorldState, stamp_ns: int) -> None:
    fast, slow = world_to_msg(world, stamp_ns), to_msg_reflective(world, WorldStateMsg, stamp_ns)
    assert _same(fast, slow)
    assert _same(fast, to_msg(world, WorldStateMsg, stamp_ns))
    back = world_from_msg(fast)
    assert _same(back, from_msg(slow, WorldState))
    assert _same(back, to_dataclass_reflective(slow, WorldState))
    assert _same(back, world)
    assert math.isnan(back.lead_range_m) == math.isnan(world.lead_range_m)


# CDR strings end at their first NUL, in either frame form; ids of both widths.
CDR_FRAMES = st.builds(
    CanFrame, arbitration_id=st.integers(0, 0x7FF), data=st.binary(max_size=8),
    is_extended_id=st.just(False),
    sender=st.text(st.characters(blacklist_categories=('Cs',), blacklist_characters='\x00'),
                   max_size=12),
    tick=st.integers(0, 2 ** 64 - 1), queued_time_ns=st.integers(-2 ** 63, 2 ** 63 - 1),
    bus_time_ns=st.integers(-1, 2 ** 62)) | st.builds(
    CanFrame, arbitration_id=st.integers(0, 0x1FFFFFFF), data=st.binary(max_size=8),
    is_extended_id=st.just(True))


@settings(deadline=None)  # no timing in tests: a loaded machine is slow
@given(st.lists(CDR_FRAMES, max_size=12))
def test_frame_columns_round_trip_through_cdr(frames: list[CanFrame]) -> None:
    # What the step services carry with frame_columns: the columns, serialised and read back
    # by rclpy as a request and as a response, give the frames again, in order.
    request, response = BrakeStep.Request(), BrakeStep.Response()
    set_frame_columns(request, 'rx_', frame_columns(frames))
    set_frame_columns(response, 'tx_', frame_columns(frames))
    request = deserialize_message(serialize_message(request), BrakeStep.Request)
    response = deserialize_message(serialize_message(response), BrakeStep.Response)
    assert frames_from_columns(request, 'rx_') == tuple(frames)
    assert frames_from_columns(response, 'tx_') == tuple(frames)
    assert has_frame_columns(request, 'rx_') == bool(frames)


def test_frame_columns_of_unequal_length_are_refused() -> None:
    request = BrakeStep.Request()
    set_frame_columns(request, 'rx_', frame_columns([CanFrame(0x10, b'ab'),
                                                     CanFrame(0x11, b'c')]))
    request.rx_sender = ['only one']
    with pytest.raises(CodecError, match='2 ids.*1 senders'):
        frames_from_columns(request, 'rx_')
    set_frame_columns(request, 'rx_', frame_columns([CanFrame(0x10, b'ab')]))
    request.rx_data = b'abc'
    with pytest.raises(CodecError, match='3 data bytes for dlcs summing to 2'):
        frames_from_columns(request, 'rx_')


def _interface_types() -> list[type]:
    import simdat_msgs.msg
    import simdat_msgs.srv
    services = [getattr(simdat_msgs.srv, n) for n in dir(simdat_msgs.srv) if n[0].isupper()
                and hasattr(getattr(simdat_msgs.srv, n), 'Request')]
    messages = [getattr(simdat_msgs.msg, n) for n in dir(simdat_msgs.msg) if n[0].isupper()]
    return [*messages, *(s.Request for s in services), *(s.Response for s in services)]


@pytest.mark.parametrize('msg_type', _interface_types(), ids=lambda t: t.__name__)
def test_default_factory_makes_what_the_constructor_makes(msg_type: type) -> None:
    make = default_factory(msg_type)
    assert make is not msg_type, 'fell back to the constructor'
    first, second = make(), make()
    assert first == msg_type() and repr(first) == repr(msg_type())
    for name, type_name in msg_type.get_fields_and_field_types().items():  # type: ignore
        if type_name.startswith('sequence<'):   # every instance has its own sequences
            assert getattr(first, name) is not getattr(second, name)
