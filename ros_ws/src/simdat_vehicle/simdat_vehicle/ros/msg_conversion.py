"""Generic conversion between the core dataclasses and the generated simdat_msgs classes.

Core dataclasses mirror their messages field by field (a ``header`` is derived from the tick
stamp), so one reflective converter per type pair serves every node and the supervisor. The
per-pair plan is built once and cached: the hot path is a flat loop of setattr calls.
"""

from __future__ import annotations

import importlib
import typing
from functools import lru_cache
from typing import Any, Callable

from builtin_interfaces.msg import Time
from std_msgs.msg import Header

from simdat_msgs.msg import Actor as ActorMsg
from simdat_msgs.msg import CanFrame as CanFrameMsg
from simdat_msgs.msg import WorldState as WorldStateMsg
from simdat_vehicle.can.frame import CanFrame
from simdat_vehicle.protocol.conversion import to_dataclass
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
    """Build a message of ``msg_type`` from a core dataclass instance."""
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
            setattr(msg, name, to_msg(getattr(obj, name), extra[1], stamp_ns))
        else:
            setattr(msg, name, [to_msg(item, extra[1], stamp_ns) for item in getattr(obj, name)])
    return msg


def from_msg(msg: Any, dc_type: type) -> Any:
    """Build a core dataclass instance of ``dc_type`` from a message."""
    return to_dataclass(msg, dc_type)


# The types of every step request and acknowledgement, written out field by field: the
# reflective path above costs several times as much per frame, on every tick of every client.
# tests/test_node_requests.py checks both paths give equal messages and dataclasses.

def frame_to_msg(frame: CanFrame) -> Any:
    """simdat_msgs/CanFrame of a core frame (same fields as ``to_msg(frame, CanFrameMsg)``)."""
    return CanFrameMsg(tick=int(frame.tick), queued_time_ns=int(frame.queued_time_ns),
                       bus_time_ns=int(frame.bus_time_ns),
                       arbitration_id=int(frame.arbitration_id),
                       is_extended_id=bool(frame.is_extended_id), dlc=len(frame.data),
                       data=bytes(frame.data), sender=str(frame.sender))


def frame_from_msg(msg: Any) -> CanFrame:
    """The core frame of a simdat_msgs/CanFrame (as ``from_msg(msg, CanFrame)``)."""
    return CanFrame(int(msg.arbitration_id), bytes(msg.data), bool(msg.is_extended_id),
                    str(msg.sender), int(msg.tick), int(msg.queued_time_ns),
                    int(msg.bus_time_ns))


def world_to_msg(world: WorldState, stamp_ns: int) -> Any:
    """simdat_msgs/WorldState of a snapshot, stamped ``stamp_ns`` [ns] (as ``to_msg``)."""
    sec, nanosec = divmod(stamp_ns, NS_PER_S)
    return WorldStateMsg(
        header=Header(stamp=Time(sec=sec, nanosec=nanosec), frame_id='map'),
        tick=int(world.tick), ego_x_m=float(world.ego_x_m),
        ego_speed_mps=float(world.ego_speed_mps), ego_accel_mps2=float(world.ego_accel_mps2),
        road_grade_rad=float(world.road_grade_rad), lead_present=bool(world.lead_present),
        lead_range_m=float(world.lead_range_m),
        lead_range_rate_mps=float(world.lead_range_rate_mps),
        rain_mm_h=float(world.rain_mm_h), fog_visibility_m=float(world.fog_visibility_m),
        actors=[ActorMsg(id=int(a.id), x_m=float(a.x_m), y_m=float(a.y_m),
                         speed_mps=float(a.speed_mps), heading_rad=float(a.heading_rad),
                         length_m=float(a.length_m), lane_index=int(a.lane_index))
                for a in world.actors])


def world_from_msg(msg: Any) -> WorldState:
    """The snapshot of a simdat_msgs/WorldState (as ``from_msg(msg, WorldState)``)."""
    return WorldState(
        int(msg.tick), float(msg.ego_x_m), float(msg.ego_speed_mps), float(msg.ego_accel_mps2),
        float(msg.road_grade_rad), bool(msg.lead_present), float(msg.lead_range_m),
        float(msg.lead_range_rate_mps), float(msg.rain_mm_h), float(msg.fog_visibility_m),
        tuple(Actor(int(a.id), float(a.x_m), float(a.y_m), float(a.speed_mps),
                    float(a.heading_rad), float(a.length_m), int(a.lane_index))
              for a in msg.actors))
