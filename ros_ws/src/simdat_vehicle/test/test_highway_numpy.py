"""highway_numpy.clip is np.clip, bit for bit and type for type, and install() rebinds only
highway-env's two vehicle modules."""

from __future__ import annotations

import itertools
import struct

import numpy as np
import pytest

from simdat_vehicle.scenario import highway_numpy

NAN = float('nan')
EDGES = [-0.0, 0.0, NAN, -NAN, float('inf'), -float('inf'), 1.5, -1.5, 0.3, 5e-324, -5e-324,
         1.0, -1.0, 2.0, 1e308, -2.2250738585072014e-308, 0.1 + 0.2]


def _bits(x: object) -> bytes:
    return struct.pack('<d', float(x))  # type: ignore[arg-type]


def _variants(x: float) -> list[object]:
    out: list[object] = [x, np.float64(x)]
    if x == x and abs(x) != float('inf') and x == int(x):
        out.append(int(x))
    return out


def test_clip_equals_numpy_on_edge_values() -> None:
    """Every (value, low, high) of the edge values, as float, float64 and (bounds) int: the
    same bits (signed zeros, NaN, infinities, denormals, low > high) and the same type."""
    checked = 0
    for a, low, high in itertools.product(EDGES, repeat=3):
        for va in (a, np.float64(a)):
            for vl, vh in itertools.product(_variants(low), _variants(high)):
                want, got = np.clip(va, vl, vh), highway_numpy.clip(va, vl, vh)
                assert type(got) is type(want), (va, vl, vh)
                assert _bits(got) == _bits(want), (va, vl, vh, want, got)
                checked += 1
    assert checked > 10_000


def test_clip_equals_numpy_on_random_values() -> None:
    rng = np.random.default_rng(5)
    values = rng.normal(0.0, 3.0, (20_000, 3)) * rng.choice([1e-300, 1.0, 1e300], (20_000, 3))
    for a, low, high in values.tolist():
        assert _bits(highway_numpy.clip(a, low, high)) == _bits(np.clip(a, low, high))


@pytest.mark.parametrize('args', [
    (np.array([0.5, -3.0, 9.0]), -1.0, 1.0),   # arrays
    (3, 0, 2),                                 # an int value keeps numpy's int result
    (np.float32(2.5), 0.0, 1.0),               # another float type
    (0.5, NAN, 1.0),                           # NaN bound: numpy propagates it
])
def test_everything_else_is_numpy_clip(args: tuple[object, ...]) -> None:
    want, got = np.clip(*args), highway_numpy.clip(*args)
    assert type(got) is type(want)
    np.testing.assert_array_equal(np.asarray(got), np.asarray(want))


def test_install_rebinds_highway_env_vehicle_modules_only() -> None:
    import highway_env.road.lane as lane
    import highway_env.vehicle.behavior as behavior
    import highway_env.vehicle.controller as controller

    highway_numpy.install()
    for module in (behavior, controller):
        assert module.np.clip is highway_numpy.clip
        assert module.np.power is np.power and module.np.ndarray is np.ndarray
    assert lane.np is np and np.clip is not highway_numpy.clip
