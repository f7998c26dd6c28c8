"""Generic conversion between the core dataclasses and the generated simdat_msgs classes.

Core dataclasses mirror their messages field by field (a ``header`` is derived from the tick
stamp), so one converter per type pair serves every node and the supervisor. ``to_msg`` runs a
function generated once per (dataclass, message type) pair: one constructor call with every
field as a keyword (each generated property setter runs once, not after a default too), nested
and sequence fields through their own generated functions. ``to_msg_reflective`` walks the
field plan and is the reference the generated path is tested against.
"""

from __future__ import annotations

import array
import importlib
import sys
import typing
from functools import lru_cache
from typing import Any, Callable, Sequence

from builtin_interfaces.msg import Time
from std_msgs.msg import Header

from simdat_msgs.msg import CanFrame as CanFrameMsg
from simdat_msgs.msg import WorldState as WorldStateMsg
from simdat_vehicle.can.frame import CanFrame, make_frame
from simdat_vehicle.errors import CodecError
from simdat_vehicle.protocol.conversion import to_dataclass_converter
from simdat_vehicle.protocol.world import Actor, WorldState

NS_PER_S = 1_000_000_000

_FLOAT_TYPES = {'double', 'float'}
_BOOL_TYPES = {'boolean'}
_STRING_TYPES = {'string'}


def message_class(type_name: str) -> type:
    """'simdat_msgs/RadarTarget' or 'simdat_msgs/msg/RadarTarget' -> the generated class."""
    package, name = type_name.split('/')[0], type_name.split('/')[-1]
    return getattr(importlib.import_module(f'{package}.msg'), name)


def _element_type(hint: Any) -> Any:
    args = typing.get_args(hint)
    return args[0] if args else hint


def _coerce(type_name: str) -> Callable[[Any], Any]:
    if type_name in _FLOAT_TYPES:
        return float
    if type_name in _BOOL_TYPES:
        return bool
    if type_name in _STRING_TYPES:
        return str
    return int


@lru_cache(maxsize=None)
def _to_plan(dc_type: type, msg_type: type) -> tuple[tuple[str, str, Any], ...]:
    hints = typing.get_type_hints(dc_type)
    plan = []
    for name, type_name in msg_type.get_fields_and_field_types().items():
        if name == 'header':
            plan.append((name, 'header', None))
        elif type_name.startswith('sequence<uint8') or type_name.startswith('uint8['):
            plan.append((name, 'bytes', None))
        elif type_name.startswith('sequence<'):
            inner = type_name[len('sequence<'):-1].split(',')[0]
            plan.append((name, 'seq', (_element_type(hints[name]), message_class(inner))))
        elif '/' in type_name:
            plan.append((name, 'nested', (hints[name], message_class(type_name))))
        else:
            plan.append((name, 'scalar', _coerce(type_name)))
    return tuple(plan)


def to_msg(obj: Any, msg_type: type, stamp_ns: int = 0) -> Any:
    """Build a message of ``msg_type`` from a core dataclass instance (header stamped
    ``stamp_ns`` [ns])."""
    return to_msg_converter(type(obj), msg_type)(obj, stamp_ns)


_TO_MSG: dict[tuple[type, type], Callable[[Any, int], Any]] = {}


def to_msg_converter(dc_type: type, msg_type: type) -> Callable[[Any, int], Any]:
    """The generated ``convert(obj, stamp_ns) -> msg_type`` of a (dataclass, message) pair,
    built on first use; its source is in its docstring."""
    key = (dc_type, msg_type)
    convert = _TO_MSG.get(key)
    if convert is None:
        convert = _TO_MSG[key] = _compile_to_msg(dc_type, msg_type)
    return convert


def slot_setters(msg_type: type) -> dict[str, Callable[[Any, Any], None]] | None:
    """The slot setters of a generated message class, by slot name; None if the class is not
    laid out as rosidl_generator_py lays it out (one ``_<field>`` slot per field and
    ``_check_fields``) or if ROS_PYTHON_CHECK_FIELDS=1 asks its setters to check values."""
    fields = msg_type.get_fields_and_field_types()  # type: ignore[attr-defined]
    slots = set(getattr(msg_type, '__slots__', ()))
    if slots != {f'_{name}' for name in fields} | {'_check_fields'}:
        return None
    if getattr(sys.modules[msg_type.__module__], 'ros_python_check_fields', '') == '1':
        return None
    return {name: getattr(msg_type, name).__set__ for name in sorted(slots)}


