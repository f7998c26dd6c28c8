"""`simdat ids crossval`: leave one capture out on the benign training starts (no scored frame).

For every ``*.log`` capture of ROAD_DIR that its ``metadata.json`` describes, in any section
(or the LOGs given with ``--labels``/``--train-until``), the model is trained on the benign
starts of the other captures and run over the left-out capture's benign start (a benign
capture, such as ROAD's ``train`` drive, is all start); every alert there is a false positive
(evaluation/crossval.py). Prints per split the benign frames, minutes, false
positives and false alert events per rule, each false event, and all splits together.
``--fit KEY=VALUE`` overrides a key of the profile's ``fit:`` section, so a candidate setting
is compared on training data only; ``--inject N`` also inserts N replayed frames into each
left-out start and prints the share flagged (the detection side: false alarms alone favour
any wider threshold), ``--masquerade N`` moves N ids' frames of a 1 s window by a third of
their period. Run: ``simdat ids crossval ../shared/data/road``.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path
from typing import Any

from simdat_ids.cli.errors import add_debug_alias
from simdat_ids.cli.log_options import add_channel
from simdat_ids.cli.train import benign_start
from simdat_ids.detection.fit_settings import parse_fit
from simdat_ids.detection.profile import Profile, load_profile
from simdat_ids.errors import InputError
from simdat_ids.evaluation.crossval import leave_one_out, summary
from simdat_ids.evaluation.scoring import road_captures

CONFIG = Path(__file__).resolve().parents[1] / 'config'


def add_subparser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``crossval`` under ``simdat ids``."""
    parser = subparsers.add_parser(
        'crossval', help='leave-one-capture-out false alarms on the benign training starts',
        description='Train on the benign starts of all captures but one, run over the '
                    'left-out benign start (never scored); one split per capture.')
    parser.add_argument('inputs', nargs='+', metavar='ROAD_DIR|LOG',
                        help='a ROAD folder (metadata.json, *.log), or LOGs with --labels or '
                             '--train-until')
    parser.add_argument('--labels', help='ROAD metadata.json for LOGs')
    parser.add_argument('--train-until', type=float, metavar='SECONDS',
                        help='benign start of each LOG: before this time from its first frame')
    parser.add_argument('--profile', default=str(CONFIG / 'road_profile.yaml'))
    parser.add_argument('--fit', action='append', default=[], metavar='KEY=VALUE',
                        help='override a fit: key of the profile (YAML value), repeatable')
    parser.add_argument('--inject', type=int, default=0, metavar='N',
                        help='replayed frames inserted per left-out start (injection TPR)')
    parser.add_argument('--masquerade', type=int, default=0, metavar='N',
                        help='ids per left-out start whose frames of a 1 s window move by a '
                             'third of their period (masquerade TPR)')
    parser.add_argument('--seed', type=int, default=0, help='seed of the insertions')
    parser.add_argument('--json', action='store_true', help='one JSON document')
    add_channel(parser)
    add_debug_alias(parser)
    parser.set_defaults(handler=run)
    return parser


def with_fit(profile: Profile, overrides: list[str]) -> Profile:
    """The profile with ``KEY=VALUE`` fit overrides (parsed and checked like the YAML)."""
    import yaml

    if not overrides:
        return profile
    doc = dict(profile.fit.__dict__)
    for item in overrides:
        key, sep, value = item.partition('=')
        if not sep:
            raise InputError(f'--fit: expected KEY=VALUE, got {item!r}')
        doc[key.strip()] = yaml.safe_load(value)
    return replace(profile, fit=parse_fit(doc, '--fit'))


def run(args: argparse.Namespace) -> int:
    """Print the splits; bad input raises (the CLI prints one line)."""
    if args.inject < 0 or args.masquerade < 0:
        raise InputError(f'--inject and --masquerade: must be >= 0, got {args.inject} and '
                         f'{args.masquerade}')
    inputs = [Path(p) for p in args.inputs]
    labels: Path | None = Path(args.labels) if args.labels else None
    if len(inputs) == 1 and inputs[0].is_dir():
        labels = inputs[0] / 'metadata.json'
        if not labels.is_file():
            raise InputError(f'{inputs[0]}: no metadata.json (a ROAD capture folder)')
        # A benign capture's start is all of it.
        inputs = [log for log, _ in road_captures(inputs[0])]
    elif labels is None and args.train_until is None:
        raise InputError('give a ROAD folder, or LOGs with --labels or --train-until')
    profile = with_fit(load_profile(args.profile), args.fit)
    segments = [benign_start(p, labels if args.train_until is None else None,
                             args.train_until, args.channel) for p in inputs]
    splits = leave_one_out(segments, profile, args.inject, args.seed, args.masquerade)
    total = summary(splits)
    if args.json:
        print(json.dumps({'profile': args.profile, 'fit': profile.fit.__dict__,
                          'splits': [s.to_json() for s in splits], 'total': total},
                         indent=1, sort_keys=True))
        return 0
    rules = [r for r in splits[0].false_positives if r != 'overall'] + ['overall']
    print(f'fit: {profile.fit.__dict__}')
    print('| held out (benign start) | frames | min | ' + ' | '.join(
        f'{r} FP / ev' for r in rules) + ' |')
    print('|---|---|---|' + '---|' * len(rules))
    for s in splits:
        cells = ' | '.join(f'{s.false_positives[r]} / {s.false_events[r]}' for r in rules)
        print(f'| {Path(s.held_out).stem} | {s.frames} | {s.minutes:.3f} | {cells} |')
    print(f'all splits: {total["frames"]} frames, {total["minutes"]:.3f} min, FP '
          f'{total["false_positives"]} (FPR {total["fpr"]:.5f}), false events '
          f'{total["false_events"]} ({total["false_events_per_10_min"]:.1f} per 10 min)')
    if args.inject:
        per = ', '.join(f'{Path(s.held_out).stem} {s.injected_flagged}/{s.injected}'
                        for s in splits)
        print(f'injected replays flagged: {total["injected_flagged"]}/{total["injected"]} '
              f'(TPR {total["injection_tpr"]:.4f}; {per})')
    if args.masquerade:
        per = ', '.join(f'{Path(s.held_out).stem} {s.masqueraded_flagged}/{s.masqueraded}'
                        for s in splits)
        print(f'masqueraded frames flagged: {total["masqueraded_flagged"]}/'
              f'{total["masqueraded"]} (TPR {total["masquerade_tpr"]:.4f}; {per}); episodes '
              f'with an alert {total["episodes_flagged"]}/{total["episodes"]}')
    for s in splits:
        for e in s.events:
            print(f'  {Path(s.held_out).stem} {e.start_s:8.3f} s +{e.duration_s:.3f} s '
                  f'{e.rule:<11} 0x{e.arbitration_id:03X} {e.alerts:>4} alerts  {e.detail}')
    return 0
