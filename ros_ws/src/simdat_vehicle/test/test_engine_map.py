import math
from itertools import pairwise

import numpy as np
import pytest

from simdat_vehicle.powertrain import engine_map as em
from simdat_vehicle.vehicle_params import load_vehicle_params

ENGINE = load_vehicle_params().engine
MAP = em.build_engine_map(ENGINE)
RPM = math.pi / 30.0


def test_full_load_matches_published_curve():
    assert em.full_load_torque_nm(MAP, 2500 * RPM) == pytest.approx(200.0, abs=0.5)
    # 92 kW at 5000..6000 rpm
    for rpm in (5000.0, 6000.0):
        power = em.full_load_torque_nm(MAP, rpm * RPM) * rpm * RPM
        assert power == pytest.approx(92_000.0, rel=0.01)


def test_map_is_nonlinear_and_monotonic_in_throttle():
    for rpm in np.linspace(800, 6200, 25):
        row = [em.torque_nm(MAP, rpm * RPM, a) for a in np.linspace(0, 1, 41)]
        assert all(b > a for a, b in pairwise(row))
    mid = em.torque_nm(MAP, 2000 * RPM, 0.5)
    linear = 0.5 * (em.torque_nm(MAP, 2000 * RPM, 0.0) + em.torque_nm(MAP, 2000 * RPM, 1.0))
    assert abs(mid - linear) > 20.0
    assert em.closed_throttle_torque_nm(MAP, 3000 * RPM) < 0.0


def test_inversion_round_trip_and_saturation():
    for rpm in (900.0, 1800.0, 3500.0, 5500.0):
        w = rpm * RPM
        for demand in (-5.0, 20.0, 80.0, 150.0):
            sol = em.throttle_for_torque(MAP, w, demand)
            if em.closed_throttle_torque_nm(MAP, w) <= demand <= em.full_load_torque_nm(MAP, w):
                assert not sol.saturated
                assert em.torque_nm(MAP, w, sol.throttle) == pytest.approx(demand, abs=1e-6)
    high = em.throttle_for_torque(MAP, 2000 * RPM, 500.0)
    assert high.saturated and high.throttle == 1.0
    assert high.torque_nm == pytest.approx(em.full_load_torque_nm(MAP, 2000 * RPM))
    low = em.throttle_for_torque(MAP, 2000 * RPM, -500.0)
    assert low.saturated and low.throttle == 0.0


def test_bsfc_shape_and_fuel_cut():
    best = min(em.bsfc_gpkwh(MAP, r * RPM, t) for r in range(1000, 6001, 250)
               for t in range(20, 200, 10))
    assert 220.0 < best < 260.0  # modern DI turbo gasoline engine class
    assert em.bsfc_gpkwh(MAP, 2000 * RPM, 20.0) > 1.5 * em.bsfc_gpkwh(MAP, 2000 * RPM, 150.0)
    assert em.fuel_rate_kgps(MAP, 3000 * RPM, 0.0) == 0.0  # overrun fuel cut
    assert em.fuel_rate_kgps(MAP, 800 * RPM, 0.0) > 0.0  # idling needs fuel



def _reference_throttle(speed: float, demand: float) -> em.ThrottleSolution:
    """throttle_for_torque before issue 14: bisect over the whole interpolated row."""
    import bisect

    i, f = em._speed_cell(MAP, speed)
    row = em._row(MAP.torque_nm, i, f)
    if demand >= row[-1]:
        return em.ThrottleSolution(1.0, row[-1], demand > row[-1])
    if demand <= row[0]:
        return em.ThrottleSolution(0.0, row[0], demand < row[0])
    j = bisect.bisect_right(row, demand) - 1
    g = (demand - row[j]) / (row[j + 1] - row[j])
    return em.ThrottleSolution((j + g) / (MAP.throttle_count - 1), demand, False)


def test_throttle_for_torque_equals_the_materialised_row_search():
    """The search that computes only the row entries it visits gives exactly the solution of
    bisect over the whole speed-interpolated row, ties on row entries included."""
    rng = np.random.Generator(np.random.PCG64(14))
    for _ in range(3000):
        speed = float(rng.uniform(0.0, 1.2 * MAP.max_speed_radps))
        demand = float(rng.uniform(-80.0, 260.0))
        assert em.throttle_for_torque(MAP, speed, demand) == _reference_throttle(speed, demand)
    for speed in (900 * RPM, 2500 * RPM, 6000 * RPM):
        i, f = em._speed_cell(MAP, speed)
        for entry in em._row(MAP.torque_nm, i, f):
            assert em.throttle_for_torque(MAP, speed, entry) == _reference_throttle(speed, entry)


def test_reserve_operating_point_is_the_three_public_reads():
    """One cell lookup, the same floats as full_load_torque_nm, throttle_for_torque and
    fuel_rate_kgps at that speed (None past the reserve)."""
    rng = np.random.Generator(np.random.PCG64(15))
    for _ in range(3000):
        speed = float(rng.uniform(-10.0, 1.2 * MAP.max_speed_radps))
        demand = float(rng.uniform(-80.0, 260.0))
        reserve = float(rng.uniform(0.5, 1.0))
        available = em.full_load_torque_nm(MAP, speed)
        expected = None if demand > reserve * available else em.fuel_rate_kgps(
            MAP, speed, em.throttle_for_torque(MAP, speed, demand).throttle)
        assert em.reserve_operating_point(MAP, speed, demand, reserve) == (available, expected)
