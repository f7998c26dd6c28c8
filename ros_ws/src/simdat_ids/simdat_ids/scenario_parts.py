"""The IDS package's parts of a scenario, checked before a run starts.

The vehicle package validates a scenario but keeps ``attacks:`` and ``ids:`` raw (it must not
import this package); a run's preparation calls :func:`check_scenario_parts` so that a bad
attack entry, ``ids:`` key, profile, model file or plug-in detector fails in one line before
any process starts, not at tick 500 inside a node.
"""

from __future__ import annotations

from collections.abc import Iterable

from simdat_ids.attacks.attacker_client import vehicle_network
from simdat_ids.attacks.schema import attacks_cut_off, check_attacks
from simdat_ids.detection.ids_client import ids_config
from simdat_ids.detection.model import Model
from simdat_ids.detection.profile import load_profile
from simdat_ids.errors import IdsError, ScenarioConfigError
from simdat_ids.plugins.loading import detector_class
from simdat_vehicle.scenario.config import ScenarioConfig


def check_scenario_parts(scenario: ScenarioConfig, ticks: int, clients: Iterable[str],
                         bus_frames_per_tick: float | None = None) -> list[str]:
    """Validate ``attacks:`` (for a run of ``ticks`` ticks on a bus that carries at most
    ``bus_frames_per_tick`` frames per tick) and ``ids:``; load the IDS' profile and model when
    the IDS is one of ``clients``. Raises an IdsError subclass.

    Returns warnings: attack entries that a run shorter than its scenario cuts off.
    """
    entries = check_attacks(scenario.attacks, scenario.tick_count, scenario.source, ticks,
                            bus_frames_per_tick, vehicle_network(scenario))
    config = ids_config(scenario)
    clients = set(clients)
    for spec in config.detectors:  # the plug-ins of the run: importable, training data there
        if spec.name in clients:
            where = f'{scenario.source}: ids.detector {spec.name}'
            detector_class(spec.plugin, where)
            if spec.train_path is not None and not spec.train_path.exists():
                raise ScenarioConfigError(f'{where}: train: {spec.train_path}: no such run '
                                          'folder or CAN log')
    if 'ids' in clients:
        for key, load in (('profile', load_profile), ('model', Model.load)):
            path = getattr(config, f'{key}_path')
            try:
                load(path)
            except IdsError as err:
                raise ScenarioConfigError(f'{scenario.source}: ids.{key}: {err}') from err
    return attacks_cut_off(entries, ticks)
