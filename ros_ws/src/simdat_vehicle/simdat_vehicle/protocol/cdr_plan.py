"""A compiled little-endian CDR encoder per (dataclass, message type), ROS-free.

The recorder's hot path used to build a rosbags message object per message and let rosbags
serialise it. Here each (dataclass, message type) pair is compiled once into one Python
function that appends the CDR bytes straight to a bytearray with precomputed ``struct``
formats, and gives the same bytes as rosbags' ``serialize_cdr`` (checked by
``simdat_vehicle/test/test_cdr_plan.py`` on every recorded type):

- a 4-byte encapsulation header ``00 01 00 00`` (CDR, little-endian), then the fields;
- each primitive aligned to its size (max 8) relative to the end of that header, with zero
  bytes as padding; a run of consecutive fixed-size fields is one ``struct`` format, compiled
  for each of the 8 possible start offsets (mod 8), so alignment costs one table look-up;
- a string is a uint32 byte count including the NUL, the UTF-8 bytes and the NUL;
- a sequence is a uint32 element count then the elements (``uint8`` sequences as raw bytes);
- a nested message is its fields in place; a ``std_msgs/Header`` comes from the stamp
  argument (``frame_id`` = ``'map'``), not from the dataclass.
"""

from __future__ import annotations

import dataclasses
import struct
import typing
from collections.abc import Callable, Mapping, Sequence
from typing import Any, NamedTuple

from simdat_vehicle.errors import CodecError

NS_PER_S = 1_000_000_000
ENCAPSULATION = b'\x00\x01\x00\x00'  # CDR_LE, options 0
HEADER_TYPE = 'std_msgs/msg/Header'
HEADER_FRAME_ID = 'map'

# struct code, size [byte] (= CDR alignment) and Python conversion of each primitive type.
PRIMITIVES: dict[str, tuple[str, int, str]] = {
    'bool': ('?', 1, 'bool'), 'byte': ('B', 1, 'int'), 'char': ('B', 1, 'int'),
    'int8': ('b', 1, 'int'), 'uint8': ('B', 1, 'int'),
    'int16': ('h', 2, 'int'), 'uint16': ('H', 2, 'int'),
    'int32': ('i', 4, 'int'), 'uint32': ('I', 4, 'int'),
    'int64': ('q', 8, 'int'), 'uint64': ('Q', 8, 'int'),
    'float32': ('f', 4, 'float'), 'float64': ('d', 8, 'float'),
}

Encoder = Callable[[Any, int, bytearray], None]


class Field(NamedTuple):
    """One field of a message type, in declaration order.

    kind is ``'primitive'`` (detail: a PRIMITIVES key), ``'string'``, ``'bytes'`` (a uint8
    sequence), ``'nested'`` (detail: the message type name), ``'sequence'`` (detail: the
    element message type name) or ``'header'`` (a std_msgs/Header filled from the stamp).
    """

    name: str
    kind: str
    detail: str = ''


FieldLookup = Callable[[str], Sequence[Field]]


def _struct_table(codes: Sequence[tuple[str, int]]) -> tuple[struct.Struct, ...]:
    """One Struct per start offset mod 8 for a run of (struct code, alignment) items."""
    table = []
    for start in range(8):
        offset, fmt = start, '<'
        for code, align in codes:
            pad = -offset % align
            size = struct.calcsize('<' + code)
            fmt += 'x' * pad + code
            offset += pad + size
        table.append(struct.Struct(fmt))
    return tuple(table)


