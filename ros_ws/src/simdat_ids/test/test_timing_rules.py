"""Clock-offset periodicity, tail thresholds, the fit: section and alert events."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from simdat_ids.detection.alerts import RULE_PERIODICITY, AlertBuilder
from simdat_ids.detection.events import alert_events
from simdat_ids.detection.fit_settings import FitSettings, parse_fit
from simdat_ids.detection.frames import FrameBatch
from simdat_ids.detection.profile import load_profile
from simdat_ids.errors import ProfileError
from simdat_ids.rules import clock_offset
from simdat_ids.rules.features import Features
from simdat_ids.rules.thresholds import tail_threshold

PROFILE = replace(load_profile(Path(__file__).resolve().parents[1] / 'simdat_ids' / 'config'
                               / 'road_profile.yaml'))


def ecu(seed: int, period_s: float, duration_s: float, skew_ppm: float = 0.0,
        jitter_s: float = 5e-4, arbitration_id: int = 0x100) -> FrameBatch:
    """One periodic id on its own clock: t_k = k T (1 + skew) + |N(0, jitter)|."""
    rng = np.random.Generator(np.random.PCG64(seed))
    k = np.arange(int(duration_s / period_s))
    t_s = k * period_s * (1 + skew_ppm * 1e-6) + np.abs(rng.normal(0, jitter_s, k.shape[0]))
    t_ns = np.sort(np.rint(t_s * 1e9).astype(np.int64)) + 1_000_000_000
    return FrameBatch.from_arrays(t_ns, np.full(k.shape[0], arbitration_id),
                                  np.zeros((k.shape[0], 8), np.uint8))


def merged(*batches: FrameBatch) -> tuple[FrameBatch, np.ndarray]:
    """Frames of all batches in time order, and which batch each came from."""
    batch = FrameBatch.concat(list(batches))
    source = np.concatenate([np.full(len(b), i) for i, b in enumerate(batches)])
    order = np.argsort(batch.time_ns, kind='stable')
    return batch.take(order), source[order]


def flagged(batch: FrameBatch, model: clock_offset.ClockOffsetModel) -> np.ndarray:
    cols = clock_offset.check(Features.of(batch), model)
    hit = np.zeros(len(batch), bool)
    hit[cols.frame_index] = True
    return hit


def test_benign_ecu_with_skew_raises_nothing_over_a_long_drive() -> None:
    train = ecu(1, 0.01, 5.0, skew_ppm=80)
    model = clock_offset.calibrate(Features.of(train), PROFILE)
    assert model.periodic.tolist() == [True]
    assert model.period_s[0] == pytest.approx(0.01 * (1 + 80e-6), rel=1e-5)
    # 10 minutes of the same ECU (other jitter draws): the grid follows the clock.
    drive = ecu(2, 0.01, 600.0, skew_ppm=80)
    assert not flagged(drive, model).any()


def test_skew_drift_beyond_the_tolerance_is_followed_not_alerted() -> None:
    # Trained at 0 ppm, driven at 200 ppm: 2 us per frame, 0.1 ms per 0.5 s block.
    model = clock_offset.calibrate(Features.of(ecu(3, 0.01, 5.0)), PROFILE)
    assert not flagged(ecu(4, 0.01, 120.0, skew_ppm=200), model).any()


def test_injected_frames_are_flagged_and_the_genuine_ones_stay_quiet() -> None:
    model = clock_offset.calibrate(Features.of(ecu(5, 0.01, 5.0)), PROFILE)
    genuine = ecu(6, 0.01, 20.0)
    rng = np.random.Generator(np.random.PCG64(7))
    # An attacker doubling the id's rate at half-period offsets, 5-15 s.
    t_inj = genuine.time_ns[500:1500] + 5_000_000 + rng.integers(-500_000, 500_000, 1000)
    attack = FrameBatch.from_arrays(t_inj, np.full(1000, 0x100), np.zeros((1000, 8), np.uint8))
    batch, source = merged(genuine, attack)
    hit = flagged(batch, model)
    assert hit[source == 1].all()
    assert not hit[source == 0].any()


def test_masquerade_on_another_clock_drifts_off_the_grid() -> None:
    model = clock_offset.calibrate(Features.of(ecu(8, 0.02, 5.0)), PROFILE)
    # The genuine ECU is silenced; an attacker sends the id at a 1 % faster period: after
    # a quarter period of drift (500 frames... no: 0.2 ms per frame, 5 ms after 25 frames)
    # it is off the grid, then the grid is re-acquired on it (a schedule jump).
    fake = ecu(9, 0.0198, 2.0)
    hit = flagged(fake, model)
    assert hit.any() and hit.sum() < len(fake)


TRACKING = replace(PROFILE, fit=replace(PROFILE.fit, jitter_tracking=True))


def test_jitter_tracking_widens_on_a_noisier_day_and_never_narrows() -> None:
    fixed = clock_offset.calibrate(Features.of(ecu(20, 0.01, 5.0)), PROFILE)
    tracking = clock_offset.calibrate(Features.of(ecu(20, 0.01, 5.0)), TRACKING)
    assert fixed.offset_scale_s is None
    assert tracking.offset_scale_s is not None and np.isfinite(tracking.offset_scale_s).all()
    # The same ECU, another day: four times the jitter. Fixed tolerances alert on a share of
    # its frames; tracked ones on few, once the window has seen the new jitter.
    noisy = ecu(21, 0.01, 30.0, jitter_s=2e-3)
    assert flagged(noisy, fixed).sum() > 10 * max(1, flagged(noisy, tracking).sum())
    # A quieter day: the tolerances stay the trained ones, injections are flagged as before.
    quiet = ecu(22, 0.01, 20.0, jitter_s=1e-4)
    rng = np.random.Generator(np.random.PCG64(23))
    t_inj = quiet.time_ns[500:1500:10] + 5_000_000 + rng.integers(-500_000, 500_000, 100)
    attack = FrameBatch.from_arrays(t_inj, np.full(100, 0x100), np.zeros((100, 8), np.uint8))
    batch, source = merged(quiet, attack)
    tracker = clock_offset.GridTracker(tracking)
    feat = Features.of(batch)
    clock_offset.grid_tracker_alerts(tracker, feat, 0, 0, finish=True)
    assert tracker._early.tolist() == tracking.early_tol_s.tolist()
    assert tracker._late.tolist() == tracking.late_tol_s.tolist()
    assert (flagged(batch, tracking) == flagged(batch, fixed)).all()
    assert flagged(batch, tracking)[source == 1].all()


def test_unknown_ids_are_flagged() -> None:
    model = clock_offset.calibrate(Features.of(ecu(10, 0.01, 5.0)), PROFILE)
    batch = ecu(11, 0.01, 1.0, arbitration_id=0x7AB)
    cols = clock_offset.check(Features.of(batch), model)
    assert cols.rule == RULE_PERIODICITY and len(cols) == len(batch)
    assert cols.details == ('unknown id',)


def test_tail_threshold_is_above_the_training_max_and_grows_with_the_tail() -> None:
    rng = np.random.Generator(np.random.PCG64(12))
    x = rng.exponential(1.0, 5000)
    thr = tail_threshold(x, 1e-6, 0.1, 0.0)
    # Exponential(1): P(X > t) = exp(-t), so the 1e-6 threshold is ln(1e6) = 13.8.
    assert thr == pytest.approx(np.log(1e6), rel=0.1) and thr > x.max()
    assert tail_threshold(x, 1e-3, 0.1, 0.0) < thr
    assert tail_threshold(np.zeros(100), 1e-6, 0.1, 0.25) == 0.25
    assert tail_threshold(np.array([np.nan]), 1e-6, 0.1, 0.5) == 0.5


def test_tail_confidence_margin_shrinks_as_the_training_set_grows() -> None:
    # fit.tail_confidence: the tail's scale at its upper confidence bound (chi-square with 2n
    # degrees of freedom for n exponential excesses); off (0) in the shipped profiles.
    rng = np.random.Generator(np.random.PCG64(13))
    short, long = rng.exponential(1.0, 100), rng.exponential(1.0, 100_000)
    for x in (short, long):
        assert tail_threshold(x, 1e-6, 0.1, 0.0, 0.95) > tail_threshold(x, 1e-6, 0.1, 0.0)
    margin = [tail_threshold(x, 1e-6, 0.1, 0.0, 0.95) / tail_threshold(x, 1e-6, 0.1, 0.0)
              for x in (short, long)]
    assert margin[0] > 1.3 and margin[1] < 1.05
    assert PROFILE.fit.tail_confidence == 0.0
    with pytest.raises(ProfileError, match=r'fit.tail_confidence must be in \[0, 1\)'):
        parse_fit({'tail_confidence': 1.0}, 'p.yaml')
    assert parse_fit({'clock_drift': True}, 'p.yaml').clock_drift
    with pytest.raises(ProfileError, match=r'fit.clock_drift must be bool'):
        parse_fit({'clock_drift': 'yes'}, 'p.yaml')


def test_fit_section_defaults_and_one_line_errors() -> None:
    assert parse_fit(None, 'p.yaml') == FitSettings()
    assert not FitSettings().tail and PROFILE.fit.tail
    assert PROFILE.fit.periodicity == 'clock_offset'
    with pytest.raises(ProfileError, match=r'p.yaml: fit.metod: unknown key'):
        parse_fit({'metod': 'tail'}, 'p.yaml')
    with pytest.raises(ProfileError, match=r"fit.method must be one of"):
        parse_fit({'method': 'p99'}, 'p.yaml')
    with pytest.raises(ProfileError, match=r'fit.false_alarm_per_frame must be float'):
        parse_fit({'false_alarm_per_frame': 'small'}, 'p.yaml')
    with pytest.raises(ProfileError, match=r'0 < false_alarm_per_frame < tail_fraction'):
        parse_fit({'false_alarm_per_frame': 0.5}, 'p.yaml')


def test_alert_events_merge_one_rule_on_one_id_with_hysteresis() -> None:
    t_ns = np.array([0, 1, 2, 3, 4, 5, 6]) * 400_000_000
    ids = np.array([1, 1, 2, 1, 1, 2, 1])
    builder = AlertBuilder(RULE_PERIODICITY)
    # Alerts on id 1 at 0, 0.4 s (one event), 1.6 s (a second: 1.2 s gap > 1 s); id 2 at 0.8 s.
    builder.add(np.array([0, 1, 2, 4]), np.ones(4), 0.0, 0, 'x')
    events = alert_events(builder.build(), t_ns, ids.astype(np.int64), 1.0)
    assert len(events) == 3
    assert events.key.tolist() == [1, 1, 2] and events.alerts.tolist() == [2, 1, 1]
    assert events.first_index.tolist() == [0, 4, 2] and events.last_index.tolist() == [1, 4, 2]
    label = np.zeros(7, bool)
    label[4] = True
    assert events.positive(label).tolist() == [False, True, False]
    only_late = np.arange(7) >= 2
    assert len(alert_events(builder.build(), t_ns, ids.astype(np.int64), 1.0, only_late)) == 2


def test_alert_events_of_a_slow_id_alerted_on_consecutive_frames_are_one() -> None:
    # Id 1 sends every 2 s (id 2 every 0.5 s in between): alerts on its frames 0, 1, 2 are
    # consecutive alerts of one id, one event although 2 s > the 1 s gap; after its clean
    # frame 3, the alert on frame 4 starts a second event.
    t_s = np.arange(0, 10.01, 0.5)
    ids = np.where(np.isclose(t_s % 2.0, 0.0), 1, 2).astype(np.int64)
    t_ns = np.rint(t_s * 1e9).astype(np.int64)
    slow = np.nonzero(ids == 1)[0]
    builder = AlertBuilder(RULE_PERIODICITY)
    builder.add(slow[[0, 1, 2, 4]], np.ones(4), 0.0, 0, 'x')
    events = alert_events(builder.build(), t_ns, ids, 1.0)
    assert events.alerts.tolist() == [3, 1]
    assert events.first_index.tolist() == [slow[0], slow[4]]
    assert events.last_index.tolist() == [slow[2], slow[4]]


def test_a_second_frame_in_a_slot_is_flagged_not_its_genuine_neighbour() -> None:
    model = clock_offset.calibrate(Features.of(ecu(13, 0.02, 5.0, jitter_s=2e-4)), PROFILE)
    assert model.one_per_slot.tolist() == [True]
    genuine = ecu(14, 0.02, 10.0, jitter_s=2e-4)
    # Twenty frames 0.8 ms after a genuine one: mostly inside the late tolerance.
    t_inj = genuine.time_ns[100:300:10] + 800_000
    attack = FrameBatch.from_arrays(t_inj, np.full(20, 0x100), np.full((20, 8), 0xFF))
    batch, source = merged(genuine, attack)
    hit = flagged(batch, model)
    assert hit[source == 1].all() and not hit[source == 0].any()
    cols = clock_offset.check(Features.of(batch), model)
    details = [cols.details[c] for c in cols.detail_code.tolist()]
    # Most are within the late tolerance: the slot rule is what catches them.
    assert details.count('second frame in one clock slot [s]') > len(details) // 2
