"""numpy as highway-env's vehicle models see it: ``np.clip`` with a fast path for one float.

highway-env's IDM and steering controller (``highway_env.vehicle.behavior`` and
``.controller``) clip Python floats and numpy float64 scalars with ``np.clip`` about six times
per vehicle and step: 64 calls per tick at the demo's 10 vehicles, each ~1.5 us of numpy's
array-function dispatch for one comparison pair (a fifth of the backend's step, bench/models.py
--highway-only). ``install()`` gives those two modules, as their ``np``, a copy of the numpy
module namespace whose ``clip`` answers a float or float64 clipped by int, float or float64
bounds that are not NaN with ``np.float64(min(max(a, a_min), a_max))``: the value numpy's clip
loop gives (ties keep ``a``, so a signed zero stays; NaN ``a`` stays NaN) and the type
np.clip returns (float64). Everything else (arrays, ints, NaN bounds, ``out=``, other keyword
arguments) goes to numpy's clip. ``test_highway_numpy`` compares both bit for bit on edge
values; the golden hashes pin the demo's recording, which runs through it.

Only those two modules' name ``np`` is rebound, in this process, and only once the scenario
backend imports highway-env (``highway_road``); numpy itself is not changed.
"""

from __future__ import annotations

import types
from typing import Any

import numpy as np

PATCHED_MODULES = ('highway_env.vehicle.behavior', 'highway_env.vehicle.controller')
_NUMPY_CLIP = np.clip
_FLOAT64 = np.float64
_VALUES = frozenset({float, np.float64})
_BOUNDS = frozenset({float, np.float64, int})


def clip(a: Any, *args: Any, **kwargs: Any) -> Any:
    """``np.clip(a, a_min, a_max)``; one float between two bounds without numpy's dispatch."""
    if len(args) == 2 and not kwargs and type(a) in _VALUES:
        low, high = args
        if type(low) in _BOUNDS and type(high) in _BOUNDS:
            low, high = float(low), float(high)   # numpy compares as float64 too
            if low == low and high == high:       # a NaN bound propagates in numpy: left to it
                return _FLOAT64(min(max(a, low), high))
    return _NUMPY_CLIP(a, *args, **kwargs)


def _namespace() -> types.ModuleType:
    """A module with numpy's names, ``clip`` replaced; names numpy loads lazily delegate."""
    module = types.ModuleType('numpy', np.__doc__)
    module.__dict__.update(np.__dict__)
    module.__dict__['clip'] = clip
    module.__dict__['__getattr__'] = lambda name: getattr(np, name)
    return module


_SHIM = _namespace()


def install() -> None:
    """Rebind ``np`` in highway-env's vehicle behaviour and controller modules (idempotent)."""
    import importlib

    for name in PATCHED_MODULES:
        module = importlib.import_module(name)
        if getattr(module, 'np', None) is np:
            module.np = _SHIM  # type: ignore[attr-defined]
