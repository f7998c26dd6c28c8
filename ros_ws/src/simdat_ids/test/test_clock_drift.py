"""Clock drift on the clock-offset grids: a masquerading ECU on another clock (issue 12).

After Cho & Shin (USENIX Security 2016): an attacker that silences an ECU and sends its
frames on the same period and phase stays on the grid the tracker follows, so no frame is
early, late or second in its slot; its clock's skew differs, so the grid's phase steps a
little every block. The CUSUM of those steps, in the id's trained sigma, alarms. The log's
own clock (a drift common to every id) and a benign drive on the trained ECUs do not.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from simdat_ids.detection.frames import FrameBatch
from simdat_ids.detection.profile import load_profile
from simdat_ids.detection.training import Segment, calibrate_segments
from simdat_ids.rules import clock_offset
from simdat_ids.rules.features import Features

PROFILE = load_profile(Path(__file__).resolve().parents[1] / 'simdat_ids' / 'config'
                       / 'road_profile.yaml')
DRIFT = 'clock drift vs trained grid [CUSUM sigma]'
IDS = (0x100, 0x110, 0x120, 0x130, 0x140)
PERIODS_S = (0.01, 0.02, 0.01, 0.05, 0.02)


def ecu_times(seed: int, period_s: float, duration_s: float, skew_ppm: float = 0.0,
              skew_from_s: float = np.inf) -> np.ndarray:
    """Frame times [ns]: t_k = k T + |N(0, 0.2 ms)|; from ``skew_from_s`` on the sender's clock
    runs ``skew_ppm`` fast or slow (its period is T (1 + skew))."""
    rng = np.random.Generator(np.random.PCG64(seed))
    nominal = np.arange(int(duration_s / period_s)) * period_s
    late = np.maximum(nominal - skew_from_s, 0.0)
    t_s = nominal + late * skew_ppm * 1e-6 + np.abs(rng.normal(0, 2e-4, nominal.shape[0]))
    return np.rint(t_s * 1e9).astype(np.int64) + 1_000_000_000


def bus(seed: int, duration_s: float, skews_ppm: dict[int, float] | None = None,
        skew_from_s: float = np.inf, common_ppm: float = 0.0) -> FrameBatch:
    """The five ECUs; ``skews_ppm`` per id from ``skew_from_s``; ``common_ppm`` the log's
    clock against all of them."""
    times, ids = [], []
    for k, (ident, period) in enumerate(zip(IDS, PERIODS_S, strict=True)):
        skew = (skews_ppm or {}).get(ident, 0.0)
        t = ecu_times(seed * 10 + k, period, duration_s, skew, skew_from_s)
        if common_ppm:
            t = 1_000_000_000 + np.rint((t - 1_000_000_000) * (1 + common_ppm * 1e-6)
                                        ).astype(np.int64)
        times.append(t)
        ids.append(np.full(t.shape[0], ident))
    t_all, id_all = np.concatenate(times), np.concatenate(ids)
    order = np.argsort(t_all, kind='stable')
    return FrameBatch.from_arrays(t_all[order], id_all[order],
                                  np.zeros((t_all.shape[0], 8), np.uint8))


@pytest.fixture(scope='module')
def model() -> clock_offset.ClockOffsetModel:
    return clock_offset.calibrate(Features.of(bus(1, 30.0)), PROFILE, drift=True)


def drift_alerts(batch: FrameBatch, model: clock_offset.ClockOffsetModel) -> np.ndarray:
    cols = clock_offset.check(Features.of(batch), model)
    if DRIFT not in cols.details:
        return np.zeros(0, np.int64)
    return cols.frame_index[cols.detail_code == cols.details.index(DRIFT)]


def test_every_trained_id_has_a_step_sigma(model: clock_offset.ClockOffsetModel) -> None:
    assert model.step_sigma_s is not None and model.step_mean_s is not None
    assert np.isfinite(model.step_sigma_s[model.periodic]).all()
    assert model.periodic.sum() == len(IDS)
    # Allowance 0.5 sigma, in-control run length 1e5 blocks: h ~ 9.65 sigma.
    assert clock_offset.DRIFT_H == pytest.approx(9.654, abs=0.01)


@pytest.mark.parametrize('skew_ppm', [200.0, -200.0])
def test_a_masquerading_ecu_on_another_clock_is_caught(
        model: clock_offset.ClockOffsetModel, skew_ppm: float) -> None:
    batch = bus(2, 30.0, {0x100: skew_ppm}, skew_from_s=10.0)
    rows = drift_alerts(batch, model)
    ids = batch.arbitration_id[rows]
    assert rows.shape[0] and set(ids.tolist()) == {0x100}
    t_s = (batch.time_ns[rows] - 1_000_000_000) * 1e-9
    masq = (batch.arbitration_id == 0x100) & (batch.time_ns >= 11_000_000_000)
    # Caught within a few blocks and on (nearly) every frame of the masquerader after that.
    assert t_s.min() < 13.0
    assert np.isin(np.flatnonzero(masq & (batch.time_ns >= 14_000_000_000)), rows).mean() > 0.99
    # No frame of the masquerader is early, late or a second one in its slot: only the
    # drift tells.
    cols = clock_offset.check(Features.of(batch), model)
    assert set(cols.details) <= {DRIFT}


@pytest.mark.parametrize('common_ppm', [0.0, 80.0])
def test_benign_drive_and_the_logs_own_clock_raise_no_drift_alarm(
        model: clock_offset.ClockOffsetModel, common_ppm: float) -> None:
    batch = bus(3, 120.0, common_ppm=common_ppm)
    assert drift_alerts(batch, model).shape[0] == 0


def test_train_keeps_the_drift_check_where_left_out_captures_agree() -> None:
    # fit.clock_drift: true; three benign captures of the five ECUs, the log clocks 0, +30
    # and -20 ppm against them: every id keeps the check (no alarm on a capture left out),
    # and the merged model catches the masquerade. Off (the shipped profiles): no statistics.
    on = replace(PROFILE, fit=replace(PROFILE.fit, clock_drift=True))
    segments = [Segment(bus(10 + k, 30.0, common_ppm=ppm), f'capture {k}', str(k))
                for k, ppm in enumerate((0.0, 30.0, -20.0))]
    model = calibrate_segments(segments, on).clock_offset
    assert model is not None and model.step_sigma_s is not None
    assert np.isfinite(model.step_sigma_s[model.periodic]).all()
    batch = bus(4, 30.0, {0x120: 150.0}, skew_from_s=10.0)
    rows = drift_alerts(batch, model)
    assert rows.shape[0] and set(batch.arbitration_id[rows].tolist()) == {0x120}
    assert drift_alerts(bus(5, 60.0), model).shape[0] == 0
    off = calibrate_segments(segments, PROFILE).clock_offset
    assert off is not None and off.step_sigma_s is None and not PROFILE.fit.clock_drift
