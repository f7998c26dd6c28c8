"""The schema base: safe YAML loading, strict models, one-line error messages."""

from __future__ import annotations

from pathlib import Path

import pytest
from pydantic import Field, model_validator

from simdat_vehicle.errors import ConfigFileError, ScenarioError
from simdat_vehicle.schema import (
    MAX_YAML_DEPTH,
    ConfigModel,
    FloatOrInf,
    Items,
    KeyedValueError,
    load_config,
    load_mapping,
    load_yaml,
    parse_yaml,
    validate_config,
)


class Point(ConfigModel):
    t_s: float = Field(ge=0.0)
    speed_mps: float = 0.0


class Section(ConfigModel):
    window_s: float = Field(0.1, gt=0.0)
    lanes: int = 3
    ego_lane: int = 1

    @model_validator(mode='after')
    def _lane_inside(self) -> Section:
        if self.ego_lane >= self.lanes:
            raise KeyedValueError('ego_lane', f'must be < lanes ({self.lanes})')
        return self


class Root(ConfigModel):
    name: str
    start_tick: int = 0
    rpm: float = 0.0
    fog_m: FloatOrInf = float('inf')
    flag: bool = False
    section: Section = Section()
    points: Items[Point] = ()


def _write(tmp_path: Path, name: str, data: bytes) -> Path:
    path = tmp_path / name
    path.write_bytes(data)
    return path


def _message(tmp_path: Path, text: str) -> str:
    path = _write(tmp_path, 'c.yaml', text.encode())
    with pytest.raises(ConfigFileError) as info:
        load_config(Root, path)
    message = str(info.value)
    assert '\n' not in message
    return message.split(': ', 1)[1]


def test_valid_document_is_typed(tmp_path: Path) -> None:
    path = _write(tmp_path, 'ok.yaml', b'name: x\nstart_tick: 10\nrpm: 3\nfog_m: .inf\n'
                  b'points: [{t_s: 0, speed_mps: 2.5}]\nsection: {window_s: 0.2}\n')
    root = load_config(Root, path)
    assert root.rpm == 3.0 and isinstance(root.rpm, float)
    assert root.points == (Point(t_s=0.0, speed_mps=2.5),)
    assert root.section.window_s == 0.2 and root.fog_m == float('inf')


@pytest.mark.parametrize(('text', 'expected'), [
    ('name: x\nstart_tick: 10.7\n', 'start_tick: expected an integer, got 10.7'),
    ('name: x\nstart_tick: 10.0\n', 'start_tick: expected an integer, got 10.0'),
    ('name: x\nstart_tick: true\n', 'start_tick: expected an integer, got True'),
    ('name: x\nrpm: .nan\n', 'rpm: must be finite, got nan'),
    ('name: x\nrpm: .inf\n', 'rpm: must be finite, got inf'),
    ('name: x\nfog_m: .nan\n', 'fog_m: must not be NaN'),
    ('name: x\nrpm: "1.5"\n', "rpm: expected a number, got '1.5'"),
    ('name: x\nsection: {window_s: "abc"}\n', "section.window_s: expected a number, got 'abc'"),
    ('name: x\nsection: {window_s: 0}\n', 'section.window_s: must be > 0.0, got 0'),
    ('name: x\nsection: {brust: 1}\n',
     'section.brust: unknown key (allowed: window_s, lanes, ego_lane)'),
    ('name: x\nsection: {lanes: 2, ego_lane: 2}\n', 'section.ego_lane: must be < lanes (2)'),
    ('name: x\nsection: [1]\n', 'section: expected a mapping, got a list'),
    ('name: x\npoints: [{speed_mps: 1}]\n', 'points[0].t_s: missing (required)'),
    ('name: x\npoints: [{t_s: 0, x: 1}]\n',
     'points[0].x: unknown key (allowed: t_s, speed_mps)'),
    ('name: 5\n', 'name: expected a string, got 5'),
    ('flag: 1\nname: x\n', 'flag: expected true or false, got 1'),
    ('start_tick: 1\n', 'name: missing (required)'),
])
def test_bad_values_are_one_line_with_key_path(tmp_path: Path, text: str,
                                               expected: str) -> None:
    assert _message(tmp_path, text) == expected


def test_several_problems_are_counted(tmp_path: Path) -> None:
    assert _message(tmp_path, 'name: x\nrpm: .nan\nstart_tick: 1.5\nzz: 1\n').endswith(
        '(and 2 more problems)')


def test_caller_error_class_and_source(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match=r'^here\.yaml: start_tick: '):
        validate_config(Root, {'name': 'x', 'start_tick': 1.5}, 'here.yaml', error=ScenarioError)


