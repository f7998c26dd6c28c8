"""Scenario backends: ground truth of the world, one tick at a time, at the tick rate.

Two backends with one API, ``step(tick, brake_decel_mps2) -> WorldState``:

- ``ScenarioBackend``: highway-env (Road + RoadNetwork + IDM/MOBIL traffic) used passively:
  the road is stepped directly (road.act(); road.step(dt)), never env.step(), which would pay
  for observations, rewards and rendering. No rendering, no wall clock; highway-env's own
  randomness is its road.np_random, the run seed's 'scenario.highway' stream (component_rng).
- ``KinematicBackend``: 1-D ego + lead (+ cut-in vehicle) on a straight road, pure numpy.

Tick semantics (DESIGN.md): step(0, .) returns the initial snapshot; step(k, brake) advances
from k-1 to k with the brake deceleration committed at k-1 and returns the snapshot of k.
Ego longitudinal motion follows the scenario's target speed within its acceleration limits
(and keeps a time gap to the lead when the scenario asks for it),
but while the brake model reports a deceleration, that deceleration is the ego's (no instant
stop is possible because the brake model cannot produce one).
"""

from __future__ import annotations

import math

from simdat_vehicle.errors import ScenarioError
from simdat_vehicle.protocol.step import component_rng
from simdat_vehicle.protocol.world import Actor, WorldState
from simdat_vehicle.scenario.config import EgoConfig, EventConfig, ScenarioConfig

BRAKE_ACTIVE_MPS2 = 0.05
LANE_WIDTH_M = 4.0
VEHICLE_LENGTH_M = 5.0
CUT_IN_DURATION_S = 2.0
_STATION_GAIN_PER_S2 = 0.5
_STATION_DAMPING_PER_S = 1.5
_GAP_GAIN_PER_S2 = 0.2
_GAP_RATE_GAIN_PER_S = 0.6


def ego_accel_mps2(ego: EgoConfig, t_s: float, speed_mps: float, brake_decel_mps2: float,
                   dt_s: float, lead_range_m: float = math.nan,
                   lead_range_rate_mps: float = math.nan) -> float:
    """Scenario speed tracking with gap keeping, overridden by the brake model's deceleration.

    Gap keeping is a constant-time-gap follower (ACC-like), limited to max_decel_mps2, so a
    hard-braking lead still needs the brake (AEB) to be avoided.
    """
    if brake_decel_mps2 > BRAKE_ACTIVE_MPS2:
        accel = -brake_decel_mps2
    else:
        error = ego.target_speed_mps(t_s) - speed_mps
        accel = ego.speed_gain_per_s * error
        if ego.follow_time_gap_s > 0.0 and math.isfinite(lead_range_m):
            desired_gap = ego.standstill_gap_m + ego.follow_time_gap_s * speed_mps
            follow = _GAP_GAIN_PER_S2 * (lead_range_m - desired_gap) + (
                _GAP_RATE_GAIN_PER_S * lead_range_rate_mps)
            accel = min(accel, follow)
        accel = min(max(accel, -ego.max_decel_mps2), ego.max_accel_mps2)
    if speed_mps + accel * dt_s < 0.0:
        accel = -speed_mps / dt_s  # stop, never reverse
    return accel


def lead_forced_accel_mps2(events: tuple[EventConfig, ...], t_s: float,
                           speed_mps: float, dt_s: float) -> float | None:
    """The scripted lead deceleration in force at t_s, or None if the lead drives freely."""
    for event in events:
        if event.type == 'lead_brake' and event.t_s <= t_s < event.t_s + event.duration_s:
            return -min(event.decel_mps2, speed_mps / dt_s)
    return None


def _cut_in(events: tuple[EventConfig, ...]) -> EventConfig | None:
    return next((e for e in events if e.type == 'cut_in'), None)


def _lane_offset(lanes: int, ego_lane: int) -> int:
    return ego_lane + 1 if ego_lane + 1 < lanes else ego_lane - 1