_HEADER_SLOTS, _TIME_SLOTS = slot_setters(Header), slot_setters(Time)


def _header(stamp_ns: int) -> Any:
    """std_msgs/Header of a tick: ``stamp_ns`` [ns], frame 'map'."""
    sec, nanosec = divmod(stamp_ns, NS_PER_S)
    return Header(stamp=Time(sec=sec, nanosec=nanosec), frame_id='map')


def _fast_header() -> Callable[[int], Any]:
    if _HEADER_SLOTS is None or _TIME_SLOTS is None:
        return _header
    new = object.__new__
    header_check, header_stamp, header_frame = (
        _HEADER_SLOTS[k] for k in ('_check_fields', '_stamp', '_frame_id'))
    time_check, time_sec, time_nanosec = (
        _TIME_SLOTS[k] for k in ('_check_fields', '_sec', '_nanosec'))

    def header(stamp_ns: int) -> Any:
        """std_msgs/Header of a tick: ``stamp_ns`` [ns], frame 'map' (slots set directly)."""
        sec, nanosec = divmod(stamp_ns, NS_PER_S)
        stamp = new(Time)
        time_check(stamp, False)
        time_sec(stamp, sec)
        time_nanosec(stamp, nanosec)
        msg = new(Header)
        header_check(msg, False)
        header_stamp(msg, stamp)
        header_frame(msg, 'map')
        return msg
    return header


_HEADER = _fast_header()


def _compile_to_msg(dc_type: type, msg_type: type) -> Callable[[Any, int], Any]:
    """One function per pair: the message is made without ``__init__`` and each field goes
    straight into its slot (the property setters only check types, and only with
    ROS_PYTHON_CHECK_FIELDS=1); a class laid out otherwise takes the reflective path."""
    setters = slot_setters(msg_type)
    if setters is None:
        def reflective(obj: Any, stamp_ns: int) -> Any:
            return to_msg_reflective(obj, msg_type, stamp_ns)
        return reflective
    types = msg_type.get_fields_and_field_types()  # type: ignore[attr-defined]
    consts: dict[str, Any] = {'_msg': msg_type, '_new': object.__new__, '_header': _HEADER,
                              '_array': array.array, '_check': setters['_check_fields']}
    lines = ['m = _new(_msg)', '_check(m, False)']
    for name, kind, extra in _to_plan(dc_type, msg_type):
        value = f'obj.{name}'
        consts[f'_set_{name}'] = setters[f'_{name}']
        if kind == 'scalar':
            lines.append(f'_set_{name}(m, {extra.__name__}({value}))')
        elif kind == 'bytes' and types[name].startswith('sequence<uint8'):
            lines.append(f"_set_{name}(m, _array('B', bytes({value})))")
        elif kind == 'bytes':   # a fixed uint8[N] array: the property makes its numpy array
            lines.append(f'm.{name} = bytes({value})')
        elif kind == 'header':
            lines.append(f'_set_{name}(m, _header(stamp_ns))')
        else:
            inner = f'_to_{len(consts)}'
            consts[inner] = to_msg_converter(extra[0], extra[1])
            lines.append(f'_set_{name}(m, {inner}({value}, stamp_ns))' if kind == 'nested' else
                         f'_set_{name}(m, [{inner}(item, stamp_ns) for item in {value}])')
    body = '\n'.join(f'    {line}' for line in [*lines, 'return m'])
    source = f'def convert(obj, stamp_ns):\n{body}\n'
    exec(compile(source, f'<to_msg {msg_type.__name__}>', 'exec'), consts)  # noqa: S102
    convert: Callable[[Any, int], Any] = consts['convert']
    convert.__doc__ = f'A {msg_type.__name__} message from its dataclass.\n\n{source}'
    return convert


_DEFAULTS: dict[type, Callable[[], Any]] = {}


