"""The RAV4 2018 preset: torque converter with lock-up, U760E shift schedule, no hunting."""

import math

import numpy as np
import pytest

from simdat_vehicle.powertrain import cycle_drive
from simdat_vehicle.powertrain import drive_cycle as dc
from simdat_vehicle.powertrain import model as pt
from simdat_vehicle.powertrain import torque_converter as tcm
from simdat_vehicle.powertrain import transmission as tx
from simdat_vehicle.vehicle_params import PRESETS, RPM_TO_RADPS, load_vehicle_params

VEHICLE = load_vehicle_params(PRESETS['rav4_2018_2.5'])
PARAMS = pt.make_params(VEHICLE)
TRANS, TC = VEHICLE.transmission, VEHICLE.torque_converter
DT = 0.02
WLTC = cycle_drive.drive(PARAMS, dc.WLTC_CLASS3B, DT)
NEDC = cycle_drive.drive(PARAMS, dc.NEDC, DT)


def test_preset_is_a_converter_automatic_on_the_toyota_dbc():
    assert TC is not None and VEHICLE.launch is None
    assert TRANS.shift_schedule is not None and TRANS.cost_selection is None
    assert TRANS.gear_ratios == (3.300, 1.900, 1.420, 1.000, 0.713, 0.608)
    assert VEHICLE.can.dbc == 'toyota_new_mc_pt.dbc'


def test_stall_point_matches_the_service_data():
    # Toyota: engine stall speed in D 2330..2930 rpm at full throttle.
    full_load = max(VEHICLE.engine.full_load_torque_nm)
    lo = tcm.solve(TC, 0.0, 0.9 * 200.0 * TC.torque_ratio[0])
    hi = tcm.solve(TC, 0.0, full_load * TC.torque_ratio[0])
    assert 2330.0 <= lo.pump_speed_radps / RPM_TO_RADPS <= hi.pump_speed_radps / RPM_TO_RADPS
    assert hi.pump_speed_radps / RPM_TO_RADPS <= 2930.0
    assert lo.speed_ratio == 0.0


def test_converter_solution_passes_the_torque():
    for turbine_rpm, torque in ((800.0, 150.0), (1500.0, 250.0), (2500.0, 120.0)):
        point = tcm.solve(TC, turbine_rpm * RPM_TO_RADPS, torque)
        assert 0.0 < point.speed_ratio < 1.0
        passed = tcm.torque_ratio(TC, point.speed_ratio) * tcm.pump_torque_nm(
            TC, point.pump_speed_radps, point.speed_ratio)
        assert passed == pytest.approx(torque, rel=1e-6)
        assert point.pump_torque_nm <= torque  # multiplication below the coupling point


def _arrays(run):
    outs = run.outputs
    rpm = np.array([o.engine_speed_radps for o in outs]) / RPM_TO_RADPS
    slip = np.array([o.converter_slip for o in outs])
    shifting = np.array([o.shift_in_progress for o in outs])
    kin = np.array([o.wheel_speed_radps * TRANS.overall_ratio(o.gear) for o in outs])
    return rpm, slip, shifting, kin / RPM_TO_RADPS


