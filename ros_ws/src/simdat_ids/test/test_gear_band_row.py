"""gear_tracker.band_row (the streaming path's bands of one event, plain floats) gives the
floats of the vectorised ``bands`` exactly, and ``fit_bits`` the gears whose band holds the
engine speed as ``track`` computes them: manual and automatic (converter slip, lock-up
possibly released), sample skew on and off, lines below idle and above redline."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from simdat_ids.detection.profile import Converter, EngineCoupling
from simdat_ids.rules.gear_tracker import band_row, bands, fit_bits

_speed = st.floats(0.0, 80.0, allow_nan=False)
_accel = st.floats(0.0, 40.0, allow_nan=False)


def _coupling(skew_s: float, rel: float, converter: bool) -> EngineCoupling:
    return EngineCoupling(
        'ENGINE', 'GEAR', ('W1', 'W2'), {1: 3.6, 2: 2.1, 3: 1.4, 4: 1.0, 5: 0.8, 6: 0.65},
        3.7, 0.31, 1.0, 0.1, idle_speed_radps=84.0, max_speed_radps=680.0,
        sample_skew_s=skew_s, relative_tolerance=rel,
        converter=Converter(5.0, 0.7, 250.0) if converter else None)


@settings(deadline=None, max_examples=300)
@given(speed=_speed, accel=_accel, engine=st.floats(0.0, 900.0, allow_nan=False),
       tol=st.floats(0.0, 60.0, allow_nan=False),
       skew_s=st.sampled_from([0.0, 0.01, 0.04]), rel=st.sampled_from([0.0, 0.02]),
       converter=st.booleans(), released=st.booleans())
def test_band_row_equals_bands(speed: float, accel: float, engine: float, tol: float,
                               skew_s: float, rel: float, converter: bool,
                               released: bool) -> None:
    eng = _coupling(skew_s, rel, converter)
    omega_wheel = speed / eng.tyre_radius_m
    lo, hi, feasible = bands(eng, np.array([omega_wheel]), np.array([speed]), tol,
                             np.array([accel]), np.array([released]))
    row_lo, row_hi, row_feasible = band_row(eng, omega_wheel, speed, tol, accel,
                                            released=released)
    assert row_lo == lo[0].tolist() and row_hi == hi[0].tolist()
    assert row_feasible == sum(1 << g for g, ok in enumerate(feasible[0].tolist()) if ok)
    assert band_row(eng, omega_wheel, speed, tol, accel, eng.overall_ratios, released) == (
        row_lo, row_hi, row_feasible)
    if converter and released:  # open lock-up: from idle up to the slip band, any speed
        plain = bands(eng, np.array([omega_wheel]), np.array([speed]), tol, np.array([accel]))
        assert (lo[0] <= plain[0][0]).all() and (hi[0] >= plain[1][0]).all()
        assert (lo[0] <= eng.idle_speed_radps - tol).all()
    inside = (engine >= lo[0]) & (engine <= hi[0]) & feasible[0]
    expected = sum(1 << g for g, ok in enumerate(inside.tolist()) if ok)
    assert fit_bits(engine, row_lo, row_hi, row_feasible) == expected
