"""Schema base of every configuration file: safe YAML loading, strict models, one-line errors.

Scenarios, vehicle presets, IDS profiles and sweeps are YAML files checked by pydantic v2
models built on :class:`ConfigModel`. Use it in three steps::

    class Burst(ConfigModel):
        window_s: float = Field(0.1, gt=0.0)          # finite; "abc", .nan, .inf rejected

    doc = load_mapping(path, error=ProfileError)       # bytes, size, aliases, duplicates checked
    burst = validate_config(Burst, doc, path, error=ProfileError)

Every failure raises ``error('<file>: <key.path>: <reason>')`` on one line. File-level
problems use the pseudo keys ``<file>`` (unreadable, too large, binary, not UTF-8) and
``<yaml>`` (syntax, aliases, duplicate keys, nesting). ROS-free; no import of other simdat
packages, so every package can build on it.
"""

from __future__ import annotations

import copy
import math
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Annotated, Any, Self, TypeVar, Union, get_args, get_origin

import yaml
from pydantic import AfterValidator, AllowInfNan, BaseModel, ConfigDict, Strict, ValidationError

from simdat_vehicle.errors import ConfigFileError

MAX_CONFIG_BYTES = 1 << 20
"""Largest configuration file read [bytes] (1 MiB; the largest shipped file is ~10 kB)."""
MAX_YAML_DEPTH = 32
"""Deepest nesting of YAML collections accepted (shipped files nest at most 5 deep)."""

T = TypeVar('T')
Items = Annotated[tuple[T, ...], Strict(False)]
"""A YAML list read as a tuple: the container is lax (list -> tuple), its items stay strict."""


def _not_nan(value: float) -> float:
    if math.isnan(value):
        raise ValueError('must not be NaN')
    return value


FloatOrInf = Annotated[float, AllowInfNan(True), AfterValidator(_not_nan)]
"""A float that may be +-inf (``.inf`` in YAML, e.g. 'no fog'), never NaN."""

ErrorType = type[Exception]


class ConfigModel(BaseModel):
    """Base of every configuration model: unknown keys, coercions and non-finite floats refused.

    ``strict=True``: an int field refuses 10.7, 10.0, true and '10'; a float field takes an int
    but refuses '1.5'; a str field refuses numbers. ``allow_inf_nan=False``: a float field
    refuses ``.nan`` and ``.inf`` unless typed :data:`FloatOrInf`. Lists need :data:`Items`
    (or ``list[...]``) because strict tuples refuse lists. Models are frozen (hashable, safe to
    share between clients).
    """

    model_config = ConfigDict(extra='forbid', strict=True, allow_inf_nan=False, frozen=True,
                              validate_default=False, populate_by_name=False,
                              use_attribute_docstrings=True)

    def replace(self, **changes: Any) -> Self:
        """A copy with ``changes`` applied and validated again (``dataclasses.replace``)."""
        return self.model_validate({**self.model_dump(), **changes})


class KeyedValueError(ValueError):
    """Raised inside a model validator to blame a key below the model (cross-field checks).

    ``raise KeyedValueError('ego_lane', 'must be < lanes (3), got 3')`` in a validator of the
    ``environment`` model reports ``environment.ego_lane: must be < lanes (3), got 3``.
    """

    def __init__(self, key: str, reason: str) -> None:
        super().__init__(reason)
        self.key = key
        self.reason = reason


# --- safe YAML ------------------------------------------------------------------------------

