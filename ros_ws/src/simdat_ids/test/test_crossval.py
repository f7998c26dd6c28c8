"""Leave-one-capture-out on benign segments (evaluation/crossval.py, `simdat ids crossval`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from simdat_ids.detection.frames import FrameBatch
from simdat_ids.detection.profile import load_profile
from simdat_ids.detection.training import Segment
from simdat_ids.errors import InputError
from simdat_ids.evaluation.crossval import (
    leave_one_out,
    summary,
    with_injections,
    with_masquerades,
)

PROFILE = load_profile(Path(__file__).resolve().parents[1] / 'simdat_ids' / 'config'
                       / 'road_profile.yaml')


def capture(seed: int, duration_s: float = 20.0, extra_at_s: float | None = None) -> Segment:
    """Three periodic ECUs (10, 20, 50 ms) with 0.2 ms jitter; ``extra_at_s``: one extra
    frame of the 50 ms id half a period after its slot (a benign hiccup)."""
    rng = np.random.Generator(np.random.PCG64(seed))
    times, ids = [], []
    for ident, period in ((0x100, 0.01), (0x110, 0.02), (0x120, 0.05)):
        n = int(duration_s / period)
        t = np.arange(n) * period + np.abs(rng.normal(0, 2e-4, n)) + rng.uniform(0, period)
        times.append(np.rint(t * 1e9).astype(np.int64) + 1_000_000_000)
        ids.append(np.full(n, ident))
    if extra_at_s is not None:
        times.append(np.array([1_000_000_000 + round((extra_at_s + 0.025) * 1e9)]))
        ids.append(np.array([0x120]))
    t_all, id_all = np.concatenate(times), np.concatenate(ids)
    order = np.argsort(t_all, kind='stable')
    data = np.zeros((t_all.shape[0], 8), np.uint8)
    return Segment(FrameBatch.from_arrays(t_all[order], id_all[order], data), f'c{seed}',
                   f'{seed:064x}')


def test_every_alert_on_a_held_out_benign_segment_is_a_false_positive() -> None:
    clean = leave_one_out([capture(1), capture(2), capture(3)], PROFILE)
    assert [s.held_out for s in clean] == ['c1', 'c2', 'c3']
    assert clean[0].trained_on == ('c2', 'c3')
    assert all(s.false_positives['overall'] == 0 and not s.events for s in clean)
    hiccup = leave_one_out([capture(1), capture(2), capture(3, extra_at_s=10.0)], PROFILE)
    assert hiccup[0].false_events == clean[0].false_events  # c3 only in training there
    last = hiccup[2]
    assert last.false_positives['overall'] >= 1 and last.false_events['periodicity'] == 1
    event = last.events[0]
    assert event.arbitration_id == 0x120 and event.rule == 'periodicity'
    assert 9.9 < event.start_s < 10.2
    total = summary(hiccup)
    assert total['frames'] == sum(s.frames for s in hiccup) and total['false_events'] == 1
    assert total['false_events_per_10_min'] == pytest.approx(
        10 / sum(s.minutes for s in hiccup))


def test_one_capture_is_refused() -> None:
    with pytest.raises(InputError, match='at least 2 captures'):
        leave_one_out([capture(1)], PROFILE)


def test_replays_inserted_into_a_held_out_segment_are_counted_when_flagged() -> None:
    rng = np.random.Generator(np.random.PCG64(5))
    seg = capture(4)
    both, mask = with_injections(seg.frames, 30, rng)
    assert int(mask.sum()) == 30 and len(both) == len(seg.frames) + 30
    assert np.all(np.diff(both.time_ns) >= 0)
    # Each insertion repeats an existing frame of its id (same id, payload).
    assert set(both.arbitration_id[mask].tolist()) <= {0x100, 0x110, 0x120}
    splits = leave_one_out([capture(1), capture(2), capture(3)], PROFILE, inject=40, seed=7)
    again = leave_one_out([capture(1), capture(2), capture(3)], PROFILE, inject=40, seed=7)
    assert [(s.injected, s.injected_flagged) for s in splits] == [
        (s.injected, s.injected_flagged) for s in again]
    # Three strictly periodic ECUs: a replay lands in an occupied slot or off the grid.
    assert all(s.injected == 40 and s.injected_flagged >= 36 for s in splits)
    assert all(s.false_positives['overall'] == 0 for s in splits)  # counted without them
    total = summary(splits)
    assert total['injected'] == 120 and total['injection_tpr'] == pytest.approx(
        sum(s.injected_flagged for s in splits) / 120)


def test_a_masqueraded_id_moves_its_frames_of_one_window_by_a_third_of_its_period() -> None:
    seg = capture(4)
    moved_batch, moved, episodes = with_masquerades(seg.frames, 1,
                                                    np.random.Generator(np.random.PCG64(3)))
    assert len(episodes) == 1 and np.array_equal(np.nonzero(moved)[0], np.sort(episodes[0]))
    assert np.all(np.diff(moved_batch.time_ns) >= 0) and len(moved_batch) == len(seg.frames)
    ident = set(moved_batch.arbitration_id[moved].tolist())
    assert len(ident) == 1
    period_s = {0x100: 0.01, 0x110: 0.02, 0x120: 0.05}[ident.pop()]
    assert 0.9 / period_s <= moved.sum() <= 1.1 / period_s + 1  # one second of its frames
    splits = leave_one_out([capture(1), capture(2), capture(3)], PROFILE, masquerade=3)
    # Three strictly periodic ECUs each moved by a third of a period: every episode is seen.
    assert all(s.episodes == 3 and s.episodes_flagged == 3 for s in splits)
    assert all(0 < s.masqueraded_flagged <= s.masqueraded for s in splits)
    assert summary(splits)['masquerade_tpr'] > 0


def test_bad_input_is_one_line(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    from simdat_ids.cli import main as ids_main

    assert ids_main(['crossval', str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f'error: {tmp_path}: no metadata.json (a ROAD capture folder)']
    log = tmp_path / 'a.log'
    log.write_text('(1.000000) can0 123#00\n')
    assert ids_main(['crossval', str(log)]) == 2
    assert 'give a ROAD folder, or LOGs with --labels or --train-until' in capsys.readouterr().err
    assert ids_main(['crossval', str(tmp_path), '--inject', '-1']) == 2
    assert '--inject and --masquerade: must be >= 0' in capsys.readouterr().err
