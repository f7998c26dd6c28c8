"""The compiled CDR plan gives rosbags' ``serialize_cdr`` bytes, on every simdat_msgs type.

Two layers: every .msg type through a dataclass generated from its own field list, with
hypothesis values (NaN/inf floats, empty and odd-length strings, empty sequences, extreme
integers); and the real vehicle dataclasses (WorldState, CanFrame, the ECU states) on chosen
edge cases. The IDS, attacker and bus states are checked in simdat_supervisor's tests
(test_cdr_plan_states.py), where their dataclasses may be imported.
"""

from __future__ import annotations

import dataclasses
import math
from functools import cache
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from simdat_vehicle.can.frame import CanFrame
from simdat_vehicle.ecu_states import BrakeState, PowertrainState, RadarTarget, SensorState
from simdat_vehicle.protocol.cdr_codec import STANDARD_TYPES, MessageCatalog, _simdat_msgs_dir
from simdat_vehicle.protocol.cdr_plan import Field
from simdat_vehicle.protocol.world import Actor, WorldState

INT_RANGES = {'int8': (-2**7, 2**7 - 1), 'uint8': (0, 2**8 - 1), 'byte': (0, 255),
              'char': (0, 255), 'int16': (-2**15, 2**15 - 1), 'uint16': (0, 2**16 - 1),
              'int32': (-2**31, 2**31 - 1), 'uint32': (0, 2**32 - 1),
              'int64': (-2**63, 2**63 - 1), 'uint64': (0, 2**64 - 1)}
MSG_TYPES = sorted(f'simdat_msgs/msg/{p.stem}' for p in _simdat_msgs_dir().glob('*.msg'))
# a stamp fits the int32 seconds of builtin_interfaces/Time
STAMPS = st.integers(0, (2**31 - 1) * 1_000_000_000 + 999_999_999)


@cache
def catalog() -> MessageCatalog:
    return MessageCatalog()


@cache
def generated(type_name: str) -> type:
    """A frozen dataclass with exactly the fields of type_name (no header: it is the stamp)."""
    fields: list[tuple[str, Any]] = []
    for name, kind, detail in catalog().fields(type_name):
        if kind == 'primitive':
            fields.append((name, float if detail.startswith('float') else
                           bool if detail == 'bool' else int))
        elif kind == 'string':
            fields.append((name, str))
        elif kind == 'bytes':
            fields.append((name, bytes))
        elif kind == 'nested':
            fields.append((name, generated(detail)))
        elif kind == 'sequence':
            fields.append((name, tuple[generated(detail), ...]))  # type: ignore[misc]
    return dataclasses.make_dataclass(type_name.rsplit('/', 1)[-1], fields, frozen=True)


def _value(field: Field) -> st.SearchStrategy[Any]:
    name, kind, detail = field
    if kind == 'primitive':
        if detail == 'float64':
            return st.floats(allow_nan=True, allow_infinity=True)
        if detail == 'float32':
            return st.floats(width=32, allow_nan=True, allow_infinity=True)
        if detail == 'bool':
            return st.booleans()
        return st.integers(*INT_RANGES[detail])
    if kind == 'string':
        return st.text(max_size=13)
    if kind == 'bytes':
        return st.binary(max_size=8)
    if kind == 'nested':
        return instances(detail)
    return st.lists(instances(detail), max_size=4).map(tuple)


def instances(type_name: str) -> st.SearchStrategy[Any]:
    """Instances of generated(type_name) with hypothesis values."""
    fields = [f for f in catalog().fields(type_name) if f.kind != 'header']
    return st.builds(generated(type_name), **{f.name: _value(f) for f in fields})


def same_bytes(obj: Any, type_name: str, stamp_ns: int = 0) -> None:
    fast = catalog().serialize(obj, type_name, stamp_ns)
    reference = catalog().serialize_rosbags(obj, type_name, stamp_ns)
    assert fast == reference, (type_name, obj, fast.hex(), reference.hex())


