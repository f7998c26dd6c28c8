"""highway-env's Road with its two quadratic loops vectorised, same decisions bit for bit.

With n vehicles, ``Road.act`` asks ``neighbour_vehicles`` several times per vehicle, and each
call projects all n vehicles on a lane in Python (n^2 ``local_coordinates`` calls per tick);
``Road.step`` pre-checks all n^2/2 pairs for collisions one ``np.linalg.norm`` at a time. Both
dominate the backend from ~10 vehicles on (``bench/models.py``). ``FastRoad`` keeps every
highway-env model (IDM, MOBIL, kinematics, the exact collision test) and changes only how
these two loops find their answer:

- ``neighbour_vehicles`` on a straight lane projects all positions at once. The choice it
  returns is discrete (the nearest vehicle ahead and behind, with highway-env's tie rules: the
  last of equal fronts, the first of equal rears), and on the axis-aligned straight lanes of
  ``RoadNetwork.straight_road_network`` the projection is exact (direction (1, 0): no rounding),
  so the same vehicles are returned. Any other lane type, or connected-lane search, goes to
  highway-env's own code.
- ``step`` runs the exact ``handle_collisions`` only on the pairs that pass a vectorised
  version of its own spherical pre-check, widened by 1 um so rounding can only add pairs; a
  pair that fails highway-env's pre-check changes nothing, so skipping it is exact.

``FastRoadNetwork`` finds a vehicle's closest lane (every vehicle, every step) with highway-env's
distance, computed in plain floats: on axis-aligned straight lanes the local coordinates are
exact (products with 0 and +-1), and lanes of one heading share its heading term, so the
distances and the first-minimum choice are highway-env's. Its axis-aligned StraightLanes
become ``AxisStraightLane``: ``local_coordinates`` (~40 calls a tick at 10 vehicles: steering,
gaps, lane ends) in plain floats, the bits of numpy's 2-element dot, signed zeros included.

``tests`` compare both against highway-env's originals on random traffic.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.envs.registration import register, registry

# ``import highway_env`` registers its gymnasium environments by importing every one of them
# (observations with pandas, pygame graphics, rewards: 140 MiB RSS and ~10x the import time
# of the road alone), unless 'highway-v0' is registered already. The backend only drives the
# road, so 'highway-v0' is registered here exactly as highway-env registers it, and the others
# stay unregistered in a process that builds a highway world (gymnasium.make('highway-v0')
# still works; bench/models.py uses it).
if 'highway-v0' not in registry:
    register(id='highway-v0', entry_point='highway_env.envs.highway_env:HighwayEnv')

from highway_env.road.lane import StraightLane  # noqa: E402
from highway_env.road.road import LaneIndex, Road, RoadNetwork  # noqa: E402
from highway_env.vehicle.objects import Landmark  # noqa: E402

from simdat_vehicle.scenario import highway_numpy  # noqa: E402

# The IDM's and the steering controller's scalar np.clip calls without numpy's dispatch (same
# values and types; highway_numpy.py).
highway_numpy.install()

VECTORISE_FROM = 8
"""Fewest vehicles for the vectorised loops: below, numpy's per-call overhead costs more than
the Python loops it replaces (``bench/models.py --highway-only``: slower at 5 vehicles, faster
at 10; both paths give the same answers, so the switch changes no recording)."""
PRECHECK_MARGIN_M = 1e-6
"""Widening of the collision pre-check [m]: far above rounding, far below any vehicle size."""


_AXIS = (-1.0, 0.0, 1.0)


class AxisStraightLane(StraightLane):
    """A StraightLane along an axis whose ``local_coordinates`` skips numpy.

    With direction components in {0, +-1} each product is exact, and numpy's dot of two
    2-vectors is ``(0.0 + x * c0) + y * c1`` (its +0.0 start decides the sign of a zero
    sum); ``test_highway_road`` compares both bit for bit. ``FastRoadNetwork.add_lane``
    turns a StraightLane into one when its start and direction qualify.
    """

    _axis: tuple[float, float, float, float, float, float]

    @staticmethod
    def qualifies(lane: Any) -> bool:
        """A plain StraightLane, float64 start, direction and lateral direction along axes."""
        return (type(lane) is StraightLane and lane.start.dtype == np.float64
                and lane.start.shape == (2,) and lane.direction.dtype == np.float64
                and all(float(v) in _AXIS for v in (*lane.direction, *lane.direction_lateral)))

    def adopt(self) -> None:
        """Note the start and directions as floats (after the class change)."""
        self._axis = (float(self.start[0]), float(self.start[1]), float(self.direction[0]),
                      float(self.direction[1]), float(self.direction_lateral[0]),
                      float(self.direction_lateral[1]))

    def local_coordinates(self, position: np.ndarray) -> tuple[float, float]:
        """StraightLane.local_coordinates: (longitudinal, lateral) [m], the same floats."""
        sx, sy, c0, c1, l0, l1 = self._axis
        x, y = position.tolist() if type(position) is np.ndarray else position
        dx, dy = x - sx, y - sy
        return float((0.0 + dx * c0) + dy * c1), float((0.0 + dx * l0) + dy * l1)


_STRAIGHT = (StraightLane, AxisStraightLane)


class FastRoadNetwork(RoadNetwork):
    """A RoadNetwork whose closest-lane search skips numpy on axis-aligned straight lanes."""

    _plan: tuple[tuple[LaneIndex, float, float, float, float, float, float, float, int],
                 ...] | None = None
    _headings: list[StraightLane] = []
    _planned_lanes = -1

    def add_lane(self, _from: str, _to: str, lane: Any) -> None:
        """RoadNetwork.add_lane; an axis-aligned StraightLane becomes an AxisStraightLane;
        the closest-lane plan is built again on the next search."""
        if AxisStraightLane.qualifies(lane):
            lane.__class__ = AxisStraightLane
            lane.adopt()
        super().add_lane(_from, _to, lane)
        self._planned_lanes = -1

    def _make_plan(self) -> None:
        """Per lane, in highway-env's search order: index, start, direction, lateral direction,
        length, heading group; None if any lane is not an axis-aligned StraightLane."""
        plan = []
        headings: list[StraightLane] = []
        exact = (-1.0, 0.0, 1.0)
        for _from, to_dict in self.graph.items():
            for _to, lanes in to_dict.items():
                for _id, lane in enumerate(lanes):
                    if type(lane) not in _STRAIGHT:
                        self._plan, self._planned_lanes = None, 0
                        return
                    sx, sy = (float(v) for v in lane.start)
                    c0, c1 = (float(v) for v in lane.direction)
                    l0, l1 = (float(v) for v in lane.direction_lateral)
                    if not all(v in exact for v in (c0, c1, l0, l1)):
                        self._plan, self._planned_lanes = None, 0
                        return
                    group = next((k for k, other in enumerate(headings)
                                  if other.heading == lane.heading), len(headings))
                    if group == len(headings):
                        headings.append(lane)
                    plan.append(((_from, _to, _id), sx, sy, c0, c1, l0, l1,
                                 float(lane.length), group))
        self._plan, self._headings = tuple(plan), headings
        self._planned_lanes = len(plan)

    def get_closest_lane_index(self, position: np.ndarray,
                               heading: float | None = None) -> LaneIndex:
        """RoadNetwork.get_closest_lane_index: the same distances, the first of the minima."""
        if self._planned_lanes < 0:
            self._make_plan()
        plan = self._plan
        if heading is None or not plan:
            return super().get_closest_lane_index(position, heading)
        # distance_with_heading's angle term, once per lane heading (heading_at(s) of a
        # StraightLane does not depend on s)
        angles = [np.abs(lane.local_angle(heading, 0.0)) for lane in self._headings]
        px, py = position.tolist()
        best, best_index = None, plan[0][0]
        for index, sx, sy, c0, c1, l0, l1, length, group in plan:
            dx, dy = px - sx, py - sy
            s, r = dx * c0 + dy * c1, dx * l0 + dy * l1
            distance = abs(r) + max(s - length, 0) + max(0 - s, 0) + 1.0 * angles[group]
            if best is None or distance < best:
                best, best_index = distance, index
        return best_index


class FastRoad(Road):
    """A highway-env Road whose neighbour search and collision pre-check are vectorised."""

    _gathered: tuple[list[Any], np.ndarray, np.ndarray, dict[int, int]] | None = None
    _on_lane: dict[Any, list[tuple[float, int]]] | None = None

    def act(self) -> None:
        """Every vehicle decides; positions are fixed meanwhile, so they are gathered once,
        and each lane's occupants are found once (on its first query)."""
        if len(self.vehicles) + len(self.objects) < VECTORISE_FROM:
            super().act()
            return
        self._gathered, self._on_lane = self._gather(), {}
        try:
            super().act()
        finally:
            self._gathered = self._on_lane = None

    def _gather(self) -> tuple[list[Any], np.ndarray, np.ndarray, dict[int, int]]:
        """Vehicles then objects, their positions, which are not Landmarks, index by id."""
        movers = self.vehicles + self.objects
        positions = np.array([v.position for v in movers], dtype=float).reshape(-1, 2)
        searchable = np.array([not isinstance(v, Landmark) for v in movers], dtype=bool)
        return movers, positions, searchable, {id(v): i for i, v in enumerate(movers)}

    def _occupants(self, lane: StraightLane, positions: np.ndarray,
                   searchable: np.ndarray) -> list[tuple[float, int]]:
        """(s along ``lane`` [m], mover index) of every searchable mover on it, in mover order.

        ``AbstractLane.on_lane`` with margin=1 (a StraightLane's width is constant).
        """
        start, direction, lateral_dir = lane.start, lane.direction, lane.direction_lateral
        delta_x = positions[:, 0] - start[0]
        delta_y = positions[:, 1] - start[1]
        s_v = delta_x * direction[0] + delta_y * direction[1]
        lat_v = delta_x * lateral_dir[0] + delta_y * lateral_dir[1]
        on = ((np.abs(lat_v) <= lane.width / 2 + 1)
              & (-lane.VEHICLE_LENGTH <= s_v) & (s_v < lane.length + lane.VEHICLE_LENGTH)
              & searchable)
        where = np.flatnonzero(on)
        return list(zip(s_v[where].tolist(), where.tolist(), strict=True))

    def neighbour_vehicles(self, vehicle: Any, lane_index: Any = None) -> tuple[Any, Any]:
        """The preceding and following vehicles of ``vehicle`` on ``lane_index`` (its own lane
        by default), as ``Road.neighbour_vehicles`` finds them."""
        lane_index = lane_index or vehicle.lane_index
        if not lane_index:
            return None, None
        lane = self.network.get_lane(lane_index)
        if (self.neighbour_vehicles_connected_lanes or type(lane) not in _STRAIGHT
                or len(self.vehicles) + len(self.objects) < VECTORISE_FROM):
            return super().neighbour_vehicles(vehicle, lane_index)
        on_lane = self._on_lane
        if on_lane is not None and self._gathered is not None:
            movers, positions, searchable, index = self._gathered
            occupants = on_lane.get(lane_index)
            if occupants is None:
                occupants = on_lane[lane_index] = self._occupants(lane, positions, searchable)
        else:
            movers, positions, searchable, index = self._gather()
            occupants = self._occupants(lane, positions, searchable)
        s = lane.local_coordinates(vehicle.position)[0]
        own = index.get(id(vehicle), -1)
        # Road.neighbour_vehicles' own scan and tie rules (the last of equal fronts, the first
        # of equal rears), over the lane's occupants only: their s were computed once
        s_front = s_rear = None
        front = rear = -1
        for s_v, i in occupants:
            if i == own:
                continue
            if s <= s_v and (s_front is None or s_v <= s_front):
                s_front, front = s_v, i
            if s_v < s and (s_rear is None or s_v > s_rear):
                s_rear, rear = s_v, i
        return (movers[front] if front >= 0 else None), (movers[rear] if rear >= 0 else None)

    def step(self, dt: float) -> None:
        """Road.step: every vehicle moves, then the collisions of every pair, in pair order."""
        if self.objects or len(self.vehicles) < VECTORISE_FROM:
            # objects: highway-env interleaves their collisions per vehicle; keep its order
            super().step(dt)
            return
        vehicles = self.vehicles
        for vehicle in vehicles:
            vehicle.step(dt)
        n = len(vehicles)
        if n > 1:
            positions = np.array([v.position for v in vehicles], dtype=float)
            half_diag = np.array([v.diagonal for v in vehicles], dtype=float) / 2
            reach = np.array([v.speed for v in vehicles], dtype=float) * dt
            gap = np.hypot(positions[:, None, 0] - positions[None, :, 0],
                           positions[:, None, 1] - positions[None, :, 1])
            near = gap <= (half_diag[:, None] + half_diag[None, :] + reach[:, None]
                           + PRECHECK_MARGIN_M)
            rows, cols = np.nonzero(np.triu(near, k=1))   # row-major: Road.step's pair order
            for i, j in zip(rows.tolist(), cols.tolist(), strict=True):
                vehicles[i].handle_collisions(vehicles[j], dt)