class _Compiler:
    """Generates the source of one encoder function and the constants it refers to."""

    def __init__(self, plan: CdrPlan, dc_type: type, type_name: str) -> None:
        self.plan = plan
        self.lines: list[str] = []
        self.consts: dict[str, Any] = {'_U32': struct.Struct('<I'), '_PAD': _PAD,
                                       '_NS': NS_PER_S}
        self.run: list[tuple[str, int, str]] = []
        self.dc_type = dc_type
        self.type_name = type_name

    def const(self, value: Any) -> str:
        name = f'_c{len(self.consts)}'
        self.consts[name] = value
        return name

    def flush(self) -> None:
        """Emit the pending run of fixed-size fields as one pack."""
        if not self.run:
            return
        table = self.const(_struct_table([(code, align) for code, align, _ in self.run]))
        args = ', '.join(expr for _, _, expr in self.run)
        self.lines.append(f'buf += {table}[(len(buf) - 4) & 7].pack({args})')
        self.run = []

    def align4(self) -> str:
        return '_PAD[-(len(buf) - 4) & 3]'

    def field(self, obj: str, field: Field, hints: dict[str, Any], depth: int) -> None:
        name, kind, detail = field
        value = f'{obj}.{name}'
        if kind == 'primitive':
            if detail not in PRIMITIVES:
                raise CodecError(f'{self.type_name}.{name}: primitive {detail!r} not supported')
            code, align, conv = PRIMITIVES[detail]
            self.run.append((code, align, f'{conv}({value})'))
        elif kind == 'header':
            self.lines.append('sec, nsec = divmod(stamp_ns, _NS)')
            frame_id = HEADER_FRAME_ID.encode() + b'\x00'
            self.run += [('i', 4, 'sec'), ('I', 4, 'nsec'), ('I', 4, str(len(frame_id))),
                         (f'{len(frame_id)}s', 1, self.const(frame_id))]
        elif kind == 'string':
            self.flush()
            self.lines += [f's = str({value}).encode()',
                           f'buf += {self.align4()}',
                           'buf += _U32.pack(len(s) + 1)', 'buf += s', "buf += b'\\x00'"]
        elif kind == 'bytes':
            self.flush()
            self.lines += [f's = bytes({value})', f'buf += {self.align4()}',
                           'buf += _U32.pack(len(s))', 'buf += s']
        elif kind == 'nested':
            child = f'o{depth}'
            self.lines.append(f'{child} = {value}')
            inner_hints = typing.get_type_hints(hints[name])
            for sub in self.plan.fields(detail):
                # Same function, same buffer: the nested fields join the current run.
                self.field(child, sub, inner_hints, depth + 1)
        elif kind == 'sequence':
            self.flush()
            element = typing.get_args(hints[name])
            if not element:
                raise CodecError(f'{self.type_name}.{name}: element type of '
                                 f'{hints[name]!r} unknown')
            encode = self.const(self.plan.encoder(element[0], detail))
            self.lines += [f'items = {value}', f'buf += {self.align4()}',
                           'buf += _U32.pack(len(items))',
                           'for item in items:', f'    {encode}(item, stamp_ns, buf)']
        else:
            raise CodecError(f'{self.type_name}.{name}: field kind {kind!r} not supported')

    def compile(self) -> Encoder:
        hints = typing.get_type_hints(self.dc_type)
        for field in self.plan.fields(self.type_name):
            self.field('obj', field, hints, 0)
        self.flush()
        body = '\n'.join(f'    {line}' for line in self.lines) or '    pass'
        source = f'def encode(obj, stamp_ns, buf):\n{body}\n'
        namespace: dict[str, Any] = dict(self.consts)
        exec(compile(source, f'<cdr plan {self.type_name}>', 'exec'), namespace)  # noqa: S102
        encode: Encoder = namespace['encode']
        encode.__doc__ = f'Append the CDR fields of a {self.type_name} to buf.\n\n{source}'
        return encode


_PAD = (b'', b'\x00', b'\x00\x00', b'\x00\x00\x00')


class CdrPlan:
    """Compiled CDR encoders, one per (dataclass, message type), built on first use.

    fields maps a message type name (``'simdat_msgs/msg/WorldState'``) to its fields; the
    caller reads them from the .msg definitions (MessageCatalog does, from rosbags).
    """

    def __init__(self, fields: FieldLookup | Mapping[str, Sequence[Field]]) -> None:
        self._lookup: FieldLookup = (fields.__getitem__ if isinstance(fields, Mapping)
                                     else fields)
        self._encoders: dict[tuple[type, str], Encoder] = {}

    def fields(self, type_name: str) -> Sequence[Field]:
        """The fields of type_name (CodecError if unknown)."""
        try:
            return self._lookup(type_name)
        except KeyError as err:
            raise CodecError(f'{type_name}: unknown message type') from err

    def encoder(self, dc_type: type, type_name: str) -> Encoder:
        """The compiled encoder of dc_type as type_name: ``encode(obj, stamp_ns, buf)``."""
        key = (dc_type, type_name)
        found = self._encoders.get(key)
        if found is None:
            if not dataclasses.is_dataclass(dc_type):
                raise CodecError(f'{dc_type!r} is not a dataclass')
            found = self._encoders[key] = _Compiler(self, dc_type, type_name).compile()
        return found

    def serialize(self, obj: Any, type_name: str, stamp_ns: int = 0) -> bytes:
        """CDR bytes (with encapsulation header) of a dataclass instance as type_name.

        stamp_ns [ns] fills a std_msgs/Header field, if the type has one.
        """
        buf = bytearray(ENCAPSULATION)
        self.encoder(type(obj), type_name)(obj, stamp_ns, buf)
        return bytes(buf)

    def serializer(self, dc_type: type, type_name: str) -> Callable[..., bytes]:
        """``serialize`` bound to one (dataclass, type): ``f(obj, stamp_ns=0) -> bytes``,
        without the per-call encoder look-up (the recorder's per-frame path)."""
        encode = self.encoder(dc_type, type_name)

        def serialize(obj: Any, stamp_ns: int = 0) -> bytes:
            buf = bytearray(ENCAPSULATION)
            encode(obj, stamp_ns, buf)
            return bytes(buf)
        return serialize


def clock_bytes(time_ns: int) -> bytes:
    """CDR bytes of a rosgraph_msgs/Clock at time_ns simulated nanoseconds."""
    sec, nanosec = divmod(time_ns, NS_PER_S)
    return ENCAPSULATION + _CLOCK.pack(sec, nanosec)


_CLOCK = struct.Struct('<iI')