def test_the_small_typestore_is_the_jazzy_store_on_every_recorded_type() -> None:
    """The catalog's own typestore (ours + STANDARD_TYPES) gives the whole Jazzy store's field
    definitions, schema text and RIHS01 hash for every simdat_msgs type and /clock's type."""
    full = get_typestore(Stores.ROS2_JAZZY)
    for path in sorted(_simdat_msgs_dir().glob('*.msg')):
        full.register(get_types_from_msg(path.read_text(), f'simdat_msgs/msg/{path.stem}'))
    small = MessageCatalog()
    for name in STANDARD_TYPES:
        assert small._store.fielddefs[name] == full.fielddefs[name], name
    for name in [*MSG_TYPES, 'rosgraph_msgs/msg/Clock']:
        assert small.msgdef(name) == full.generate_msgdef(name, ros_version=2)[0], name
        assert small.type_hash(name) == full.hash_rihs01(name), name
    assert not small._complete   # none of that needed the whole store


def test_another_standard_type_brings_in_the_whole_jazzy_store() -> None:
    """A type beyond the small store (a bag of someone else's) is still known, and ours stay."""
    small = MessageCatalog()
    twist = 'geometry_msgs/msg/Twist'
    assert 'Vector3 linear' in small.msgdef(twist)
    assert small._complete
    assert small.type_hash('simdat_msgs/msg/CanFrame') == \
        MessageCatalog().type_hash('simdat_msgs/msg/CanFrame')


def test_every_message_type_is_covered() -> None:
    recorded = {'WorldState', 'CanFrame', 'PowertrainState', 'BrakeState', 'SensorState',
                'IdsState', 'AttackState', 'BusState'}
    assert {f'simdat_msgs/msg/{name}' for name in recorded} <= set(MSG_TYPES)


@pytest.mark.parametrize('type_name', MSG_TYPES)
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data(), stamp_ns=STAMPS)
def test_generated_instances_of_every_type(type_name: str, data: st.DataObject,
                                           stamp_ns: int) -> None:
    same_bytes(data.draw(instances(type_name)), type_name, stamp_ns)


@given(time_ns=STAMPS)
def test_clock(time_ns: int) -> None:
    assert catalog().serialize_clock(time_ns) == catalog().serialize_clock_rosbags(time_ns)


ACTORS = (Actor(0, 12.5, -0.0, 30.0), Actor(7, math.nan, math.inf, -math.inf, 1e-300, 4.4, -3))


@pytest.mark.parametrize('world', [
    WorldState(0), WorldState(2**64 - 1, actors=ACTORS),
    WorldState(3, 1.0, 2.0, -3.0, 0.01, True, 40.0, -2.5, 1.5, 200.0, ACTORS[:1]),
])
def test_world_state(world: WorldState) -> None:
    same_bytes(world, 'simdat_msgs/msg/WorldState', world.tick % 10**6 * 20_000_000)


@pytest.mark.parametrize('frame', [
    CanFrame(0x123, b''), CanFrame(0x7FF, b'\x01', sender='a'),
    CanFrame(0x1FFFFFFF, bytes(range(8)), True, 'powertrain_ecu', 5, -7, 2**63 - 1),
    CanFrame(0x10, b'\xff\x00\xff', sender='attacker ✓', tick=9, bus_time_ns=-1),
])
def test_can_frame(frame: CanFrame) -> None:
    same_bytes(frame, 'simdat_msgs/msg/CanFrame')


@pytest.mark.parametrize(('state', 'type_name'), [
    (PowertrainState(1, 200.0, math.nan, 3.0, 0.5, -math.inf, 0.0, 3, 4, True, False),
     'simdat_msgs/msg/PowertrainState'),
    (BrakeState(2, 0.0, 1e6, math.inf, -0.0, 2**32 - 1), 'simdat_msgs/msg/BrakeState'),
    (SensorState(3), 'simdat_msgs/msg/SensorState'),
    (SensorState(4, (RadarTarget(10.0, -1.0, 0.1, 20.0), RadarTarget(math.nan, 0, 0, 0)),
                 150.0, -80.0, 12345, 90.0, math.inf, 4.0), 'simdat_msgs/msg/SensorState'),
])
def test_ecu_states(state: Any, type_name: str) -> None:
    same_bytes(state, type_name, 123_456_789_012)
