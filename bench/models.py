"""Cost per 20 ms tick of each vehicle model and scenario backend (prints, never asserts).

    . tools/env.sh && python bench/models.py [--ticks N] [--highway-only]

highway-env rows: the backend's FastRoad, highway-env's own Road, and env.step, at 5, 10, 20
and 50 vehicles; a ``--json``-style line at the end.
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable

from simdat_vehicle.brake import hydraulics as brake_hydraulics
from simdat_vehicle.ecu_states import RadarTarget
from simdat_vehicle.powertrain import drive_cycle
from simdat_vehicle.powertrain import model as powertrain
from simdat_vehicle.protocol.step import component_rng
from simdat_vehicle.scenario import backend as scenario_backend
from simdat_vehicle.scenario.config import ScenarioConfig, load_scenario
from simdat_vehicle.sensor import aeb, lidar, radar
from simdat_vehicle.vehicle_params import load_vehicle_params

DT = 0.02
HIGHWAY_VEHICLES = (5, 10, 20, 50)
"""Vehicles on the road, ego and lead included (issue 14's growth points)."""


CPU_US: dict[str, float] = {}
"""CPU us/tick of every row ``_time`` measured (wall figures are inflated on a shared machine)."""


def _time(label: str, ticks: int, body: Callable[[int], None]) -> float:
    body(0)  # warm-up (tick 0), then ticks 1..N
    start, start_cpu = time.perf_counter(), time.process_time()
    for k in range(1, ticks + 1):
        body(k)
    cost_us = (time.perf_counter() - start) / ticks * 1e6
    CPU_US[label] = round((time.process_time() - start_cpu) / ticks * 1e6, 1)
    print(f'{label:<42s} {cost_us:9.1f} us/tick wall, {CPU_US[label]:9.1f} CPU')
    return round(cost_us, 1)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--ticks', type=int, default=20_000)
    parser.add_argument('--highway-only', action='store_true',
                        help='only the highway-env rows (5, 10, 20, 50 vehicles)')
    args = parser.parse_args(argv)
    ticks = args.ticks
    figures: dict[str, float] = {}
    if args.highway_only:
        highway(load_scenario(), min(ticks, 1000), figures)
        print(json.dumps({'bench': 'models', 'us_per_tick': figures, 'cpu_us_per_tick': CPU_US}))
        return
    vehicle = load_vehicle_params()

    pt_params = powertrain.default_params()
    _, speed, accel = drive_cycle.sampled(drive_cycle.NEDC, DT)
    pt_state = [powertrain.initial_state(pt_params)]

    def pt_body(k: int) -> None:
        i = k % len(speed)
        pt_state[0], _ = powertrain.step(pt_params, pt_state[0], powertrain.PowertrainInputs(
            float(speed[i]), float(accel[i]), 0.0, bool(accel[i] < -0.5)), DT)
    _time('powertrain (NEDC)', ticks, pt_body)

    b_params = brake_hydraulics.params_for_vehicle(vehicle)
    b_state = [brake_hydraulics.initial_state(b_params)]

    def brake_body(k: int) -> None:
        request = 8.0 if (k // 50) % 2 else 0.0
        b_state[0], _ = brake_hydraulics.step(b_params, b_state[0], request, DT)
    _time('brake hydraulics (20 x 1 ms sub-steps)', ticks, brake_body)

    r_params = radar.RadarParams()
    r_state = [radar.initial_state(r_params)]
    r_rng = component_rng(1, 'radar')
    truth = (radar.RadarTruth(40.0, -2.0, 0.01), radar.RadarTruth(120.0, 1.0, -0.05),
             radar.RadarTruth(80.0, 0.0, 0.2))

    def radar_body(k: int) -> None:
        r_state[0], *_ = radar.step(r_params, r_state[0], truth, 5.0, r_rng)
    _time('radar (3 targets, rain 5 mm/h)', ticks, radar_body)

    l_params = lidar.LidarParams()
    l_rng = component_rng(1, 'lidar')
    _time('lidar (rain 5 mm/h, fog 800 m)', ticks,
          lambda k: lidar.step(l_params, 5.0, 800.0, l_rng) and None)

    a_params = aeb.AebParams()
    a_state = [aeb.initial_state(a_params)]
    dets = (RadarTarget(30.0, -8.0, 0.0, 20.0), RadarTarget(60.0, 1.0, 0.1, 15.0))

    def aeb_body(k: int) -> None:
        a_state[0], _ = aeb.step(a_params, a_state[0], dets, 20.0)
    _time('aeb', ticks, aeb_body)

    scenario = load_scenario()
    kin = scenario.replace(environment=scenario.environment.replace(backend='kinematic'),
                           duration_s=max(scenario.duration_s,
                                          (ticks + 1) * scenario.tick_period_s))
    kin_backend = scenario_backend.KinematicBackend(kin, 1)
    _time('kinematic backend', ticks, lambda k: kin_backend.step(k, 0.0) and None)

    highway(scenario, min(ticks, scenario.tick_count), figures)
    print(json.dumps({'bench': 'models', 'us_per_tick': figures, 'cpu_us_per_tick': CPU_US}))


def highway(scenario: ScenarioConfig, ticks: int, figures: dict[str, float]) -> None:
    """highway-env per tick at 5, 10, 20, 50 vehicles (ego + lead + background): the road
    stepped directly (FastRoad, the backend's), the same with highway-env's own Road, and
    ``env.step`` (what the backend avoids: observation, reward, info, rendering hooks)."""
    from highway_env.road.road import Road

    from simdat_vehicle.scenario import highway_road

    fast_road = highway_road.FastRoad
    for total in HIGHWAY_VEHICLES:
        hw = scenario.replace(environment=scenario.environment.replace(
            vehicles_count=total - 2))
        for label, road_cls, n in (('FastRoad', fast_road, ticks),
                                   ('highway-env Road', Road, max(50, ticks // 4))):
            highway_road.FastRoad = road_cls  # type: ignore[misc]
            try:
                backend = scenario_backend.ScenarioBackend(hw, 1)
            finally:
                highway_road.FastRoad = fast_road  # type: ignore[misc]

            def road_body(k: int, backend: scenario_backend.ScenarioBackend = backend) -> None:
                backend.step(k, 0.0)
            key = f'highway {label} ({total} vehicles)'
            figures[key] = _time(key, n - 1, road_body)
        key = f'highway-env env.step ({total} vehicles)'
        figures[key] = _env_step(total - 1, max(25, ticks // 8))


def _env_step(vehicles_count: int, ticks: int) -> float:
    import gymnasium
    import highway_env  # noqa: F401  (registers the environments)

    env = gymnasium.make('highway-v0', render_mode=None, config={
        'simulation_frequency': int(round(1 / DT)), 'policy_frequency': int(round(1 / DT)),
        'vehicles_count': vehicles_count, 'duration': 1e9, 'lanes_count': 3,
        'offscreen_rendering': True})
    env.reset(seed=1)
    action = 1  # IDLE of the default DiscreteMetaAction space
    cost = _time(f'highway-env env.step ({vehicles_count + 1} vehicles)', ticks,
                 lambda k: env.step(action) and None)
    env.close()
    return cost


if __name__ == '__main__':
    main()
