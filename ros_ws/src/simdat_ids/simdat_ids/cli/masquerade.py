"""`simdat ids masquerade LOG --profile P --signal MSG.SIG --value V --start S --duration S`.

Writes a masquerade into a recorded benign drive (``attacks/log_masquerade.py``): the frames of
the signal's message inside the window carry ``--value`` (reached over ``--ramp-s`` from the
last genuine value), with their checksums computed again, every other bit and every time as
recorded. Writes the masqueraded log (candump -l, the frames the reader kept) and its labels, a
ROAD-style metadata.json whose entry marks the message's frames in the window, so that
``simdat ids eval OUT --profile P --labels OUT.labels.json`` trains on the benign start before
the window and scores the masquerade (TPR, latency from the window's start). Example, the
issue's RPM masquerade on a RAV4 drive:

  simdat ids masquerade drive.log --profile rav4_profile.yaml --signal ENGINE_RPM.RPM \\
      --value 6500 --start 40 --duration 5 --out drive_rpm.log
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

from simdat_ids.attacks.log_masquerade import Masquerade, masquerade
from simdat_ids.cli.errors import add_debug_alias
from simdat_ids.cli.log_options import add_channel
from simdat_ids.detection.profile import load_profile
from simdat_ids.errors import InputError
from simdat_ids.evaluation.log_reader import candump_text, read_log
from simdat_vehicle.outputs import check_outputs, write_bytes_atomic, write_text_atomic


def add_subparser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``simdat ids masquerade``."""
    parser = subparsers.add_parser(
        'masquerade', help='write a masquerade into a benign CAN log, with its labels',
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('log', metavar='LOG', help='candump -l, asc, blf, csv or trc log')
    parser.add_argument('--profile', required=True, help='vehicle profile YAML (the signal '
                                                         'layout and the checksums)')
    parser.add_argument('--signal', required=True, metavar='MESSAGE.SIGNAL',
                        help="a signal the profile names, e.g. ENGINE_RPM.RPM")
    parser.add_argument('--value', type=float, required=True,
                        help="the masquerading value, in the signal's unit")
    parser.add_argument('--start', type=float, required=True, metavar='S',
                        help='window start [s from the first line of LOG]')
    parser.add_argument('--duration', type=float, required=True, metavar='S',
                        help='window length [s]')
    parser.add_argument('--ramp-s', type=float, default=0.0, metavar='S',
                        help='reach --value over this time from the last genuine value '
                             '(default 0: at once)')
    parser.add_argument('--out', required=True, metavar='OUT.log', help='the masqueraded log')
    parser.add_argument('--labels-out', metavar='JSON',
                        help='its labels (default: OUT with .labels.json)')
    add_channel(parser)
    add_debug_alias(parser)
    parser.set_defaults(handler=run)
    return parser


def run(args: argparse.Namespace) -> int:
    """Handler of ``simdat ids masquerade``; bad input raises (the CLI prints one line)."""
    for name in ('value', 'start', 'duration', 'ramp_s'):
        if not math.isfinite(getattr(args, name)):
            raise InputError(f'--{name.replace("_", "-")}: must be a finite number, got '
                             f'{getattr(args, name)}')
    out = Path(args.out)
    labels = Path(args.labels_out) if args.labels_out else out.with_suffix('.labels.json')
    check_outputs([('--out', out), ('--labels-out', labels)],
                  [('LOG', Path(args.log)), ('--profile', Path(args.profile))])
    if out.resolve() == labels.resolve():
        raise InputError(f'--labels-out: {labels} is --out itself')
    profile = load_profile(args.profile)
    batch, report = read_log(args.log, args.channel)
    if args.channel is None and len(report.interfaces) > 1:
        names = ', '.join(name for name, _ in report.interfaces)
        raise InputError(f'{args.log}: frames of {len(report.interfaces)} interfaces ({names}): '
                         'a masquerade acts on one bus, choose it with --channel')
    if len(batch) == 0:
        raise InputError(f'{args.log}: no frames')
    start_ns = report.first_time_ns if report.first_time_ns >= 0 else int(batch.time_ns[0])
    attack = Masquerade(args.signal, args.value, args.start, args.duration, args.ramp_s)
    result = masquerade(batch, start_ns, profile, attack)
    # The one interface read ('' for python-can messages without a channel: can0).
    interface = args.channel or (report.interfaces[0][0] if report.interfaces else '') or 'can0'
    write_bytes_atomic(out, candump_text(result.batch, interface).encode())
    # Times in the labels count from the written log's first line (its first kept frame).
    first_ns = int(result.batch.time_ns[0])
    hit_ns = result.batch.time_ns[result.hit]
    spec = profile.signals[args.signal]
    frame_id = spec.frame_key & 0x1FFFFFFF
    change = (f'{args.signal} {result.start_value:g} -> {args.value:g}'
              f'{" " + spec.unit if spec.unit else ""} over {args.ramp_s:g} s')
    interval = [(result.window_ns[0] - first_ns) * 1e-9, (int(hit_ns[-1]) - first_ns) * 1e-9]
    entry = {
        'path': out.name,
        'description': f'masquerade by simdat ids masquerade: {change}, from '
                       f'{Path(args.log).name}',
        'injection_id': f'0x{frame_id:x}',
        'injection_data_str': 'X' * 16,   # every frame of the message in the window
        'injection_interval': interval,
        'modified': True,
    }
    write_text_atomic(labels, json.dumps({'test': {out.stem: entry}}, indent=1, sort_keys=True)
                      + '\n')
    print(f'masquerade: {change}, {int(result.hit.sum())} frames of 0x{frame_id:X} in '
          f'{interval[0]:.3f}..{interval[1]:.3f} s')
    print(f'wrote {out} ({len(result.batch)} frames) and {labels}; score it with: simdat ids '
          f'eval {out} --profile {args.profile} --labels {labels}')
    return 0
