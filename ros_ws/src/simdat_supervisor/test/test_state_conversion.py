"""The generated message converters give what the reflective ones give, on every client state.

``to_msg`` / ``from_msg`` (simdat_vehicle/ros/msg_conversion.py) run a function generated per
type pair; ``to_msg_reflective`` / ``to_dataclass_reflective`` walk the field plan as before.
Every client's state type (the ids, attacker, bus and ECU ones included, hence this package)
is built from hypothesis values for its own field types: NaN/inf floats, empty and odd-length
strings, empty and non-empty nested sequences.
"""

from __future__ import annotations

import dataclasses
import typing
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from simdat_supervisor.run.clients import client_specs
from simdat_vehicle.protocol.conversion import to_dataclass_reflective
from simdat_vehicle.ros.msg_conversion import (
    from_msg,
    message_class,
    to_msg,
    to_msg_reflective,
)

SPECS = client_specs(['attacker', 'brake', 'bus', 'ids', 'powertrain', 'sensor', 'ecu_1'])
SCALARS: dict[Any, st.SearchStrategy[Any]] = {
    float: st.floats(allow_nan=True, allow_infinity=True),
    int: st.integers(0, 255),   # fits every integer field; conversion does not range-check
    bool: st.booleans(),
    str: st.text(max_size=9),
    bytes: st.binary(max_size=8),
}


def instances(cls: type) -> st.SearchStrategy[Any]:
    """Instances of a state dataclass, every field drawn for its type hint."""
    hints = typing.get_type_hints(cls)
    fields: dict[str, st.SearchStrategy[Any]] = {}
    for field in dataclasses.fields(cls):
        hint = hints[field.name]
        if hint in SCALARS:
            fields[field.name] = SCALARS[hint]
        elif typing.get_origin(hint) is tuple:
            fields[field.name] = st.lists(instances(typing.get_args(hint)[0]),
                                          max_size=3).map(tuple)
        else:
            fields[field.name] = instances(hint)
    return st.builds(cls, **fields)


def _same(a: object, b: object) -> bool:
    """Field-wise equality with NaN equal to NaN (repr keeps every float exactly)."""
    return repr(a) == repr(b)


@pytest.mark.parametrize('spec', SPECS, ids=[s.name for s in SPECS])
def test_generated_converters_match_the_reflective_ones(spec: Any) -> None:
    msg_type = message_class(spec.state_type)

    @settings(max_examples=60, deadline=None)  # no timing in tests: a loaded machine is slow
    @given(state=instances(spec.state_class), stamp_ns=st.integers(0, 2 ** 62))
    def check(state: Any, stamp_ns: int) -> None:
        fast, slow = to_msg(state, msg_type, stamp_ns), to_msg_reflective(state, msg_type,
                                                                          stamp_ns)
        assert _same(fast, slow)
        back = from_msg(fast, spec.state_class)
        assert _same(back, to_dataclass_reflective(slow, spec.state_class))
        assert _same(back, state)

    check()