class _ConfigLoader(yaml.SafeLoader):
    """SafeLoader without aliases (no alias bombs), duplicate keys or unbounded nesting."""

    _depth = 0

    def compose_node(self, parent: Any, index: Any) -> Any:
        if self.check_event(yaml.AliasEvent):
            event = self.peek_event()
            raise yaml.composer.ComposerError(
                None, None, 'aliases (*name) are not allowed in configuration files',
                event.start_mark)
        if self.check_event(yaml.SequenceStartEvent, yaml.MappingStartEvent):
            if self._depth >= MAX_YAML_DEPTH:
                raise yaml.composer.ComposerError(
                    None, None, f'nested deeper than {MAX_YAML_DEPTH} levels',
                    self.peek_event().start_mark)
            self._depth += 1
            try:
                return super().compose_node(parent, index)
            finally:
                self._depth -= 1
        return super().compose_node(parent, index)

    def construct_mapping(self, node: Any, deep: bool = False) -> Any:
        if isinstance(node, yaml.MappingNode):
            self.flatten_mapping(node)
            seen: list[Any] = []
            for key_node, _ in node.value:
                key = self.construct_object(key_node, deep=True)
                if key in seen:
                    raise yaml.constructor.ConstructorError(
                        None, None, f'duplicate key {key!r}', key_node.start_mark)
                seen.append(key)
        return super().construct_mapping(node, deep)


# YAML 1.1 (PyYAML) reads 1e6 and 1.5e7 as strings (its floats need a dot and a signed
# exponent); YAML 1.2 and every editor read them as numbers. Config files follow YAML 1.2 here.
_ConfigLoader.add_implicit_resolver(
    'tag:yaml.org,2002:float',
    re.compile(r'^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$'),
    list('-+0123456789.'))

_CONTROL = {c for c in range(32) if chr(c) not in '\t\n\r'} | {0x7F}
_CONTROL_CHAR = re.compile('[' + ''.join(re.escape(chr(c)) for c in sorted(_CONTROL)) + ']')
_PARSED: dict[str, Any] = {}
"""Parsed documents by their text (parse_yaml is a pure function of it), at most _PARSED_MAX."""
_PARSED_MAX = 64


def _fail(error: ErrorType, source: str, key: str, reason: str) -> Exception:
    return error(f'{source}: {key}: {reason}')


def decode_config_bytes(data: bytes, source: str, *, error: ErrorType = ConfigFileError
                        ) -> str:
    """UTF-8 text of a configuration file; binary, UTF-16/32 and invalid UTF-8 refused."""
    if data.startswith((b'\xff\xfe', b'\xfe\xff')):
        raise _fail(error, source, '<file>', 'UTF-16/32 text; save the file as UTF-8')
    nul = data.find(b'\x00')
    if nul >= 0:
        raise _fail(error, source, '<file>', f'binary data (NUL byte at offset {nul}), expected '
                    'UTF-8 YAML text')
    try:
        text = data.decode('utf-8-sig')
    except UnicodeDecodeError as err:
        raise _fail(error, source, '<file>', f'not UTF-8 text (byte 0x{data[err.start]:02x} at '
                    f'offset {err.start})') from err
    found = _CONTROL_CHAR.search(text)   # the first control character, as a scan finds it
    if found is not None:
        offset, char = found.start(), found.group()
        line = text.count('\n', 0, offset) + 1
        raise _fail(error, source, '<file>', f'binary data (control character '
                    f'0x{ord(char):02x} on line {line}), expected UTF-8 YAML text')
    return text


def read_config_text(path: Path | str, *, max_bytes: int = MAX_CONFIG_BYTES,
                     error: ErrorType = ConfigFileError) -> str:
    """The text of a configuration file, read at most ``max_bytes`` [bytes] of it."""
    path = Path(path)
    try:
        with path.open('rb') as stream:
            data = stream.read(max_bytes + 1)
    except OSError as err:
        raise _fail(error, str(path), '<file>', str(err.strerror or err)) from err
    if len(data) > max_bytes:
        raise _fail(error, str(path), '<file>', f'larger than the limit of {max_bytes} bytes '
                    'for a configuration file')
    return decode_config_bytes(data, str(path), error=error)


def _yaml_reason(err: yaml.YAMLError) -> str:
    if isinstance(err, yaml.MarkedYAMLError):
        mark = err.problem_mark or err.context_mark
        where = f'line {mark.line + 1} column {mark.column + 1}: ' if mark is not None else ''
        problem = err.problem or err.context or 'invalid YAML'
        context = f' ({err.context})' if err.context and err.problem else ''
        return ' '.join(f'{where}{problem}{context}'.split())
    return ' '.join(str(err).split())


