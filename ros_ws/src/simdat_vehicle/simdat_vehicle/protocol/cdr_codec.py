"""CDR encoding of core dataclasses for the recording, independent of the DDS middleware.

Fast-CDR leaves alignment padding uninitialised, so bytes from ``rclpy.serialization`` differ
between processes. The recorder encodes with the rosbags typestore instead (zeroed padding,
standard little-endian CDR), from the same .msg definitions that colcon built.

``serialize`` runs a compiled plan per (dataclass, message type) (``cdr_plan``); it gives the
bytes of ``serialize_rosbags`` (the rosbags path, kept as the reference) about ten times faster.
"""

from __future__ import annotations

import dataclasses
import typing
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from simdat_vehicle.errors import CodecError
from simdat_vehicle.protocol.cdr_plan import HEADER_TYPE, CdrPlan, Field, clock_bytes

NS_PER_S = 1_000_000_000
_BASE, _NAME, _ARRAY, _SEQUENCE = 1, 2, 3, 4
# The standard types that simdat_msgs and the recording (/clock) use, as ROS 2 Jazzy defines
# them (rosbags' ROS2_JAZZY store; test_cdr_plan checks the definitions, hashes and schema
# text equal to that store's).
STANDARD_TYPES = {
    'builtin_interfaces/msg/Time': 'int32 sec\nuint32 nanosec\n',
    'std_msgs/msg/Header': 'builtin_interfaces/Time stamp\nstring frame_id\n',
    'rosgraph_msgs/msg/Clock': 'builtin_interfaces/Time clock\n',
}


def _simdat_msgs_dir() -> Path:
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
    try:
        return Path(get_package_share_directory('simdat_msgs')) / 'msg'
    except PackageNotFoundError as err:
        raise CodecError('simdat_msgs is not installed: source ros_ws/install/setup.sh '
                             '(tools/env.sh) first') from err


_SHARED: dict[Path | None, MessageCatalog] = {}


def shared_catalog() -> MessageCatalog:
    """This process's catalog of the installed simdat_msgs, built once.

    Building one (a rosbags typestore of ours and the standard types they use, plus the
    compiled plans) costs ~0.04 s, and a run used to build one for its recorder and another
    to score itself; the catalog is not
    changed after it is built (its plan caches only grow), so every user can share it.
    """
    catalog = _SHARED.get(None)
    if catalog is None:
        catalog = _SHARED[None] = MessageCatalog()
    return catalog


