"""Network identification on the ROAD captures (real vehicle); skipped when the data is absent.

Identified on each capture's benign start only (the frames before the injection interval),
checked on the capture's benign tail (the frames after the injection interval): a disjoint
stretch of traffic the identification never saw, judged by plain statistics of its own (the
median gap of each id against the identified period; the identified counter's advance from
frame to frame), so nothing fitted is checked against itself.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from simdat_ids.detection.frames import FrameBatch
from simdat_ids.evaluation.log_reader import read_log
from simdat_ids.evaluation.scoring import road_attack
from simdat_ids.identify.network import IdFinding, identify_network


def _road_dir() -> Path:
    return Path(__file__).resolve().parents[4].parent / 'shared' / 'data' / 'road'


ROAD = _road_dir()
CAPTURES = ('correlated_signal_attack_1', 'fuzzing_attack_1', 'reverse_light_off_attack_1')
pytestmark = pytest.mark.skipif(not (ROAD / 'metadata.json').exists(),
                                reason=f'ROAD data absent ({ROAD})')
MIN_TAIL_FRAMES = 10
PERIOD_TOLERANCE = 0.02
"""The tail's mean gap (first to last frame over the gaps) within 2 % of the identified period:
jitter moves it by two jitter widths over the whole tail, far less; a wrong period is off by a
whole multiple or more."""
MIN_SHARE = 0.97
"""Share of ids whose period must hold (measured: 214 of 217; the exceptions are ids with a
few dozen frames in the start and no steady schedule: 0x280, 0x30A, 0x419)."""


def _split(capture: str) -> tuple[FrameBatch, int, FrameBatch]:
    log = ROAD / f'{capture}.log'
    batch, report = read_log(log)
    attack = road_attack(ROAD / 'metadata.json', log.name)
    start = report.first_time_ns
    train_end = start + round(attack.interval_s[0] * 1e9)
    tail = batch.take(np.nonzero(batch.time_ns >= start + round(attack.interval_s[1] * 1e9))[0])
    return batch, train_end, tail


def _counter_share(f: IdFinding, data: np.ndarray, gaps_ns: np.ndarray) -> float:
    c = f.counter
    assert c is not None and f.timing.period_ns is not None
    d = data.astype(np.int64)
    if c.width <= 8:
        v = (d[:, c.start_bit // 8] >> (c.start_bit % 8)) & ((1 << c.width) - 1)
    else:
        low = c.start_bit // 8
        v = d[:, low] + (d[:, low - 1 if c.big_endian else low + 1] << 8)
    slots = np.maximum(1, np.rint(gaps_ns / f.timing.period_ns)).astype(np.int64)
    delta = (v[1:] - v[:-1]) % c.modulo
    ok = (delta == c.step) | (delta == (c.step * slots) % c.modulo)
    return float(np.mean(ok))


@pytest.mark.parametrize('capture', CAPTURES)
def test_periods_and_counters_hold_on_the_benign_tail(capture: str) -> None:
    batch, train_end, tail = _split(capture)
    found = identify_network(batch, train_end_ns=train_end)
    assert found.span.last_ns < train_end
    periods_ok, periods_checked, counters_ok, counters_checked = 0, 0, 0, 0
    bad = []
    for f in found.ids:
        rows = np.nonzero(tail.key == f.key)[0]
        if f.timing.period_ns is None or rows.shape[0] < MIN_TAIL_FRAMES:
            continue
        gaps = np.diff(tail.time_ns[rows])
        periods_checked += 1
        mean_gap = float(np.mean(gaps))
        error = mean_gap / f.timing.period_ns - 1.0
        if f.timing.send_type == 'mixed':
            error = max(error, 0.0)  # event frames on top of the grid only shorten the gaps
        if abs(error) <= PERIOD_TOLERANCE:
            periods_ok += 1
        else:
            bad.append(f'{f.label} ({f.span.frames} frames) period {f.timing.period_ns} ns, '
                       f'tail mean gap {mean_gap:.0f} ns')
        if f.counter is not None:
            counters_checked += 1
            share = _counter_share(f, tail.data[rows], gaps)
            if share >= 0.99:
                counters_ok += 1
            else:
                bad.append(f'{f.label} counter {share:.3f}')
    print(f'{capture}: periods {periods_ok}/{periods_checked}, counters '
          f'{counters_ok}/{counters_checked} hold on the tail; {bad}')
    assert periods_checked >= 50 and counters_checked >= 5
    assert periods_ok >= MIN_SHARE * periods_checked, bad
    assert counters_ok == counters_checked, bad