def parse_yaml(text: str, source: str = '<memory>', *, error: ErrorType = ConfigFileError
               ) -> Any:
    """One YAML document parsed safely (no aliases, no duplicate keys, bounded nesting)."""
    loader = _ConfigLoader(text)
    try:
        return loader.get_single_data()
    except yaml.YAMLError as err:
        raise _fail(error, source, '<yaml>', _yaml_reason(err)) from err
    finally:
        loader.dispose()


def load_yaml(path: Path | str, *, max_bytes: int = MAX_CONFIG_BYTES,
              error: ErrorType = ConfigFileError) -> Any:
    """A configuration file read and parsed safely; None for an empty file.

    The file is read every time (an edit is seen at once), but a text parsed before in this
    process is not parsed again: a run loads its preset and profile several times (each ECU
    core, the checks, the digest), ~10 ms of PyYAML each. The caller gets its own deep copy.
    """
    text = read_config_text(path, max_bytes=max_bytes, error=error)
    if text not in _PARSED:
        doc = parse_yaml(text, str(path), error=error)   # errors are raised, never cached
        if len(_PARSED) >= _PARSED_MAX:
            _PARSED.pop(next(iter(_PARSED)))
        _PARSED[text] = doc
    return copy.deepcopy(_PARSED[text])


def load_mapping(path: Path | str, *, max_bytes: int = MAX_CONFIG_BYTES,
                 error: ErrorType = ConfigFileError) -> dict[str, Any]:
    """A configuration file whose top level must be a mapping (an empty file is refused)."""
    doc = load_yaml(path, max_bytes=max_bytes, error=error)
    if doc is None:
        raise _fail(error, str(path), '<root>', 'empty file, expected a mapping')
    if not isinstance(doc, dict):
        raise _fail(error, str(path), '<root>', f'expected a mapping, got {_kind(doc)}')
    return doc


# --- one-line errors ------------------------------------------------------------------------

def key_path(loc: Sequence[int | str]) -> str:
    """``('attacks', 0, 'start_tick')`` -> ``attacks[0].start_tick``; ``()`` -> ``<root>``."""
    out = ''
    for part in loc:
        if isinstance(part, int):
            out += f'[{part}]'
        else:
            out += f'.{part}' if out else str(part)
    return out or '<root>'


def _kind(value: Any) -> str:
    if isinstance(value, Mapping):
        return 'a mapping'
    if isinstance(value, (list, tuple)):
        return 'a list'
    if value is None:
        return 'null'
    return repr(value) if len(repr(value)) <= 60 else repr(value)[:57] + '...'


def _unwrap(annotation: Any) -> list[Any]:
    """The candidate types behind Annotated/Optional/Union."""
    origin = get_origin(annotation)
    if origin is Annotated:
        return _unwrap(get_args(annotation)[0])
    if origin is Union or str(origin) == "<class 'types.UnionType'>":
        return [t for arg in get_args(annotation) for t in _unwrap(arg)]
    return [annotation]


def _model_at(model: type[BaseModel], loc: Sequence[int | str]) -> type[BaseModel] | None:
    """The model class that a location points into, when it can be followed."""
    candidates: list[Any] = [model]
    for part in loc:
        following: list[Any] = []
        for cand in candidates:
            if isinstance(cand, type) and issubclass(cand, BaseModel):
                if part == cand.__name__:
                    following.append(cand)
                elif isinstance(part, str) and part in cand.model_fields:
                    following.extend(_unwrap(cand.model_fields[part].annotation))
            else:
                origin = get_origin(cand)
                args = get_args(cand)
                if origin in (tuple, list) and isinstance(part, int) and args:
                    following.extend(_unwrap(args[0]))
                elif origin is dict and len(args) == 2:
                    following.extend(_unwrap(args[1]))
        candidates = following
    models = [c for c in candidates if isinstance(c, type) and issubclass(c, BaseModel)]
    return models[0] if len(models) == 1 else None


