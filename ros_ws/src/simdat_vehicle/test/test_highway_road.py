"""FastRoad against highway-env's own Road: the same neighbours, collisions and trajectories."""

from __future__ import annotations

import struct

import pytest

pytest.importorskip('highway_env')

import numpy as np  # noqa: E402
from highway_env.road.lane import SineLane, StraightLane  # noqa: E402
from highway_env.road.road import Road, RoadNetwork  # noqa: E402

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
        patch.setattr(highway_road, 'FastRoadNetwork', RoadNetwork)
        reference = scenario_backend.ScenarioBackend(scenario, seed)
    assert type(fast.road) is highway_road.FastRoad and type(reference.road) is Road
    assert type(fast.road.network) is highway_road.FastRoadNetwork
    assert type(reference.road.network) is RoadNetwork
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


@pytest.mark.parametrize('lanes', [1, 2, 3, 5])
def test_closest_lane_equals_highway_env(lanes: int) -> None:
    """FastRoadNetwork.get_closest_lane_index against RoadNetwork's on random positions and
    headings, on lane borders (equal distances: the first lane wins), before and after the
    road's ends, and with a lane it cannot plan (a SineLane: highway-env's own search)."""
    fast = RoadNetwork.straight_road_network(lanes, length=500.0,
                                             net=highway_road.FastRoadNetwork())
    reference = RoadNetwork.straight_road_network(lanes, length=500.0)
    rng = np.random.default_rng(lanes)
    width = StraightLane.DEFAULT_WIDTH
    points = [(x, y) for x in (-30.0, 0.0, 250.0, 500.0, 530.0)
              for y in np.arange(-1, lanes + 1) * width / 2]   # on centres and borders
    points += [tuple(p) for p in rng.uniform([-50, -2 * width], [550, (lanes + 1) * width],
                                             (400, 2))]
    headings = [0.0, -0.0, 0.3, -3.0, np.pi, 7.0, np.float64(0.01)]
    for x, y in points:
        for heading in headings:
            position = np.array([x, y], dtype=float)
            assert fast.get_closest_lane_index(position, heading) == \
                reference.get_closest_lane_index(position, heading), (x, y, heading)
        assert fast.get_closest_lane_index(position) == reference.get_closest_lane_index(
            position)
    assert fast._plan is not None and len(fast._plan) == lanes
    # a next road segment (other starts and lengths: the s terms decide), then a lane
    # FastRoadNetwork cannot plan
    for net in (fast, reference):
        net.add_lane('1', '2', StraightLane([500.0, 0.0], [900.0, 0.0]))
        net.add_lane('2', '3', StraightLane([900.0, width], [1200.0, width]))
    for x in (480.0, 499.0, 500.0, 510.0, 880.0, 900.0, 920.0, 1250.0, -10.0):
        for y in (-width, 0.0, width / 2, width, 2 * width):
            position = np.array([x, y], dtype=float)
            assert fast.get_closest_lane_index(position, 0.1) == \
                reference.get_closest_lane_index(position, 0.1), (x, y)
    assert fast._plan is not None and len(fast._plan) == lanes + 2
    sine = SineLane([0.0, 20.0], [500.0, 20.0], amplitude=2.0, pulsation=0.1, phase=0.0)
    fast.add_lane('3', '4', sine)
    reference.add_lane('3', '4', sine)
    for x, y in points[:60]:
        position = np.array([x, y], dtype=float)
        assert fast.get_closest_lane_index(position, 0.2) == \
            reference.get_closest_lane_index(position, 0.2)
    assert fast._plan is None


def _bits(pair: tuple[float, float]) -> tuple[bytes, bytes]:
    return struct.pack('<d', pair[0]), struct.pack('<d', pair[1])


def test_axis_lane_local_coordinates_are_straight_lane_bits() -> None:
    """AxisStraightLane.local_coordinates gives StraightLane's floats bit for bit (signed
    zeros included) along each axis direction, on edge and random positions; the network
    converts only axis-aligned float StraightLanes."""
    rng = np.random.default_rng(11)
    edges = [0.0, -0.0, 4.0, -4.0, 1e-310, -1e-310, 1e300, 0.1]
    ends = [((0.0, 0.0), (100.0, 0.0)), ((0.0, 4.0), (0.0, 50.0)), ((5.0, -0.0), (-95.0, 0.0)),
            ((0.0, 0.0), (0.0, -30.0)), ((-0.0, 8.0), (250.0, 8.0)), ((3.0, 3.0), (3.0, 3.5))]
    for start, end in ends:
        plain = StraightLane(start, end)
        network = highway_road.FastRoadNetwork()
        axis = StraightLane(start, end)
        network.add_lane('a', 'b', axis)
        assert type(axis) is highway_road.AxisStraightLane
        positions = [np.array([x, y]) for x in edges + list(start) for y in edges + list(start)]
        positions += list(rng.uniform(-300.0, 300.0, (2000, 2)))
        for position in positions:
            want = plain.local_coordinates(position)
            got = axis.local_coordinates(position)
            assert _bits(got) == _bits(want), (start, end, position, want, got)
            assert axis.local_coordinates(list(position)) == want
            assert type(got[0]) is float and type(got[1]) is float
    network = highway_road.FastRoadNetwork()
    diagonal = StraightLane([0.0, 0.0], [30.0, 40.0])
    integer = StraightLane(np.array([0, 0]), np.array([10, 0]))
    sine = SineLane([0.0, 0.0], [100.0, 0.0], amplitude=1.0, pulsation=0.1, phase=0.0)
    for k, lane in enumerate((diagonal, integer, sine)):
        network.add_lane(str(k), str(k + 1), lane)
    assert (type(diagonal), type(integer), type(sine)) == (StraightLane, StraightLane, SineLane)