def default_factory(msg_type: type) -> Callable[[], Any]:
    """A function that returns what ``msg_type()`` returns (every field at its default), with
    the slots set directly (generated once per class; its source is in its docstring).

    ``msg_type()`` runs every property setter and builds every nested default message: 12-21 us
    for a step response, made once per tick by every client. A class laid out otherwise (or
    a default this does not know, e.g. a fixed-size array) gets ``msg_type`` itself.
    """
    found = _DEFAULTS.get(msg_type)
    if found is None:
        found = _DEFAULTS[msg_type] = _compile_default(msg_type)
    return found


def _compile_default(msg_type: type) -> Callable[[], Any]:
    setters = slot_setters(msg_type)
    if setters is None:
        return msg_type
    proto = msg_type()
    consts: dict[str, Any] = {'_cls': msg_type, '_new': object.__new__, '_array': array.array,
                              '_check': setters['_check_fields']}
    lines = ['m = _new(_cls)', '_check(m, False)']
    for name in msg_type.get_fields_and_field_types():  # type: ignore[attr-defined]
        value = getattr(proto, name)
        consts[f'_set_{name}'] = setters[f'_{name}']
        if isinstance(value, array.array) and not value:
            lines.append(f'_set_{name}(m, _array({value.typecode!r}))')
        elif isinstance(value, list) and not value:
            lines.append(f'_set_{name}(m, [])')
        elif type(value) in (bool, int, float, str):
            consts[f'_v_{name}'] = value
            lines.append(f'_set_{name}(m, _v_{name})')
        elif hasattr(type(value), 'get_fields_and_field_types'):
            consts[f'_d_{name}'] = default_factory(type(value))
            lines.append(f'_set_{name}(m, _d_{name}())')
        else:
            return msg_type
    body = '\n'.join(f'    {line}' for line in [*lines, 'return m'])
    source = f'def make():\n{body}\n'
    exec(compile(source, f'<default {msg_type.__name__}>', 'exec'), consts)  # noqa: S102
    make: Callable[[], Any] = consts['make']
    make.__doc__ = f'A {msg_type.__name__} at its defaults.\n\n{source}'
    return make


def to_msg_reflective(obj: Any, msg_type: type, stamp_ns: int = 0) -> Any:
    """``to_msg`` by walking the field plan with setattr (the reference of the generated path)."""
    msg = msg_type()
    for name, kind, extra in _to_plan(type(obj), msg_type):
        if kind == 'scalar':
            setattr(msg, name, extra(getattr(obj, name)))
        elif kind == 'bytes':
            setattr(msg, name, bytes(getattr(obj, name)))
        elif kind == 'header':
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, NS_PER_S)
            msg.header.frame_id = 'map'
        elif kind == 'nested':
            setattr(msg, name, to_msg_reflective(getattr(obj, name), extra[1], stamp_ns))
        else:
            setattr(msg, name, [to_msg_reflective(item, extra[1], stamp_ns)
                                for item in getattr(obj, name)])
    return msg


def from_msg(msg: Any, dc_type: type) -> Any:
    """Build a core dataclass instance of ``dc_type`` from a message (generated converter)."""
    return to_dataclass_converter(dc_type)(msg)


# The types of every step request and acknowledgement: the converters are bound once, and the
# way back is written out field by field (positional, no look-up of the class per frame).
# simdat_vehicle/test/test_msg_conversion.py checks them against the reflective paths.

def frame_to_msg(frame: CanFrame) -> Any:
    """simdat_msgs/CanFrame of a core frame (the generated ``to_msg(frame, CanFrameMsg)``)."""
    return _FRAME_TO_MSG(frame, 0)


def frame_from_msg(msg: Any) -> CanFrame:
    """The core frame of a simdat_msgs/CanFrame (as ``from_msg(msg, CanFrame)``)."""
    return make_frame(int(msg.arbitration_id), bytes(msg.data), bool(msg.is_extended_id),
                      str(msg.sender), int(msg.tick), int(msg.queued_time_ns),
                      int(msg.bus_time_ns))


def world_to_msg(world: WorldState, stamp_ns: int) -> Any:
    """simdat_msgs/WorldState of a snapshot, stamped ``stamp_ns`` [ns] (the generated
    ``to_msg``)."""
    return _WORLD_TO_MSG(world, stamp_ns)


