"""Finding and building plug-in detectors: built-in names, entry points, ``module:Class``.

A name resolves, in this order, to a built-in detector (:data:`BUILTIN`), to an entry point
of group :data:`ENTRY_POINT_GROUP` (``simdat.ids``, as a third-party package declares it,
e.g. ``[project.entry-points."simdat.ids"] my_ids = "mypkg.detector:MyIds"``), or, if it
contains a colon, to ``module:Class`` imported from ``sys.path``.
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping, Sequence
from importlib import metadata
from pathlib import Path
from typing import Any

from simdat_ids.detection.frames import FrameBatch
from simdat_ids.errors import IdsError
from simdat_ids.plugins.interface import IdsDetector

ENTRY_POINT_GROUP = 'simdat.ids'
BUILTIN = {
    'rules': 'simdat_ids.plugins.rules_detector:RulesDetector',
    'interval': 'simdat_ids.baselines.interval:IntervalDetector',
    'entropy': 'simdat_ids.baselines.entropy:EntropyDetector',
}
"""The project's own detectors: the built-in rules and the two published baselines."""


class PluginError(IdsError):
    """A detector that cannot be found, imported, built or does not keep the contract."""


def _import(target: str, where: str) -> Any:
    module_name, _, attr = target.partition(':')
    if not module_name or not attr:
        raise PluginError(f'{where}: {target!r}: expected module:Class')
    try:
        module = importlib.import_module(module_name)
    except ImportError as err:
        raise PluginError(f'{where}: {target!r}: cannot import {module_name}: {err}') from err
    obj: Any = module
    for part in attr.split('.'):
        try:
            obj = getattr(obj, part)
        except AttributeError as err:
            raise PluginError(f'{where}: {target!r}: {module_name} has no {attr}') from err
    return obj


def detector_class(spec: str, where: str = 'detector') -> type:
    """The class a detector name or ``module:Class`` names (PluginError naming ``where``)."""
    if spec in BUILTIN:
        target: Any = _import(BUILTIN[spec], where)
    elif ':' in spec:
        target = _import(spec, where)
    else:
        found = sorted(metadata.entry_points(group=ENTRY_POINT_GROUP, name=spec),
                       key=lambda ep: ep.value)
        if not found:
            known = sorted(set(BUILTIN) | {ep.name for ep in
                                           metadata.entry_points(group=ENTRY_POINT_GROUP)})
            raise PluginError(f'{where}: {spec!r}: no such detector (known: '
                              f'{", ".join(known)}; or give module:Class)')
        if len({ep.value for ep in found}) > 1:
            raise PluginError(f'{where}: {spec!r}: several {ENTRY_POINT_GROUP} entry points '
                              f'({", ".join(ep.value for ep in found)}); give module:Class')
        try:
            target = found[0].load()
        except Exception as err:  # noqa: BLE001 - a third party's import error, named
            raise PluginError(f'{where}: {spec!r}: entry point {found[0].value}: '
                              f'{type(err).__name__}: {err}') from err
    if not isinstance(target, type):
        raise PluginError(f'{where}: {spec!r} is not a class')
    missing = [m for m in ('fit', 'reset', 'feed') if not callable(getattr(target, m, None))]
    if missing:
        raise PluginError(f'{where}: {spec!r}: {target.__name__} has no '
                          f'{", ".join(missing)} method (see simdat_ids.plugins.interface)')
    return target


def build_detector(spec: str, params: Mapping[str, Any] | None = None,
                   where: str = 'detector') -> IdsDetector:
    """An instance of the named detector built with ``params`` as keyword arguments."""
    cls = detector_class(spec, where)
    try:
        detector: IdsDetector = cls(**dict(params or {}))
    except (TypeError, ValueError) as err:
        raise PluginError(f'{where}: {spec!r}: bad params: {err}') from err
    return detector


def training_frames(path: Path, where: str) -> FrameBatch:
    """Frames of a benign recording: a run folder (its bus frames) or a CAN log."""
    if path.is_dir():
        from simdat_ids.evaluation.sim_run import read_run

        return read_run(path).frames
    from simdat_ids.evaluation.log_reader import read_log

    if not path.exists():
        raise PluginError(f'{where}: {path}: no such run folder or CAN log')
    return read_log(path)[0]


def fed_ticks(frames: FrameBatch, tick_period_ns: int) -> Sequence[tuple[int, FrameBatch]]:
    """A recording cut as the lockstep IDS sees it: (tick, frames delivered in it), every tick
    from the first frame's to the last's (empty ticks included), bus times [ns]."""
    import numpy as np

    if len(frames) == 0:
        return []
    ticks = frames.time_ns // tick_period_ns
    first, last = int(ticks[0]), int(ticks[-1])
    bounds = np.searchsorted(ticks, np.arange(first, last + 2))
    return [(first + k, frames.take(slice(int(bounds[k]), int(bounds[k + 1]))))
            for k in range(last - first + 1)]