class _TickedBackend:
    """The tick contract of both backends: step(k) advances the world from k-1 to k, then
    returns the snapshot of k; ticks must come in order, from 0."""

    def __init__(self, name: str, tick_period_s: float) -> None:
        self._name = name
        self._dt = tick_period_s
        self._tick = -1
        self._last: WorldState

    def step(self, tick: int, brake_decel_mps2: float) -> WorldState:
        """The world at ``tick``, the ego braking at the deceleration [m/s^2] committed at k-1."""
        expected = self._tick + 1
        if tick != expected:
            raise ScenarioError(f'{self._name}: tick: expected {expected}, got {tick}')
        self._tick = tick
        if tick > 0:
            self._advance((tick - 1) * self._dt, brake_decel_mps2)
        self._last = self._snapshot(tick)
        return self._last

    def _advance(self, t_s: float, brake_decel_mps2: float) -> None:
        raise NotImplementedError

    def _snapshot(self, tick: int) -> WorldState:
        raise NotImplementedError


class KinematicBackend(_TickedBackend):
    """Ego, lead and an optional cut-in vehicle as point masses on a straight road."""

    def __init__(self, scenario: ScenarioConfig, seed: int) -> None:
        super().__init__('kinematic backend', scenario.tick_period_s)
        self._scenario = scenario
        # Lead-driver speed noise: an AR(1) acceleration so that seeds differ, smoothly.
        self._rng = component_rng(seed, 'scenario.kinematic')
        self._ego_x = 0.0
        self._ego_v = scenario.ego.initial_speed_mps
        self._ego_a = 0.0
        lead = scenario.lead
        self._lead_x = lead.initial_gap_m + VEHICLE_LENGTH_M if lead.present else math.nan
        self._lead_v = lead.initial_speed_mps if lead.present else math.nan
        self._lead_noise = 0.0
        cut_in = _cut_in(scenario.events)
        self._cut_event = cut_in
        self._cut_x = cut_in.gap_m + VEHICLE_LENGTH_M if cut_in else math.nan
        self._cut_v = scenario.ego.initial_speed_mps if cut_in else math.nan
        self._cut_lane = float(_lane_offset(scenario.environment.lanes,
                                            scenario.environment.ego_lane)) if cut_in else 0.0

    def _advance(self, t_s: float, brake_decel_mps2: float) -> None:
        dt = self._dt
        self._ego_a = ego_accel_mps2(self._scenario.ego, t_s, self._ego_v, brake_decel_mps2, dt,
                                     self._last.lead_range_m, self._last.lead_range_rate_mps)
        self._ego_x += self._ego_v * dt + 0.5 * self._ego_a * dt * dt
        self._ego_v += self._ego_a * dt
        if self._scenario.lead.present:
            self._lead_noise = 0.98 * self._lead_noise + 0.02 * float(
                self._rng.standard_normal())
            forced = lead_forced_accel_mps2(self._scenario.events, t_s, self._lead_v, dt)
            accel = forced if forced is not None else (
                0.3 * (self._scenario.lead.initial_speed_mps - self._lead_v) + self._lead_noise)
            accel = max(accel, -self._lead_v / dt)
            self._lead_x += self._lead_v * dt + 0.5 * accel * dt * dt
            self._lead_v += accel * dt
        event = self._cut_event
        if event is not None:
            ego_lane = float(self._scenario.environment.ego_lane)
            if t_s < event.t_s:
                # Station-keeping beside the ego until the cut-in starts.
                accel = (_STATION_GAIN_PER_S2 * (self._ego_x + event.gap_m + VEHICLE_LENGTH_M
                                                 - self._cut_x)
                         + _STATION_DAMPING_PER_S * (self._ego_v - self._cut_v))
            else:
                accel = 0.5 * (event.speed_mps - self._cut_v)
                start = float(_lane_offset(self._scenario.environment.lanes,
                                           self._scenario.environment.ego_lane))
                progress = min((t_s + dt - event.t_s) / CUT_IN_DURATION_S, 1.0)
                self._cut_lane = start + (ego_lane - start) * progress
            accel = max(accel, -self._cut_v / dt)
            self._cut_x += self._cut_v * dt + 0.5 * accel * dt * dt
            self._cut_v += accel * dt

    def _snapshot(self, tick: int) -> WorldState:
        scenario = self._scenario
        ego_lane = scenario.environment.ego_lane
        ego_y = ego_lane * LANE_WIDTH_M
        actors = [Actor(0, self._ego_x, ego_y, self._ego_v, 0.0, VEHICLE_LENGTH_M, ego_lane)]
        if scenario.lead.present:
            actors.append(Actor(1, self._lead_x, ego_y, self._lead_v, 0.0, VEHICLE_LENGTH_M,
                                ego_lane))
        if self._cut_event is not None:
            actors.append(Actor(2, self._cut_x, self._cut_lane * LANE_WIDTH_M, self._cut_v, 0.0,
                                VEHICLE_LENGTH_M, int(round(self._cut_lane))))
        return _world_state(tick, scenario, self._ego_a, actors)


