"""Messages to core dataclasses, for any message object: rclpy's generated classes and the
rosbags objects read back from a recording alike.

Core dataclasses mirror their messages field by field, so the dataclass's own type hints say
how to convert each field. ``to_dataclass`` runs one function generated per dataclass (its
source is one call of the class with every field converted, built on first use): the
supervisor converts every client's state on every tick. ``to_dataclass_reflective`` is the
plan-walking reference it is tested against (simdat_vehicle/test/test_msg_conversion.py).
"""

from __future__ import annotations

import dataclasses
import typing
from typing import Any, Callable

from simdat_vehicle.errors import CodecError

_SCALARS = (bool, int, float, str)
_plans: dict[type, tuple[tuple[str, str, Any], ...]] = {}
_converters: dict[type, Callable[[Any], Any]] = {}
_SCALAR_NAMES = {bool: 'bool', int: 'int', float: 'float', str: 'str'}


def _plan(cls: type) -> tuple[tuple[str, str, Any], ...]:
    hints = typing.get_type_hints(cls)
    plan: list[tuple[str, str, Any]] = []
    for field in dataclasses.fields(cls):
        hint = hints[field.name]
        args = typing.get_args(hint)
        if hint is bytes:
            plan.append((field.name, 'bytes', None))
        elif typing.get_origin(hint) is tuple and args and dataclasses.is_dataclass(args[0]):
            plan.append((field.name, 'seq', args[0]))
        elif isinstance(hint, type) and dataclasses.is_dataclass(hint):
            plan.append((field.name, 'nested', hint))
        elif hint in _SCALARS:
            plan.append((field.name, 'scalar', hint))
        else:
            raise CodecError(f'{cls.__name__}.{field.name}: cannot convert a field of {hint!r}')
    return tuple(plan)


def to_dataclass(msg: Any, cls: type) -> Any:
    """An instance of the core dataclass ``cls`` from a message with the same field names."""
    return to_dataclass_converter(cls)(msg)


def compile_converter(cls: type) -> Callable[[Any], Any]:
    """The generated ``convert(msg) -> cls`` of ``cls``: no plan walk, no dict of values.

    Nested and sequence fields call their own generated converters; the source is in the
    function's docstring.
    """
    consts: dict[str, Any] = {'_cls': cls}
    args = []
    for name, kind, extra in _plan(cls):
        value = f'msg.{name}'
        if kind == 'scalar':
            args.append(f'{name}={_SCALAR_NAMES[extra]}({value})')
        elif kind == 'bytes':
            args.append(f'{name}=bytes({value})')
        else:
            inner = f'_to_{len(consts)}'
            consts[inner] = to_dataclass_converter(extra)
            args.append(f'{name}={inner}({value})' if kind == 'nested' else
                        f'{name}=tuple([{inner}(item) for item in {value}])')
    source = f'def convert(msg):\n    return _cls({", ".join(args)})\n'
    exec(compile(source, f'<to_dataclass {cls.__name__}>', 'exec'), consts)  # noqa: S102
    convert: Callable[[Any], Any] = consts['convert']
    convert.__doc__ = f'A {cls.__name__} from its message.\n\n{source}'
    return convert


def to_dataclass_converter(cls: type) -> Callable[[Any], Any]:
    """The cached generated converter of ``cls`` (``to_dataclass(msg, cls)`` without a look-up
    of the class per call)."""
    convert = _converters.get(cls)
    if convert is None:
        convert = _converters[cls] = compile_converter(cls)
    return convert


def to_dataclass_reflective(msg: Any, cls: type) -> Any:
    """``to_dataclass`` by walking the field plan (the reference of the generated path)."""
    plan = _plans.get(cls)
    if plan is None:
        plan = _plans[cls] = _plan(cls)
    values: dict[str, Any] = {}
    for name, kind, extra in plan:
        value = getattr(msg, name)
        if kind == 'scalar':
            values[name] = extra(value)
        elif kind == 'bytes':
            values[name] = bytes(value)
        elif kind == 'nested':
            values[name] = to_dataclass_reflective(value, extra)
        else:
            values[name] = tuple(to_dataclass_reflective(item, extra) for item in value)
    return cls(**values)