class MessageCatalog:
    """Message definitions, type hashes and serializers of every recorded type."""

    def __init__(self, msg_dir: Path | None = None) -> None:
        directory = msg_dir if msg_dir is not None else _simdat_msgs_dir()
        types: dict[str, Any] = {}
        for path in sorted(directory.glob('*.msg')):
            types.update(get_types_from_msg(path.read_text(), f'simdat_msgs/msg/{path.stem}'))
        if not types:
            raise CodecError(f'{directory}: no .msg files')
        self._types = types
        # Ours and the three standard types they and the recording use: the whole Jazzy
        # store takes ~0.13 s to build (a run's first recorder paid it); any other type
        # asked for brings it in (_full), with the same definitions of these.
        self._store: Typestore = get_typestore(Stores.EMPTY)
        for name, text in STANDARD_TYPES.items():
            self._store.register(get_types_from_msg(text, name))
        self._store.register(types)
        self._complete = False
        # Field plans per (dataclass, message type), built once: encoding is on the hot path.
        self._plans: dict[tuple[type, str], tuple[tuple[str, str, Any], ...]] = {}
        self._fast = CdrPlan(self.fields)

    def _store_for(self, type_name: str) -> Typestore:
        """The typestore, the whole Jazzy one if ``type_name`` is none of the small one's."""
        if type_name not in self._store.fielddefs and not self._complete:
            store = get_typestore(Stores.ROS2_JAZZY)
            store.register(self._types)
            self._store, self._complete = store, True
        return self._store

    def msgdef(self, type_name: str) -> str:
        """The ros2msg schema text (definition plus its dependencies) of a type."""
        return self._store_for(type_name).generate_msgdef(type_name, ros_version=2)[0]

    def type_hash(self, type_name: str) -> str:
        """RIHS01 type hash of type_name (rosbag2 metadata and MCAP schemas)."""
        return self._store_for(type_name).hash_rihs01(type_name)

    def serialize(self, obj: Any, type_name: str, stamp_ns: int = 0) -> bytes:
        """CDR bytes of a core dataclass instance as message ``type_name`` (compiled plan).

        stamp_ns [ns] fills the std_msgs/Header, if the type has one.
        """
        return self._fast.serialize(obj, type_name, stamp_ns)

    def serializer(self, dc_type: type, type_name: str) -> Callable[..., bytes]:
        """``serialize`` bound to one (dataclass, message type): ``f(obj, stamp_ns=0)``."""
        return self._fast.serializer(dc_type, type_name)

    def serialize_clock(self, time_ns: int) -> bytes:
        """CDR bytes of a rosgraph_msgs/Clock at time_ns simulated nanoseconds."""
        return clock_bytes(time_ns)

    def serialize_rosbags(self, obj: Any, type_name: str, stamp_ns: int = 0) -> bytes:
        """The same bytes as ``serialize``, through rosbags message objects (the reference)."""
        store = self._store_for(type_name)
        return bytes(store.serialize_cdr(self._build(obj, type_name, stamp_ns), type_name))

    def serialize_clock_rosbags(self, time_ns: int) -> bytes:
        """The same bytes as ``serialize_clock``, through rosbags (the reference)."""
        Clock = self._store.types['rosgraph_msgs/msg/Clock']
        Time = self._store.types['builtin_interfaces/msg/Time']
        sec, nanosec = divmod(time_ns, NS_PER_S)
        return bytes(self._store.serialize_cdr(Clock(clock=Time(sec=sec, nanosec=nanosec)),
                                               'rosgraph_msgs/msg/Clock'))

    def deserialize(self, data: bytes, type_name: str) -> Any:
        """Decode CDR bytes of type_name into a rosbags message object."""
        return self._store_for(type_name).deserialize_cdr(data, type_name)

    def fields(self, type_name: str) -> tuple[Field, ...]:
        """type_name's fields for the compiled plan, from the rosbags field definitions."""
        fields: list[Field] = []
        for name, (node, spec) in self._store_for(type_name).fielddefs[type_name][1]:
            detail: Any = spec  # its shape depends on node (rosbags' union type)
            if name == 'header' and detail == HEADER_TYPE:
                fields.append(Field(name, 'header'))
            elif node == _SEQUENCE and detail[0] == (_BASE, ('uint8', 0)):
                fields.append(Field(name, 'bytes'))
            elif node == _SEQUENCE and detail[0][0] == _NAME:
                fields.append(Field(name, 'sequence', detail[0][1]))
            elif node == _NAME:
                fields.append(Field(name, 'nested', detail))
            elif node == _BASE and detail[0] == 'string':
                fields.append(Field(name, 'string'))
            elif node == _BASE:
                fields.append(Field(name, 'primitive', detail[0]))
            else:
                raise CodecError(f'{type_name}.{name}: field kind {node} not supported')
        return tuple(fields)

    def _header(self, stamp_ns: int) -> Any:
        Header = self._store.types['std_msgs/msg/Header']
        Time = self._store.types['builtin_interfaces/msg/Time']
        sec, nanosec = divmod(stamp_ns, NS_PER_S)
        return Header(stamp=Time(sec=sec, nanosec=nanosec), frame_id='map')

    def _plan(self, dc_type: type, type_name: str) -> tuple[tuple[str, str, Any], ...]:
        cached = self._plans.get((dc_type, type_name))
        if cached is None:
            cached = self._plans[(dc_type, type_name)] = self._make_plan(dc_type, type_name)
        return cached

    def _make_plan(self, dc_type: type, type_name: str) -> tuple[tuple[str, str, Any], ...]:
        hints = typing.get_type_hints(dc_type)
        plan: list[tuple[str, str, Any]] = []
        for name, (node, detail) in self._store_for(type_name).fielddefs[type_name][1]:
            if name == 'header' and detail == 'std_msgs/msg/Header':
                plan.append((name, 'header', None))
            elif node == _SEQUENCE and detail[0] == (_BASE, ('uint8', 0)):
                plan.append((name, 'bytes', None))
            elif node == _SEQUENCE and detail[0][0] == _NAME:
                inner = typing.get_args(hints[name])[0]
                plan.append((name, 'seq', (inner, detail[0][1])))
            elif node == _NAME:
                plan.append((name, 'nested', (hints[name], detail)))
            elif node == _BASE and detail[0] in {'float32', 'float64'}:
                plan.append((name, 'scalar', float))
            elif node == _BASE and detail[0] == 'bool':
                plan.append((name, 'scalar', bool))
            elif node == _BASE and detail[0] == 'string':
                plan.append((name, 'scalar', str))
            elif node == _BASE:
                plan.append((name, 'scalar', int))
            else:
                raise CodecError(f'{type_name}.{name}: field kind {node} not supported')
        if not dataclasses.is_dataclass(dc_type):
            raise CodecError(f'{dc_type!r} is not a dataclass')
        return tuple(plan)

    def _build(self, obj: Any, type_name: str, stamp_ns: int) -> Any:
        values: dict[str, Any] = {}
        for name, kind, extra in self._plan(type(obj), type_name):
            if kind == 'scalar':
                values[name] = extra(getattr(obj, name))
            elif kind == 'bytes':
                values[name] = np.frombuffer(bytes(getattr(obj, name)), dtype=np.uint8)
            elif kind == 'header':
                values[name] = self._header(stamp_ns)
            elif kind == 'nested':
                values[name] = self._build(getattr(obj, name), extra[1], stamp_ns)
            else:
                values[name] = [self._build(item, extra[1], stamp_ns)
                                for item in getattr(obj, name)]
        return self._store_for(type_name).types[type_name](**values)
