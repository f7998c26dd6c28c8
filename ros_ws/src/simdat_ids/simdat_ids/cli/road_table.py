"""`simdat ids road-table`: the README's IDS-on-ROAD table, old and new rule sets side by side.

For every ``*.log`` attack capture of ROAD_DIR that its ``metadata.json`` describes, three
or four evaluations, each scored per frame after the injection onset only:

- paper: ``road_profile_paper.yaml`` (the previous rule set), trained on the capture's own
  benign start;
- new, own start: ``road_profile.yaml`` trained on the capture's own benign start;
- new, shipped model: ``road_model.json``, trained on the benign starts of the shared
  captures pooled (``simdat ids train ... --labels``; the README says how);
- new, benign captures (only when the folder has some: ``metadata.json`` entries without an
  injection, such as ROAD's ``train`` drive): ``road_profile.yaml`` trained on all of them
  pooled, never on the attack captures;
- with ``--identified``: the profile ``simdat identify LOG --profile road_profile.yaml
  --labels metadata.json`` writes (identified on the capture's benign start only), trained
  and scored like "new, own start".

Captures of the ``test`` and ``validation`` sections are scored alike. Prints markdown; on
standard error, one line per benign capture trained on, and a warning for each ``*.log`` the
metadata does not describe (left out). Run: ``simdat ids road-table ../shared/data/road``.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

from simdat_ids.cli.errors import add_debug_alias
from simdat_ids.cli.train import benign_start
from simdat_ids.detection.model import Model
from simdat_ids.detection.profile import Profile, load_profile
from simdat_ids.detection.training import calibrate_segments
from simdat_ids.errors import IdsError
from simdat_ids.evaluation.log_eval import LogEvaluation, evaluate_log
from simdat_ids.evaluation.log_reader import read_log
from simdat_ids.evaluation.scoring import road_captures

CONFIG = Path(__file__).resolve().parents[1] / 'config'


def add_subparser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``road-table`` under ``simdat ids``."""
    parser = subparsers.add_parser(
        'road-table', help='print the README table of the IDS on ROAD captures (markdown)',
        description='Evaluate the old and new rule sets on every ROAD capture of ROAD_DIR.')
    parser.add_argument('road_dir', metavar='ROAD_DIR',
                        help='folder with metadata.json and *.log captures')
    parser.add_argument('--profile', default=str(CONFIG / 'road_profile.yaml'))
    parser.add_argument('--paper-profile', default=str(CONFIG / 'road_profile_paper.yaml'))
    parser.add_argument('--model', default=str(CONFIG / 'road_model.json'))
    parser.add_argument('--identified', action='store_true',
                        help='add the rows of the profile simdat identify writes from each '
                             'capture\'s benign start (--profile as the skeleton)')
    add_debug_alias(parser)
    parser.set_defaults(handler=run)
    return parser


def evaluations(road_dir: Path, profile_path: str, paper_path: str, model_path: str,
                identified: bool = False) -> list[tuple[str, str, LogEvaluation]]:
    """(capture, rule set, evaluation) for every labelled capture of ``road_dir``."""
    captures = road_captures(road_dir)
    profile = load_profile(profile_path)
    paper = load_profile(paper_path)
    model = Model.load(model_path)
    benign = benign_model(road_dir, [log for log, attack in captures if attack is None],
                          profile)
    out = []
    for log, attack in captures:
        if attack is None:
            continue
        batch, report = read_log(log)
        rows: list[tuple[str, Profile, Model | None, str]] = [
            ('paper rules, own start', paper, None, ''),
            ('new rules, own start', profile, None, ''),
            ('new rules, shipped model', profile, model, Path(model_path).name),
        ]
        if benign is not None:
            rows.append(('new rules, benign captures', profile, benign, 'benign captures'))
        for name, prof, mod, source in rows:
            result, _ = evaluate_log(batch, report, prof, mod, attack, None, source)
            out.append((log.stem, name, result))
        if identified:
            from simdat_ids.identify.files import identified_profile

            prof = identified_profile(batch, report, Path(profile_path), attack.interval_s[0],
                                      road_dir / f'{log.stem}.identified.yaml')
            result, _ = evaluate_log(batch, report, prof, None, attack, None, '')
            out.append((log.stem, 'identified profile, own start', result))
    return out


def benign_model(road_dir: Path, logs: list[Path], profile: Profile) -> Model | None:
    """``profile`` calibrated on the benign captures ``logs`` of ``road_dir`` pooled (None
    without any); prints one line per capture."""
    if not logs:
        return None
    segments = [benign_start(log, road_dir / 'metadata.json', None) for log in logs]
    for seg in segments:
        span_s = (seg.frames.time_ns[-1] - seg.frames.time_ns[0]) * 1e-9
        print(f'benign capture (trained on, not scored): {Path(seg.source).name}, '
              f'{len(seg.frames)} frames, {span_s:.1f} s', file=sys.stderr)
    return calibrate_segments(segments, profile)


def _f(x: float | None, spec: str) -> str:
    return '–' if x is None or math.isnan(x) else format(x, spec)


def markdown(rows: list[tuple[str, str, LogEvaluation]]) -> str:
    """The table: per capture and rule set, all rules together and each rule's FPR."""
    lines = [
        '| capture | rule set | TPR | FPR | precision | latency [s] | FP | false events '
        '| FPR periodicity / range / burst / kinematic |',
        '|---|---|---|---|---|---|---|---|---|',
    ]
    last = ''
    for capture, name, ev in rows:
        overall = ev.rules[-1]
        per_rule = ' / '.join(_f(r.fpr, '.5f') for r in ev.rules[:-1])
        shown = capture if capture != last else ''
        last = capture
        lines.append(
            f'| {shown} | {name} | {_f(overall.tpr, ".4f")} | {_f(overall.fpr, ".5f")} '
            f'| {_f(overall.precision, ".3f")} | {_f(overall.latency_s, ".3f")} '
            f'| {overall.false_positives} | {overall.false_alert_events} | {per_rule} |')
    return '\n'.join(lines)


def run(args: argparse.Namespace) -> int:
    """Print the markdown table; bad input raises (the CLI prints one line)."""
    road_dir = Path(args.road_dir)
    if not (road_dir / 'metadata.json').is_file():
        raise IdsError(f'{road_dir}: no metadata.json (a ROAD capture folder)')
    print(markdown(evaluations(road_dir, args.profile, args.paper_profile, args.model,
                               args.identified)))
    return 0
