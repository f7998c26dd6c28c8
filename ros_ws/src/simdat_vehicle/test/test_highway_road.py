"""FastRoad against highway-env's own Road: the same neighbours, collisions and trajectories."""

from __future__ import annotations

import pytest

pytest.importorskip('highway_env')

from highway_env.road.road import Road  # noqa: E402

from simdat_vehicle.scenario import backend as scenario_backend  # noqa: E402
from simdat_vehicle.scenario import highway_road  # noqa: E402
from simdat_vehicle.scenario.config import load_scenario  # noqa: E402


def _pair(vehicles: int, density: float, seed: int, monkeypatch: pytest.MonkeyPatch) -> tuple[
        scenario_backend.ScenarioBackend, scenario_backend.ScenarioBackend]:
    scenario = load_scenario()
    scenario = scenario.replace(environment=scenario.environment.replace(
        vehicles_count=vehicles, vehicles_density=density))
    fast = scenario_backend.ScenarioBackend(scenario, seed)
    with monkeypatch.context() as patch:
        patch.setattr(highway_road, 'FastRoad', Road)
        reference = scenario_backend.ScenarioBackend(scenario, seed)
    assert type(fast.road) is highway_road.FastRoad and type(reference.road) is Road
    return fast, reference


@pytest.mark.parametrize(('vehicles', 'density', 'seed'), [(8, 1.0, 42), (30, 4.0, 3)])
def test_fast_road_drives_exactly_as_highway_env(vehicles: int, density: float, seed: int,
                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    fast, reference = _pair(vehicles, density, seed, monkeypatch)
    for tick in range(150):
        brake = 4.0 if 60 <= tick < 120 else 0.0
        assert fast.step(tick, brake) == reference.step(tick, brake), tick
    if density > 1.0:   # dense traffic: the exact collision test had something to do
        assert any(v.crashed for v in reference.road.vehicles)
    assert [v.crashed for v in fast.road.vehicles] == [
        v.crashed for v in reference.road.vehicles]


def test_neighbour_vehicles_on_every_lane_match(monkeypatch: pytest.MonkeyPatch) -> None:
    fast, reference = _pair(20, 3.0, 7, monkeypatch)
    network = reference.road.network
    lanes = [index for _, to in network.graph.items() for lanes in to.values()
             for index in range(len(lanes))]
    for tick in range(60):
        fast.step(tick, 0.0)
        reference.step(tick, 0.0)
        position = {id(v): i for i, v in enumerate(reference.road.vehicles)}
        for mine, theirs in zip(fast.road.vehicles, reference.road.vehicles, strict=True):
            for lane_id in lanes:
                index = ('0', '1', lane_id)
                got = fast.road.neighbour_vehicles(mine, index)
                want = reference.road.neighbour_vehicles(theirs, index)
                as_index = [None if v is None else fast.road.vehicles.index(v) for v in got]
                assert as_index == [None if v is None else position[id(v)] for v in want]