_EXPECTED = {
    'int_type': 'expected an integer', 'int_parsing': 'expected an integer',
    'int_from_float': 'expected an integer', 'float_type': 'expected a number',
    'float_parsing': 'expected a number', 'string_type': 'expected a string',
    'bool_type': 'expected true or false', 'bool_parsing': 'expected true or false',
    'dict_type': 'expected a mapping', 'model_type': 'expected a mapping',
    'model_attributes_type': 'expected a mapping', 'list_type': 'expected a list',
    'tuple_type': 'expected a list', 'finite_number': 'must be finite',
}
_BOUNDS = {'greater_than': ('gt', '>'), 'greater_than_equal': ('ge', '>='),
           'less_than': ('lt', '<'), 'less_than_equal': ('le', '<=')}


def _reason(item: Mapping[str, Any], model: type[BaseModel] | None) -> tuple[str, str]:
    """(extra key suffix, reason) of one pydantic error item."""
    kind = item['type']
    ctx = item.get('ctx') or {}
    value = item.get('input')
    if kind == 'missing':
        return '', 'missing (required)'
    if kind == 'extra_forbidden':
        owner = _model_at(model, item['loc'][:-1]) if model is not None else None
        if owner is not None:
            allowed = ', '.join(f.alias or name for name, f in owner.model_fields.items())
            return '', f'unknown key (allowed: {allowed})'
        return '', 'unknown key'
    if kind in ('value_error', 'assertion_error'):
        error = ctx.get('error')
        if isinstance(error, KeyedValueError):
            return error.key, error.reason
        return '', str(error) if error is not None else item['msg']
    if kind in _EXPECTED:
        return '', f'{_EXPECTED[kind]}, got {_kind(value)}'
    if kind in _BOUNDS:
        name, sign = _BOUNDS[kind]
        return '', f'must be {sign} {ctx.get(name)}, got {_kind(value)}'
    if kind == 'literal_error':
        return '', f'expected one of {ctx.get("expected")}, got {_kind(value)}'
    message = str(item['msg'])
    message = message[0].lower() + message[1:] if message else kind
    return '', f'{message}, got {_kind(value)}'


def error_lines(err: ValidationError, source: str, model: type[BaseModel] | None = None,
                prefix: Sequence[int | str] = ()) -> list[str]:
    """Every problem of a ValidationError as ``<file>: <key.path>: <reason>`` lines.

    ``prefix`` is the location of the validated document inside its file (``('attacks', 0)``
    when one list entry was validated on its own).
    """
    lines = []
    for item in err.errors(include_url=False):
        extra, reason = _reason(item, model)
        loc = tuple(prefix) + tuple(item['loc']) + tuple(int(p) if p.isdigit() else p
                                                         for p in extra.split('.') if p)
        lines.append(f'{source}: {key_path(loc)}: {reason}')
    return lines


M = TypeVar('M', bound=BaseModel)


def validate_config(model: type[M], doc: Any, source: Path | str, *,
                    error: ErrorType = ConfigFileError,
                    context: Mapping[str, Any] | None = None,
                    prefix: Sequence[int | str] = ()) -> M:
    """``model`` validated from a parsed document; raises ``error`` with a one-line message.

    The message is the first problem; further ones are counted, not listed. ``prefix``: see
    :func:`error_lines`.
    """
    try:
        return model.model_validate(doc, context=dict(context) if context else None)
    except ValidationError as err:
        lines = error_lines(err, str(source), model, prefix)
        more = f' (and {len(lines) - 1} more problems)' if len(lines) > 1 else ''
        raise error(lines[0] + more) from err


def load_config(model: type[M], path: Path | str, *, max_bytes: int = MAX_CONFIG_BYTES,
                error: ErrorType = ConfigFileError,
                context: Mapping[str, Any] | None = None) -> M:
    """Read, parse and validate a configuration file in one call."""
    doc = load_mapping(path, max_bytes=max_bytes, error=error)
    return validate_config(model, doc, path, error=error, context=context)
