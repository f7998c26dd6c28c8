import math
import struct
from itertools import pairwise

import numpy as np
import pytest

from simdat_vehicle.protocol.step import component_rng
from simdat_vehicle.sensor import radar

PARAMS = radar.RadarParams()
TRUTH = (radar.RadarTruth(35.0, -3.0, 0.02), radar.RadarTruth(140.0, 1.0, -0.04),
         radar.RadarTruth(230.0, -0.5, 0.1))


def _run(seed, rain, ticks=300, truth=TRUTH):
    rng = component_rng(seed, 'radar')
    state = radar.initial_state(PARAMS)
    log = []
    for _ in range(ticks):
        state, dets, rng_m, clutter = radar.step(PARAMS, state, truth, rain, rng)
        log.append((dets, rng_m, clutter))
    return log, rng


def _pack(log):
    out = bytearray()
    for dets, rng_m, clutter in log:
        out += struct.pack('<dd', rng_m, clutter)
        for d in dets:
            out += struct.pack('<dddd', d.range_m, d.range_rate_mps, d.azimuth_rad, d.snr_db)
    return bytes(out)


def test_p838_coefficients_at_77ghz_between_table_rows():
    k70, a70 = radar.p838_coefficients(70e9)
    k77, a77 = radar.p838_coefficients(77e9)
    k80, a80 = radar.p838_coefficients(80e9)
    assert k70 < k77 < k80 and a80 < a77 < a70
    assert k77 == pytest.approx(1.13, abs=0.01) and a77 == pytest.approx(0.718, abs=0.005)
    assert radar.rain_specific_attenuation_db_per_km(PARAMS, 25.0) == pytest.approx(
        k77 * 25.0 ** a77, rel=1e-2)


def test_swerling_pd_at_required_sinr():
    needed = radar.required_sinr_db(PARAMS)
    assert radar.detection_probability(PARAMS, needed) == pytest.approx(0.5)
    assert radar.detection_probability(PARAMS, -30.0) < 1e-5


def test_detection_range_monotonic_in_rain_pure_and_per_tick():
    rains = [0.0, 0.1, 0.5, 1.0, 2.0, 5.0, 10.0, 25.0, 50.0, 100.0, 200.0]
    ranges = [radar.detection_range_m(PARAMS, r, radar.clutter_mean_db(PARAMS, r)) for r in rains]
    assert all(b <= a for a, b in pairwise(ranges))
    assert 200.0 < ranges[0] < 300.0 and ranges[-1] < 0.5 * ranges[0]
    # Same seed, run by run: at every tick the rainier run sees no farther.
    runs = [[entry[1] for entry in _run(4, r, 200)[0]] for r in rains]
    for drier, wetter in pairwise(runs):
        assert all(w <= d for w, d in zip(wetter, drier, strict=True))


def test_rain_changes_only_what_rain_explains():
    dry, rng_dry = _run(11, 0.0)
    wet, rng_wet = _run(11, 20.0)
    # Same number of draws: the streams end in the same state.
    assert rng_dry.bit_generator.state == rng_wet.bit_generator.state
    # Same measurement noise on the same ground truth: detected ranges agree exactly.
    common = 0
    for (d_dets, _, d_clutter), (w_dets, _, w_clutter) in zip(dry, wet, strict=True):
        assert w_clutter > d_clutter
        dry_ranges = {round(d.range_m, 12) for d in d_dets}
        for det in w_dets:
            if abs(det.range_m - 35.0) < 2.0:
                assert round(det.range_m, 12) in dry_ranges
                common += 1
    assert common > 100
    far_dry = sum(any(abs(d.range_m - 230.0) < 2 for d in dets) for dets, _, _ in dry)
    far_wet = sum(any(abs(d.range_m - 230.0) < 2 for d in dets) for dets, _, _ in wet)
    assert far_wet < far_dry


def test_clutter_is_temporally_correlated():
    log, _ = _run(5, 5.0, 3000, truth=())
    clutter = np.array([c for _, _, c in log])
    x = clutter - clutter.mean()
    lag1 = float(np.dot(x[:-1], x[1:]) / np.dot(x, x))
    assert lag1 == pytest.approx(PARAMS.clutter_ar_coefficient, abs=0.03)
    ghosts = np.array([len(dets) for dets, _, _ in log])
    runs = np.diff(np.flatnonzero(np.diff(ghosts) != 0))
    assert ghosts.sum() > 0 and runs.mean() > 3  # ghosts persist over ticks, not white noise


def test_determinism_bytes():
    assert _pack(_run(1, 3.0)[0]) == _pack(_run(1, 3.0)[0])
    assert _pack(_run(1, 3.0)[0]) != _pack(_run(2, 3.0)[0])


def test_truth_from_world_geometry():
    from simdat_vehicle.protocol.world import Actor, WorldState
    world = WorldState(tick=0, actors=(Actor(0, 0.0, 0.0, 20.0), Actor(1, 30.0, 0.0, 15.0),
                                       Actor(2, -30.0, 0.0, 25.0)))
    (target,) = radar.truth_from_world(world)
    assert target.range_m == pytest.approx(25.0) and target.range_rate_mps == pytest.approx(-5.0)
    assert target.azimuth_rad == 0.0
    assert math.isfinite(target.rcs_dbsm)



def test_step_detections_carry_sinr_db_and_draw_against_detection_probability():
    """step's per-tick hoisted terms give exactly sinr_db's SNR, and a target is detected
    exactly when its draw is below detection_probability (the same floats, bit for bit)."""
    import dataclasses

    params = dataclasses.replace(radar.RadarParams(), ghost_on_probability=0.0,
                                 ghost_on_probability_per_mm_h=0.0)
    truths = tuple(radar.RadarTruth(r, 0.0, 0.0) for r in np.linspace(5.0, 240.0, 40))
    for rain in (0.0, 4.0, 50.0):
        state = radar.initial_state(params)
        rng = np.random.Generator(np.random.PCG64(11))
        for _ in range(50):
            twin = np.random.Generator(np.random.PCG64(0))
            twin.bit_generator.state = rng.bit_generator.state
            twin.standard_normal()
            twin.random(4)
            twin.standard_normal((len(truths), 3))
            draws = twin.random(len(truths))
            state, detections, _, clutter = radar.step(params, state, truths, rain, rng)
            gamma = radar.rain_specific_attenuation_db_per_km(params, rain)
            expected = []
            for truth, u in zip(truths, draws, strict=True):
                sinr = radar.sinr_db(params, truth.range_m, truth.rcs_dbsm, gamma, clutter)
                if (params.min_range_m <= truth.range_m <= params.max_range_m
                        and u < radar.detection_probability(params, sinr)):
                    expected.append(sinr)
            assert sorted(d.snr_db for d in detections) == sorted(expected)