@pytest.mark.parametrize('run', [WLTC, NEDC], ids=['wltc', 'nedc'])
def test_rpm_against_speed_per_gear_and_slip_below_lockup(run):
    rpm, slip, shifting, kin = _arrays(run)
    speed_kmh = run.speed_mps * 3.6
    assert rpm.min() >= VEHICLE.engine.idle_speed_rpm - 1e-9
    assert rpm.max() < VEHICLE.engine.max_speed_rpm
    steady = ~shifting & (run.speed_mps > 1.0)
    locked = steady & (slip == 0.0) & (rpm > kin - 1e-6)
    # Locked (or coupled): engine speed = speed x overall ratio of the gear, 1st..6th.
    # (within the few rpm of the shuffle oscillation that rings after a shift).
    np.testing.assert_allclose(rpm[locked], kin[locked], rtol=0.01)
    # Lock-up only from 3rd up and above the lock-up off speed; below it the converter slips
    # under traction, the engine above the turbine.
    low = steady & (speed_kmh < TC.lockup_off_speed_kmh) & (rpm > kin + 1.0)
    assert low.sum() > 1000
    assert np.all((slip[low] > 0.0) & (slip[low] < 1.0))
    # In 6th on the accelerator the lock-up is closed: rpm per km/h is the kinematic 20.0
    # (once a re-apply's controlled slip is over). Off it (coasting, braking) lock-up is open
    # [TOY-ECT]: the wheels drive the engine through the converter, below the turbine, and
    # never below idle.
    throttle = np.array([o.throttle for o in run.outputs])
    sixth = steady & (run.gear == 6)

    def held_s(mask: np.ndarray) -> np.ndarray:  # how long ``mask`` has held at each tick [s]
        k = np.arange(mask.shape[0])
        breaks = np.flatnonzero(~mask)
        last = breaks[np.maximum(np.searchsorted(breaks, k, side='right') - 1, 0)]
        return np.where(mask, (k - np.where(k >= breaks[0], last, -1)) * DT, 0.0) \
            if breaks.shape[0] else k * DT

    settle_s = TC.lockup_engagement_s + 5 * TC.slip_time_constant_s
    on = sixth & (held_s(throttle > 0.0) > settle_s)
    assert on.sum() > 100
    assert np.allclose(rpm[on] / speed_kmh[on], 20.0, atol=0.05)
    settled_off = 5 * TC.slip_time_constant_s  # the open converter's settling, also after a shift
    off = (sixth & (held_s(throttle <= 0.0) > settled_off)
           & (held_s(~shifting) > settled_off))
    assert off.sum() > 20
    assert np.all(rpm[off] < kin[off] + 1e-6)
    assert np.all(rpm[off] >= VEHICLE.engine.idle_speed_rpm - 1e-9)


def test_wltc_no_hunting_and_every_gear():
    stats = cycle_drive.shift_statistics(WLTC)
    assert len(stats.reversals) == stats.kick_down_reversals, stats.reversals
    assert set(WLTC.gear) == set(range(1, 7))
    # A 6-speed automatic on the WLTC: between the WLTP tool's 123 for the Golf's 7-speed
    # manual-like shifting and the 232 hunting changes of the ungoverned gearbox.
    assert 100 <= stats.changes <= 232, stats


def test_schedule_lines_have_hysteresis():
    emap = PARAMS.engine_map
    r = VEHICLE.body.tyre_rolling_radius_m

    def sweep(speeds, gear):
        gears = []
        for v in speeds:
            gear = tx.scheduled_gear(TRANS, emap, v, v / r, 300.0, 0.3, gear)[0]
            gears.append(gear)
        return np.array(gears)

    speeds = np.linspace(1.0, 30.0, 600)
    up = sweep(speeds, 1)
    down = sweep(speeds[::-1], int(up[-1]))[::-1]
    assert up[-1] == 6 and down[0] == 1
    for g in range(1, 6):  # each upshift happens at a higher speed than the downshift back
        assert speeds[np.argmax(up > g)] > speeds[np.argmax(down > g)]


def test_determinism():
    again = cycle_drive.drive(PARAMS, dc.NEDC, DT)
    assert repr(again.outputs) == repr(NEDC.outputs)
    assert not math.isnan(sum(o.fuel_rate_kgps for o in NEDC.outputs))


def test_lockup_closes_as_a_controlled_slip():
    # Cruising at 60 km/h (above the lock-up line) with the engine 100 rad/s above the
    # turbine, lock-up open: it closes, and the slip speed falls linearly to 0 over
    # lockup_engagement_s, not in one tick.
    speed = 60.0 / 3.6
    state = pt.initial_state(PARAMS, speed)
    gear = state.transmission.gear
    kin = speed / VEHICLE.body.tyre_rolling_radius_m * TRANS.overall_ratio(gear)
    state = pt.PowertrainModelState(state.transmission, kin + 100.0)
    ticks = round(TC.lockup_engagement_s / DT)
    slip_speeds = []
    for k in range(ticks + 3):
        state, out = pt.step(PARAMS, state, pt.PowertrainInputs(speed, 0.0, tick=k), DT)
        assert state.lockup_engaged and out.gear == gear and not out.shift_in_progress
        slip_speeds.append(state.base_engine_speed_radps - kin)
    expected = [100.0 * max(1.0 - (k + 1) / ticks, 0.0) for k in range(ticks + 3)]
    np.testing.assert_allclose(slip_speeds, expected, atol=1e-9)
    assert slip_speeds[ticks - 2] > 0.0 and slip_speeds[ticks - 1] == 0.0


