"""`simdat ids crossval` over candidate ``fit:`` settings: the selection run, training data only.

Each candidate is one ``--fit KEY=VALUE`` override of ``road_profile.yaml`` (and, last, the
code switch ``training.TOLERANCE_SPREAD_FACTOR``); for each, the
leave-one-capture-out splits on the ROAD benign starts (trained on two, run over the third's
start, never scored) give all splits' false positives, FPR and false alert events, and the
share of ``INJECT`` replayed frames per split that the detector flags and of the frames of
``MASQUERADE`` masqueraded ids per split (``simdat ids crossval --inject --masquerade``: the
detection side, without which any wider threshold would win). Prints one
line per candidate, the shipped setting first, then the wall and CPU time of the whole sweep
(the machine is shared: prefer the CPU figure). This is how a ``fit:`` change would be chosen
before any scored window is looked at (issue 12).

Run: bash -c '. tools/env.sh && python bench/crossval_sweep.py'
"""

from __future__ import annotations

import time
from typing import Any

from common import ROAD_PROFILE, road_benign_starts

from simdat_ids.cli.crossval import with_fit
from simdat_ids.detection import training
from simdat_ids.detection.profile import load_profile
from simdat_ids.evaluation.crossval import leave_one_out, summary

INJECT = 200
MASQUERADE = 20
CANDIDATES: tuple[tuple[str, ...], ...] = (
    (),
    ('tail_confidence=0.95',), ('tail_confidence=0.99',),
    ('tail_fraction=0.05',), ('tail_fraction=0.15',), ('tail_fraction=0.2',),
    ('tail_fraction=0.25',), ('tail_fraction=0.3',), ('tail_fraction=0.4',),
    ('false_alarm_per_frame=1.0e-7',), ('false_alarm_per_frame=1.0e-5',),
    ('offset_block_s=0.25',), ('offset_block_s=1.0',),
    ('clock_drift=true',), ('jitter_tracking=true',),
)
SPREAD_FACTORS = (1.0, 2.0)  # merged grid tolerances widened by the captures' spread


def main() -> int:
    """Print one line per candidate setting."""
    found = road_benign_starts()
    if found is None:
        return 1
    logs, segments = found
    base = load_profile(ROAD_PROFILE)
    t0, c0 = time.perf_counter(), time.process_time()
    for overrides in CANDIDATES:
        total = summary(leave_one_out(segments, with_fit(base, list(overrides)), INJECT,
                                      masquerade=MASQUERADE))
        _line(', '.join(overrides) or 'shipped road_profile.yaml', total)
    for factor in SPREAD_FACTORS:  # a code switch, not a fit: key (detection/training.py)
        training.TOLERANCE_SPREAD_FACTOR = factor
        total = summary(leave_one_out(segments, base, INJECT, masquerade=MASQUERADE))
        training.TOLERANCE_SPREAD_FACTOR = 0.0
        _line(f'tolerance spread factor {factor:g}', total)
    print(f'sweep: wall {time.perf_counter() - t0:.1f} s, CPU {time.process_time() - c0:.1f} s'
          f' ({len(CANDIDATES) + len(SPREAD_FACTORS)} candidates x {len(logs)} splits)')
    return 0


def _line(name: str, total: dict[str, Any]) -> None:
    print(f'{name:<30} FP {total["false_positives"]:>3} (FPR {total["fpr"]:.5f}), false '
          f'events {total["false_events"]:>2}; replays {total["injection_tpr"]:.4f}, '
          f'masqueraded frames {total["masquerade_tpr"]:.4f}')


if __name__ == '__main__':
    raise SystemExit(main())
