"""`simdat ids eval`: read a log, calibrate or load a model, detect, score per frame.

The training frames (before ``--train-until``, or the injection onset from ``--labels``) are
never scored, also with ``--model``; their count is printed. ``--json`` prints per rule TP,
FP, TPR, FPR, precision, latency, alerts, alert events and frames scored; without labels the
alerts and alert events per rule and per minute.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from simdat_ids.cli.errors import add_debug_alias
from simdat_ids.cli.log_options import add_channel
from simdat_ids.detection.model import Model
from simdat_ids.detection.profile import load_profile
from simdat_ids.errors import InputError
from simdat_ids.evaluation.log_eval import evaluate_log
from simdat_ids.evaluation.log_reader import read_log
from simdat_ids.evaluation.scoring import road_attack
from simdat_vehicle.outputs import check_outputs


def add_subparser(subparsers: Any) -> argparse.ArgumentParser:
    """Register simdat ids eval."""
    parser = subparsers.add_parser(
        'eval', help='score the IDS per frame on a CAN log',
        description='Read LOG, train on its benign start (or load --model), detect and score.',
    )
    parser.add_argument('log', metavar='LOG', help='candump -l, asc, blf, csv or trc log')
    parser.add_argument('--profile', required=True, help='vehicle profile YAML')
    parser.add_argument('--labels', help='ROAD metadata.json with the injection of LOG')
    parser.add_argument('--model', help='calibrated model JSON (skips training)')
    parser.add_argument('--train-until', type=float, metavar='SECONDS',
                        help='train on frames before this time from the first frame '
                             '(default: injection onset from --labels)')
    parser.add_argument('--save-model', metavar='PATH', help='write the calibrated model')
    add_channel(parser)
    parser.add_argument('--json', action='store_true',
                        help='print the figures per rule as one JSON document')
    add_debug_alias(parser)
    parser.set_defaults(handler=run)
    return parser


def _fmt(x: float | None, spec: str) -> str:
    return '-' if x is None or math.isnan(x) else format(x, spec)


def run(args: argparse.Namespace) -> int:
    """Handler of `simdat ids eval`; bad input raises an IdsError (the CLI prints one line)."""
    if args.train_until is not None and not (math.isfinite(args.train_until)
                                             and args.train_until > 0.0):
        raise InputError(f'--train-until: must be a finite number of seconds > 0, got '
                         f'{args.train_until}')
    if args.save_model:
        inputs = [('LOG', args.log), ('--profile', args.profile), ('--labels', args.labels),
                  ('--model', args.model)]
        check_outputs([('--save-model', Path(args.save_model))],
                      [(name, Path(path)) for name, path in inputs if path])
    profile = load_profile(args.profile)
    batch, report = read_log(args.log, args.channel)
    say = (lambda *a, **k: None) if args.json else print
    say(f'read: {report.summary()}')
    if len(batch) == 0:
        raise InputError(f'{args.log}: no frames to analyse')
    attack = road_attack(args.labels, args.log) if args.labels else None
    train_until = args.train_until
    if train_until is None and attack is not None:
        train_until = attack.interval_s[0]
    model = None
    source = ''
    if args.model:
        model = Model.load(args.model)
        source = f'{args.model} (trained on {model.provenance.source or "memory"})'
    elif train_until is None:
        raise InputError('give --model, --labels or --train-until to train on')
    result, model = evaluate_log(batch, report, profile, model, attack, train_until, source)
    say(f'model: {result.model_source}; training frames {result.training_frames} (not '
        f'scored), scored {result.frames_scored} frames ({result.scored_minutes:.3f} min)')
    if args.save_model:
        model.save(args.save_model)
        say(f'model saved: {args.save_model}')
    if args.json:
        print(json.dumps(result.to_json(), indent=1, sort_keys=True))
        return 0
    if attack is None:
        print(f'{"rule":<12} {"alerts":>7} {"events":>7} {"alerts/min":>10} {"events/min":>10}')
        for r in result.rules:
            pm = r.per_minute(result.scored_minutes)
            print(f'{r.rule:<12} {r.alerts:>7} {r.alert_events:>7}'
                  f' {_fmt(pm["alerts_per_min"], ".1f"):>10}'
                  f' {_fmt(pm["alert_events_per_min"], ".2f"):>10}')
        return 0
    print(f'attack: {attack.name} interval {attack.interval_s[0]:.3f}-{attack.interval_s[1]:.3f} s'
          f', positives {result.positives}, negatives {result.negatives}')
    print(f'{"rule":<12} {"TPR":>7} {"FPR":>8} {"precision":>9} {"latency_s":>9}'
          f' {"TP":>6} {"FP":>6} {"events":>6} {"false":>6}')
    for r in result.rules:
        print(f'{r.rule:<12} {_fmt(r.tpr, ".4f"):>7} {_fmt(r.fpr, ".5f"):>8}'
              f' {_fmt(r.precision, ".4f"):>9} {_fmt(r.latency_s, ".4f"):>9}'
              f' {r.true_positives:>6} {r.false_positives:>6} {r.alert_events:>6}'
              f' {r.false_alert_events:>6}')
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """``simdat ids`` standalone (argv starts with ``eval``), with its error handling."""
    from simdat_ids.cli import main as ids_main

    return ids_main(argv)


if __name__ == '__main__':
    sys.exit(main())
