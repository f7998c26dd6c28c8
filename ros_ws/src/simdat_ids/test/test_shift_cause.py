"""The shift cause (rules/shift_cause.py): the pedal-rise queues against a brute-force
definition, carried state, the fit explaining every training frame, the model file and the
profile keys."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from simdat_ids.detection.ids_client import packaged
from simdat_ids.detection.model import Model
from simdat_ids.detection.profile import EngineCoupling, Profile, load_profile
from simdat_ids.errors import ProfileError
from simdat_ids.rules import shift_cause
from simdat_ids.rules.shift_cause import PedalQueues, PedalRise, ShiftCauseModel

WINDOW_S = 0.5
SIMDAT_DBC = '{package: simdat_vehicle, path: dbc/simdat_vehicle.dbc}'


def _brute(t_ns: np.ndarray, v: np.ndarray, now_ns: int) -> float:
    """The largest rise of a sample within the window before now, each sample against the
    lowest value in the window before it."""
    w = int(WINDOW_S * 1e9)
    best = 0.0
    for i in np.nonzero((t_ns >= now_ns - w) & (t_ns <= now_ns))[0]:
        before = (t_ns >= t_ns[i] - w) & (t_ns <= t_ns[i])
        best = max(best, float(v[i] - v[before].min()))
    return best


def _walk(seed: int, n: int = 400) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.integers(5_000_000, 40_000_000, n))
    v = np.clip(np.cumsum(rng.normal(0.0, 2.0, n)), 0.0, 100.0).round(1)
    return t, v


@pytest.mark.parametrize('seed', [1, 2, 3])
def test_pedal_rise_equals_its_definition(seed: int) -> None:
    t, v = _walk(seed)
    rise = PedalRise(WINDOW_S, PedalQueues())
    for k in range(t.shape[0]):
        rise.push(int(t[k]), float(v[k]))
        assert rise.at(int(t[k])) == pytest.approx(_brute(t, v, int(t[k])))


def test_pedal_rise_state_carries_between_feeds() -> None:
    """Resumed from its state after every few samples, the queue gives what one pass does."""
    t, v = _walk(4)
    one = PedalRise(WINDOW_S, PedalQueues())
    state = PedalQueues()
    for k in range(t.shape[0]):
        one.push(int(t[k]), float(v[k]))
        part = PedalRise(WINDOW_S, state)
        part.push(int(t[k]), float(v[k]))
        part.push(int(t[k]), float(v[k]) + 50.0)  # a sample seen again (context) is ignored
        assert part.at(int(t[k])) == one.at(int(t[k]))
        state = part.state()


def _rav4_engine() -> tuple[Profile, EngineCoupling]:
    with pytest.warns(UserWarning, match='PCS_HUD'):
        profile = load_profile(packaged('rav4_profile.yaml'))
    assert profile.engine is not None and profile.engine.shift_cause is not None
    return profile, profile.engine


def test_fit_explains_every_training_frame() -> None:
    profile, eng = _rav4_engine()
    # (above the band, lowest line [rad/s], rises of GAS_PEDAL [%] and ETQREAL [Nm]): on the
    # line, the pedal wiggles by 1 % and the torque by 3 Nm (medians: the noise).
    on_line = [(False, 200.0, [1.0, 3.0])] * 5 + [(False, 200.0, [0.0, 0.0])] * 4
    downshifts = [(True, 100.0, [0.0, 1.0]), (True, 150.0, [0.5, 2.0]),  # calm: coasting
                  (True, 300.0, [40.0, 6.0]), (True, 320.0, [2.0, 30.0]),  # pressed
                  (True, 90.0, [0.0, 0.0])]
    frames = on_line + downshifts
    model = shift_cause.fit(profile, eng, frames, np.array([0.5, 2.0, np.inf]))
    assert model.noise == (1.0, 3.0)
    assert model.noise_radps == pytest.approx(2.0 * shift_cause.NOISE_MARGIN)
    # Calm frames raise the coasting limit above the prior (1200 rpm = 125.7 rad/s) to 150 x
    # 1.05; half the pressed frames' least strength (40 / 1 and 30 / 3) explains a downshift.
    assert model.coast_max_radps == pytest.approx(150.0 * shift_cause.COAST_MARGIN)
    assert model.min_strength == pytest.approx(5.0)
    for _above, line, rises in downshifts:
        assert model.strength(rises) >= model.min_strength or line <= model.coast_max_radps
    assert (model.downshift_frames, model.coasting_frames) == (5, 3)


def test_fit_without_downshifts_keeps_the_prior_and_the_floor() -> None:
    profile, eng = _rav4_engine()
    assert eng.shift_cause is not None
    model = shift_cause.fit(profile, eng, [], np.zeros(0))
    assert model.coast_max_radps == eng.shift_cause.coast_max_radps
    # Two LSB of each signal: GAS_PEDAL 0.5 %/bit, ETQREAL 1/32 Nm/bit.
    assert model.noise == (1.0, 0.0625) and model.min_strength == 1.0


def _model(cause: ShiftCauseModel | None) -> Model:
    shipped = Model.load(packaged('sim_model.json'))
    return replace(shipped, kinematic=replace(shipped.kinematic, shift_cause=cause))


def test_model_file_keeps_the_fitted_cause_and_omits_it_otherwise() -> None:
    cause = ShiftCauseModel((1.0, 1.4375), 63.8, 125.0, 5.6, 587, 0)
    raw = _model(cause).to_json_bytes()
    assert Model.from_json_bytes(raw).kinematic.shift_cause == cause
    assert b'shift_cause' not in _model(None).to_json_bytes()
    shipped = packaged('sim_model.json')
    assert _model(None).to_json_bytes() == Path(shipped).read_bytes()


@pytest.mark.parametrize('engine, message', [
    ('shift_cause: {demand: [EngineSpeed, ThrottlePosition], window_s: 1.0}',
     "kinematic.engine.shift_cause.demand[1]: signal 'ThrottlePosition' is not listed"),
    ('shift_cause: {demand: [EngineSpeed]}', 'kinematic.engine.shift_cause.window_s: '),
    ('shift_cause: {demand: [], window_s: 1.0}', 'kinematic.engine.shift_cause.demand: '),
    ('shift_cause: {demand: [EngineSpeed], window_s: 1.0, windw_s: 2}',
     'kinematic.engine.shift_cause.windw_s: unknown key'),
    ('shift_cause: {demand: [EngineSpeed], window_s: 1.0, auto_mode: {signal: GearActual, '
     'values: [0]}}', "shift_cause.auto_mode.signal: signal 'GearActual' is not listed"),
])
def test_profile_keys_refused_in_one_line(tmp_path: Path, engine: str, message: str) -> None:
    path = tmp_path / 'p.yaml'
    path.write_text(f'name: x\ndbc: {SIMDAT_DBC}\nsignals: [EngineSpeed, WheelSpeedFL]\n'
                    'kinematic:\n  engine: {engine_speed: EngineSpeed, wheel_speeds: '
                    f'[WheelSpeedFL], gear_ratios: {{1: 10.0}}, {engine}}}\n')
    with pytest.raises(ProfileError) as err:
        load_profile(path)
    assert message in str(err.value) and '\n' not in str(err.value)