@pytest.mark.parametrize(('data', 'expected'), [
    ('name: x\n'.encode('utf-16'), '<file>: UTF-16/32 text; save the file as UTF-8'),
    ('name: x\n'.encode('utf-16-le'), '<file>: binary data (NUL byte at offset 1)'),
    (b'\x89PNG\r\n\x1a\n\x00\x00', '<file>: binary data (NUL byte at offset 8)'),
    (b'name: caf\xe9\n', '<file>: not UTF-8 text (byte 0xe9 at offset 9)'),
    (b'name: x\n\x1b[31m\n', '<file>: binary data (control character 0x1b on line 2)'),
    (b'name: [x\n', '<yaml>: line 2 column 1:'),
    (b'name: x\nname: y\n', "<yaml>: line 2 column 1: duplicate key 'name'"),
    (b'', '<root>: empty file, expected a mapping'),
    (b'- 1\n', '<root>: expected a mapping, got a list'),
])
def test_unsafe_files_are_refused(tmp_path: Path, data: bytes, expected: str) -> None:
    path = _write(tmp_path, 'f.yaml', data)
    with pytest.raises(ConfigFileError) as info:
        load_mapping(path)
    assert str(info.value).startswith(f'{path}: {expected}')
    assert '\n' not in str(info.value)


def test_utf8_bom_is_accepted(tmp_path: Path) -> None:
    assert load_mapping(_write(tmp_path, 'b.yaml', b'\xef\xbb\xbfname: x\n')) == {'name': 'x'}


def test_missing_file_and_size_limit(tmp_path: Path) -> None:
    with pytest.raises(ConfigFileError, match=r'nope\.yaml: <file>: No such file'):
        load_yaml(tmp_path / 'nope.yaml')
    big = _write(tmp_path, 'big.yaml', b'# x\n' * 300)
    with pytest.raises(ConfigFileError, match=r'<file>: larger than the limit of 1000 bytes'):
        load_yaml(big, max_bytes=1000)
    assert load_yaml(big, max_bytes=1200) is None


def test_alias_bomb_is_refused_fast() -> None:
    bomb = 'a: &a ["x","x","x","x","x","x","x","x","x"]\n' + ''.join(
        f'{chr(98 + i)}: &{chr(98 + i)} [*{chr(97 + i)},*{chr(97 + i)},*{chr(97 + i)},'
        f'*{chr(97 + i)},*{chr(97 + i)},*{chr(97 + i)},*{chr(97 + i)},*{chr(97 + i)},'
        f'*{chr(97 + i)}]\n' for i in range(8))
    with pytest.raises(ConfigFileError, match=r'<yaml>: line 2 column \d+: aliases'):
        parse_yaml(bomb, 'bomb.yaml')


def test_anchor_without_alias_is_accepted() -> None:
    assert parse_yaml('a: &x 1\n') == {'a': 1}


def test_nesting_is_bounded() -> None:
    ok = '[' * MAX_YAML_DEPTH + ']' * MAX_YAML_DEPTH
    assert parse_yaml(ok) is not None
    deep = '[' * (MAX_YAML_DEPTH + 1) + ']' * (MAX_YAML_DEPTH + 1)
    with pytest.raises(ConfigFileError, match='nested deeper than'):
        parse_yaml(deep)
    with pytest.raises(ConfigFileError, match='nested deeper than'):
        parse_yaml('[' * 100_000)


def test_json_schema_is_exported() -> None:
    schema = Root.model_json_schema()
    assert schema['additionalProperties'] is False
    assert schema['required'] == ['name']


def test_exponent_floats_are_numbers_as_in_yaml_1_2() -> None:
    doc = parse_yaml('a: 1e6\nb: 1.5e7\nc: -2E-3\nd: 10\ne: 0x10\nf: 1.0\ng: "1e6"\nh: 1e\n')
    assert doc == {'a': 1e6, 'b': 1.5e7, 'c': -2e-3, 'd': 10, 'e': 16, 'f': 1.0, 'g': '1e6',
                   'h': '1e'}
    assert isinstance(doc['a'], float) and isinstance(doc['d'], int)


def test_loaded_documents_are_parsed_once_and_never_shared(tmp_path: Path) -> None:
    """load_yaml parses a text once per process; every caller gets its own copy, and an
    edited file is read and parsed anew."""
    path = tmp_path / 'c.yaml'
    path.write_text('a: {b: [1, 2]}\n')
    first = load_yaml(path)
    first['a']['b'].append(3)
    second = load_yaml(path)
    assert second == {'a': {'b': [1, 2]}} and second is not first
    path.write_text('a: {b: [4]}\n')
    assert load_yaml(path) == {'a': {'b': [4]}}
    path.write_text('a: [\n')
    with pytest.raises(ConfigFileError, match='c.yaml: <yaml>'):
        load_yaml(path)


@pytest.mark.parametrize('char', [c for c in range(32) if chr(c) not in '\t\n\r\x00'] + [0x7F])
def test_every_control_character_is_refused_at_its_line(tmp_path: Path, char: int) -> None:
    path = tmp_path / 'c.yaml'
    path.write_bytes(b'a: 1\n\tb: 2\r\n' + bytes([char]) + b'\x01\n')
    with pytest.raises(ConfigFileError, match=f'control character 0x{char:02x} on line 3'):
        load_yaml(path)