def world_from_msg(msg: Any) -> WorldState:
    """The snapshot of a simdat_msgs/WorldState (as ``from_msg(msg, WorldState)``)."""
    return WorldState(
        int(msg.tick), float(msg.ego_x_m), float(msg.ego_speed_mps), float(msg.ego_accel_mps2),
        float(msg.road_grade_rad), bool(msg.lead_present), float(msg.lead_range_m),
        float(msg.lead_range_rate_mps), float(msg.rain_mm_h), float(msg.fog_visibility_m),
        tuple(Actor(int(a.id), float(a.x_m), float(a.y_m), float(a.speed_mps),
                    float(a.heading_rad), float(a.length_m), int(a.lane_index))
              for a in msg.actors))



# Frames as columns (the step services' ``frame_columns`` form, see simdat_msgs/srv/*.srv):
# rclpy converts an array of numbers in C, with no Python message object per frame; the
# CanFrame[] form costs one generated __init__ and eight property calls per frame each way.
FRAME_COLUMNS = ('tick', 'queued_time_ns', 'bus_time_ns', 'arbitration_id', 'is_extended_id',
                 'dlc', 'data', 'sender')
"""The column suffixes, after ``rx_`` (requests) or ``tx_`` (responses)."""


def frame_columns(frames: Sequence[CanFrame]) -> tuple[Any, ...]:
    """The FRAME_COLUMNS values of ``frames``, in that order (arrays of the .srv types)."""
    return (array.array('Q', [f.tick for f in frames]),
            array.array('q', [f.queued_time_ns for f in frames]),
            array.array('q', [f.bus_time_ns for f in frames]),
            array.array('I', [f.arbitration_id for f in frames]),
            [bool(f.is_extended_id) for f in frames],
            array.array('B', [len(f.data) for f in frames]),
            array.array('B', b''.join([f.data for f in frames])),
            [f.sender for f in frames])


def has_frame_columns(msg: Any, prefix: str) -> bool:
    """Whether any of ``msg``'s ``<prefix><column>`` fields holds an element."""
    return any(len(getattr(msg, prefix + name)) for name in FRAME_COLUMNS)


def set_frame_columns(msg: Any, prefix: str, columns: tuple[Any, ...]) -> None:
    """Write ``frame_columns(...)`` into ``msg``'s ``<prefix><column>`` fields."""
    for name, value in zip(FRAME_COLUMNS, columns, strict=True):
        setattr(msg, prefix + name, value)


def frames_from_columns(msg: Any, prefix: str) -> tuple[CanFrame, ...]:
    """The core frames of ``msg``'s ``<prefix><column>`` fields, in order.

    CodecError if the columns disagree in length, or the payload bytes do not add up to the
    dlc column (a hand-written request or response).
    """
    ticks, queued, bus, ids, extended, dlcs, data, senders = (
        getattr(msg, prefix + name) for name in FRAME_COLUMNS)
    count = len(ids)
    if not (len(ticks) == len(queued) == len(bus) == len(extended) == len(dlcs)
            == len(senders) == count) or sum(dlcs) != len(data):
        raise CodecError(f'{prefix}* frame columns: {len(ticks)} ticks, {len(queued)} '
                         f'queued times, {len(bus)} bus times, {count} ids, {len(extended)} '
                         f'extended flags, {len(dlcs)} dlcs and {len(senders)} senders, '
                         f'{len(data)} data bytes for dlcs summing to {sum(dlcs)}')
    payload = bytes(data)
    frames = []
    end = 0
    for tick, queued_ns, bus_ns, arbitration_id, is_extended, dlc, sender in zip(
            ticks, queued, bus, ids, extended, dlcs, senders, strict=True):
        start, end = end, end + dlc
        frames.append(make_frame(arbitration_id, payload[start:end], bool(is_extended), sender,
                                 tick, queued_ns, bus_ns))
    return tuple(frames)


_FRAME_TO_MSG = to_msg_converter(CanFrame, CanFrameMsg)
_WORLD_TO_MSG = to_msg_converter(WorldState, WorldStateMsg)