def _world_state(tick: int, scenario: ScenarioConfig, ego_accel: float,
                 actors: list[Actor]) -> WorldState:
    ego = actors[0]
    lead = None
    for actor in actors[1:]:
        if abs(actor.y_m - ego.y_m) < 0.5 * LANE_WIDTH_M and actor.x_m > ego.x_m and (
                lead is None or actor.x_m < lead.x_m):
            lead = actor
    if lead is None:
        lead_range, lead_rate = math.nan, math.nan
    else:
        lead_range = lead.x_m - ego.x_m - 0.5 * (ego.length_m + lead.length_m)
        lead_rate = lead.speed_mps * math.cos(lead.heading_rad) - ego.speed_mps
    return WorldState(
        tick=tick, ego_x_m=ego.x_m, ego_speed_mps=ego.speed_mps, ego_accel_mps2=ego_accel,
        road_grade_rad=scenario.environment.road_grade_rad, lead_present=lead is not None,
        lead_range_m=lead_range, lead_range_rate_mps=lead_rate,
        rain_mm_h=scenario.weather.rain_mm_h, fog_visibility_m=scenario.weather.fog_visibility_m,
        actors=tuple(actors))


class ScenarioBackend(_TickedBackend):
    """highway-env road, stepped passively at the tick rate."""

    def __init__(self, scenario: ScenarioConfig, seed: int) -> None:
        # heavy imports, only when used; highway_road first: it keeps highway-env's
        # environments (pandas, pygame) from loading
        from simdat_vehicle.scenario.highway_road import FastRoad, FastRoadNetwork  # isort: skip
        from highway_env.road.road import RoadNetwork  # isort: skip
        from highway_env.vehicle.behavior import IDMVehicle  # isort: skip
        from highway_env.vehicle.kinematics import Vehicle  # isort: skip

        class ScriptedVehicle(IDMVehicle):
            """IDM vehicle whose acceleration a script may override."""

            forced_accel_mps2: float | None = None

            def act(self, action: dict | str | None = None) -> None:
                super().act()
                if self.forced_accel_mps2 is not None and not self.crashed:
                    self.action['acceleration'] = self.forced_accel_mps2

        self._scenario = scenario
        super().__init__('highway backend', scenario.tick_period_s)
        env = scenario.environment
        self.road = FastRoad(
            network=RoadNetwork.straight_road_network(env.lanes, length=env.road_length_m,
                                                      speed_limit=30.0,
                                                      net=FastRoadNetwork()),
            np_random=component_rng(seed, 'scenario.highway'),
            record_history=False)
        network = self.road.network
        lane_of = {i: ('0', '1', i) for i in range(env.lanes)}
        ego_lane = network.get_lane(lane_of[env.ego_lane])
        ego_s = 50.0
        self.ego = Vehicle(self.road, ego_lane.position(ego_s, 0.0), ego_lane.heading_at(ego_s),
                           scenario.ego.initial_speed_mps)
        self.ego.action = {'steering': 0.0, 'acceleration': 0.0}
        self.road.vehicles.append(self.ego)
        self.lead = None
        if scenario.lead.present:
            s = ego_s + scenario.lead.initial_gap_m + Vehicle.LENGTH
            self.lead = ScriptedVehicle(
                self.road, ego_lane.position(s, 0.0), ego_lane.heading_at(s),
                scenario.lead.initial_speed_mps, target_lane_index=lane_of[env.ego_lane],
                target_speed=scenario.lead.initial_speed_mps, enable_lane_change=False)
            self.road.vehicles.append(self.lead)
        self._cut_event = _cut_in(scenario.events)
        self.cut_in = None
        if self._cut_event is not None:
            side = network.get_lane(lane_of[_lane_offset(env.lanes, env.ego_lane)])
            s = ego_s + self._cut_event.gap_m + Vehicle.LENGTH
            self.cut_in = ScriptedVehicle(
                self.road, side.position(s, 0.0), side.heading_at(s),
                scenario.ego.initial_speed_mps, enable_lane_change=False)
            self.road.vehicles.append(self.cut_in)
        self._ego_lane_index = lane_of[env.ego_lane]
        for _ in range(env.vehicles_count):
            vehicle = IDMVehicle.create_random(self.road, spacing=1.0 / env.vehicles_density)
            vehicle.randomize_behavior()
            self.road.vehicles.append(vehicle)
        self._ego_a = 0.0
        self._ids = {id(v): i for i, v in enumerate(self.road.vehicles)}

    def _advance(self, t_s: float, brake_decel_mps2: float) -> None:
        dt = self._dt
        if self.lead is not None:
            self.lead.forced_accel_mps2 = lead_forced_accel_mps2(
                self._scenario.events, t_s, float(self.lead.speed), dt)
        event = self._cut_event
        if event is not None and self.cut_in is not None:
            if t_s < event.t_s:
                target_x = float(self.ego.position[0]) + event.gap_m + self.ego.LENGTH
                self.cut_in.forced_accel_mps2 = (
                    _STATION_GAIN_PER_S2 * (target_x - float(self.cut_in.position[0]))
                    + _STATION_DAMPING_PER_S * (float(self.ego.speed) - float(self.cut_in.speed)))
            else:
                self.cut_in.forced_accel_mps2 = None
                self.cut_in.target_lane_index = self._ego_lane_index
                self.cut_in.target_speed = event.speed_mps
        self.road.act()
        self._ego_a = ego_accel_mps2(self._scenario.ego, t_s, float(self.ego.speed),
                                     brake_decel_mps2, dt, self._last.lead_range_m,
                                     self._last.lead_range_rate_mps)
        self.ego.action = {'steering': 0.0, 'acceleration': self._ego_a}
        self.road.step(dt)

    def _snapshot(self, tick: int) -> WorldState:
        actors = []
        for vehicle in self.road.vehicles:
            lane = vehicle.lane_index[2] if vehicle.lane_index else 0
            actors.append(Actor(
                id=self._ids[id(vehicle)], x_m=float(vehicle.position[0]),
                y_m=float(vehicle.position[1]), speed_mps=float(vehicle.speed),
                heading_rad=float(vehicle.heading), length_m=float(vehicle.LENGTH),
                lane_index=int(lane)))
        actors.sort(key=lambda a: a.id)
        return _world_state(tick, self._scenario, self._ego_a, actors)


def make_backend(scenario: ScenarioConfig, seed: int) -> ScenarioBackend | KinematicBackend:
    """The scenario's backend: highway-env for environment.backend: highway, else the kinematic
    one."""
    if scenario.environment.backend == 'highway':
        return ScenarioBackend(scenario, seed)
    return KinematicBackend(scenario, seed)