@pytest.mark.parametrize('run', [WLTC, NEDC], ids=['wltc', 'nedc'])
def test_no_tick_outside_a_shift_needs_more_torque_than_the_engine_has(run):
    # J dw/dt of the engine between ticks. Out of a shift (in one, the shifting clutches
    # absorb the speed change) it stays within the engine's peak torque: lock-up closing
    # at once dropped the engine up to 1710 rpm in a tick (2241 Nm on rav4_scenario.yaml).
    speed = np.array([o.engine_speed_radps for o in run.outputs])
    shifting = np.array([o.shift_in_progress for o in run.outputs])
    torque = VEHICLE.engine.inertia_kgm2 * np.abs(np.diff(speed)) / DT
    assert torque[~shifting[1:]].max() <= max(VEHICLE.engine.full_load_torque_nm)


def test_closing_lockup_couples_when_a_shift_carries_the_turbine_past_the_engine():
    # The clutch only pulls the engine towards the turbine: a downshift that raises the
    # turbine above the engine mid-engagement couples it (the engine never trails the turbine
    # under the closed lock-up), and no tick moves the engine by more than the turbine's own
    # change plus the bound's fall.
    speed = 60.0 / 3.6
    state = pt.initial_state(PARAMS, speed)
    turbine = 300.0
    state = pt.PowertrainModelState(state.transmission, turbine + 50.0)
    fall = 50.0 * DT / TC.lockup_engagement_s
    for k in range(40):
        previous = state.base_engine_speed_radps
        step = 0.0 if k < 5 else 8.0  # rad/s per tick once the "shift" moves the turbine
        turbine += step
        speed_radps, left, bound = pt._engaging_speed_radps(
            TC.lockup_engagement_s, state, turbine, DT)
        assert speed_radps >= turbine - 1e-9
        assert abs(speed_radps - previous) <= step + fall + 1e-9
        state = pt.PowertrainModelState(state.transmission, speed_radps, True, left, bound)
    assert state.base_engine_speed_radps == turbine and state.lockup_slip_bound_radps == 0.0


@pytest.mark.parametrize('release', [True, False])
def test_brake_and_closed_throttle_open_the_lockup_only_with_the_switch(release):
    """Cruising at 90 km/h in a locked gear: the stop light switch (brake_active) opens the
    lock-up at the next tick with torque_converter.lockup_release_off_pedal [TOY-ECT], and a
    closed throttle (coasting) the tick after; without the switch both keep it closed."""
    vehicle = VEHICLE.model_copy(update={'torque_converter': TC.model_copy(
        update={'lockup_release_off_pedal': release})})
    params = pt.make_params(vehicle)
    speed = 25.0
    state = pt.initial_state(params, speed)
    for k in range(200):  # settle on the pedal (steady cruise): lock-up closed
        state, _ = pt.step(params, state, pt.PowertrainInputs(speed, 0.0, tick=k), DT)
    assert state.lockup_engaged and state.transmission.gear >= TC.lockup_min_gear
    braked, _ = pt.step(params, state, pt.PowertrainInputs(speed, -1.0, brake_active=True,
                                                           tick=200), DT)
    assert braked.lockup_engaged is not release
    coast = state
    for k in range(2):  # off the pedal, no brake: the throttle closes, then lock-up opens
        coast, out = pt.step(params, coast, pt.PowertrainInputs(speed, -0.5, tick=201 + k), DT)
    assert out.throttle <= 0.0
    assert coast.lockup_engaged is not release
