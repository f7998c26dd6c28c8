"""`simdat identify LOG --dbc FILE | --profile SKELETON --out PROFILE.yaml`: vehicle and
network parameters from a benign CAN log (issue 15; the paper's future work, section VII-B).

Reads any python-can log (candump -l, ASC, BLF, CSV, TRC), identifies on the frames before
``--train-until`` (seconds from the first frame; or the injection onset of ``--labels``; else
all of them) and writes a complete IDS profile (``simdat ids eval --profile`` takes it) and,
with ``--preset-out``, a vehicle preset for the simulator plus its ECU timing beside it
(``PRESET.ecu_timing.yaml``). What the log cannot show (the tyre radius; the drivetrain on a
bus without engine speed) is written as assumed or left out, and said so.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

from simdat_ids.cli.errors import add_debug_alias
from simdat_ids.cli.log_options import add_channel
from simdat_ids.errors import InputError
from simdat_ids.evaluation.log_reader import read_log
from simdat_ids.evaluation.scoring import road_attack
from simdat_ids.identify.files import preset_files, profile_file
from simdat_ids.identify.identification import Identification, identify
from simdat_ids.identify.roles import Roles, roles_from_dbc, roles_from_skeleton
from simdat_vehicle.outputs import check_outputs, write_bytes_atomic

DEFAULT_TYRE_RADIUS_M = 0.3
"""Assumed when nothing gives a radius (the profile schema's default)."""


def add_subparser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``simdat identify``."""
    parser = subparsers.add_parser(
        'identify', help='vehicle and network parameters from a benign CAN log',
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('log', metavar='LOG', help='candump -l, asc, blf, csv or trc log')
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument('--dbc', metavar='FILE', help='the bus DBC (signal roles by name)')
    source.add_argument('--profile', metavar='SKELETON',
                        help='skeleton IDS profile naming the signals (gear_ratios may be '
                             'missing)')
    parser.add_argument('--train-until', type=float, metavar='S',
                        help='identify on frames before S seconds from the first frame')
    parser.add_argument('--labels', metavar='METADATA',
                        help='ROAD metadata.json: identify before the injection onset of LOG')
    parser.add_argument('--out', required=True, metavar='PROFILE.yaml',
                        help='the IDS profile to write')
    parser.add_argument('--preset-out', metavar='PRESET.yaml',
                        help='also write a vehicle preset (and PRESET.ecu_timing.yaml)')
    parser.add_argument('--preset-base', metavar='NAME|FILE',
                        help='preset the identified one starts from (default: rav4_2018_2.5 '
                             'for a converter automatic, else golf7_1.4tsi_dsg)')
    parser.add_argument('--tyre-radius', type=float, metavar='M',
                        help='tyre rolling radius [m] the ratios are written for (default: '
                             'the skeleton\'s, else --preset-base\'s, else 0.3 assumed)')
    parser.add_argument('--no-network', action='store_true',
                        help='skip the network identification (periods, counters, ...)')
    parser.add_argument('--json', action='store_true',
                        help='print the identification as one JSON document')
    add_channel(parser)
    add_debug_alias(parser)
    parser.set_defaults(handler=run)
    return parser


def _radius(args: argparse.Namespace, roles: Roles) -> tuple[float, str]:
    if args.tyre_radius is not None:
        if not (math.isfinite(args.tyre_radius) and 0.05 < args.tyre_radius < 2.0):
            raise InputError(f'--tyre-radius: must be a radius in metres in (0.05, 2), got '
                             f'{args.tyre_radius}')
        return float(args.tyre_radius), '--tyre-radius'
    engine = (roles.skeleton.get('kinematic') or {}).get('engine') or {}
    if isinstance(engine, dict) and 'tyre_radius_m' in engine:
        return float(engine['tyre_radius_m']), f'skeleton {Path(args.profile).name}'
    if args.preset_base:
        from simdat_ids.identify.files import base_preset

        doc, name = base_preset(args.preset_base, False)
        return float(doc['body']['tyre_rolling_radius_m']), f'preset {name}'
    return DEFAULT_TYRE_RADIUS_M, 'assumed (nothing gave a radius)'


def identify_log(args: argparse.Namespace) -> tuple[Identification, Any, Any, int]:
    """Read LOG and identify on its training part (the handler's first half)."""
    if args.train_until is not None and not (math.isfinite(args.train_until)
                                             and args.train_until > 0.0):
        raise InputError(f'--train-until: must be a finite number of seconds > 0, got '
                         f'{args.train_until}')
    roles = roles_from_dbc(Path(args.dbc)) if args.dbc else roles_from_skeleton(
        Path(args.profile))
    batch, report = read_log(args.log, args.channel)
    if len(batch) == 0:
        raise InputError(f'{args.log}: no frames to identify on')
    until = args.train_until
    if until is None and args.labels:
        until = road_attack(args.labels, args.log).interval_s[0]
    t0 = report.first_time_ns if report.first_time_ns >= 0 else int(batch.time_ns.min())
    train_end = None if until is None else t0 + int(round(until * 1e9))
    if train_end is not None and not (batch.time_ns < train_end).any():
        raise InputError(f'{args.log}: no frames before --train-until {until} s')
    radius, radius_source = _radius(args, roles)
    ident = identify(batch, roles, train_end, radius, radius_source,
                     network=not args.no_network)
    return ident, batch, report, t0


def run(args: argparse.Namespace) -> int:
    """Handler of ``simdat identify``; bad input raises (the CLI prints one line)."""
    out = Path(args.out)
    outputs = [('--out', out)]
    if args.preset_out:
        preset_out = Path(args.preset_out)
        outputs += [('--preset-out', preset_out),
                    ('--preset-out', preset_out.with_suffix('.ecu_timing.yaml'))]
        if preset_out.resolve() == out.resolve():
            raise InputError('--preset-out: must differ from --out')
    inputs = [('LOG', args.log), ('--dbc', args.dbc), ('--profile', args.profile),
              ('--labels', args.labels)]
    check_outputs(outputs, [(n, Path(p)) for n, p in inputs if p])
    ident, _, report, _ = identify_log(args)
    say = (lambda *a, **k: None) if args.json else print
    say(f'read: {report.summary()}')
    name = Path(args.log).stem
    written = profile_file(ident, name, out, report.path, report.sha256)
    preset_text = timing_text = None
    if args.preset_out:
        preset_text, timing_text, _ = preset_files(ident, args.preset_base,
                                                   Path(args.preset_out), report.path)
    write_bytes_atomic(out, written.text.encode())
    if preset_text is not None:
        write_bytes_atomic(Path(args.preset_out), preset_text.encode())
        if timing_text is not None:
            write_bytes_atomic(Path(args.preset_out).with_suffix('.ecu_timing.yaml'),
                               timing_text.encode())
    if args.json:
        print(json.dumps(ident.to_json(), indent=1, sort_keys=True))
        return 0
    _print(ident)
    print(f'profile: {out}')
    if args.preset_out:
        print(f'preset: {args.preset_out}' + (
            f' (+ {Path(args.preset_out).with_suffix(".ecu_timing.yaml")})' if timing_text
            else ' (no ECU timing: network not identified)'))
    return 0


def _print(ident: Identification) -> None:
    dt = ident.drivetrain
    a, b = ident.train_span_s
    print(f'training: {ident.training_frames} of {ident.frames} frames, {a:.3f}-{b:.3f} s; '
          f'roles: {ident.roles.source}')
    print(f'drivetrain: {dt.status}')
    if dt.ok:
        print(f'  gears: {len(dt.gears)} (BIC chose {dt.components_chosen} mixture '
              f'components); tyre radius {dt.tyre_radius_m} m ({dt.tyre_radius_source})')
        print(f'  {"gear":>4} {"overall ratio":>13} {"+-":>9} {"state":<12} {"samples":>7}'
              f' {"frames [s]":>15}')
        for g in dt.gears:
            f = g.overall_ratio
            print(f'  {g.gear:>4} {f.value:>13.5f} {f.uncertainty:>9.2g} '
                  f'{"locked" if g.locked else "slip only":<12} {f.samples:>7} '
                  f'{f.first_s:>7.2f}-{f.last_s:<7.2f}')
        for note in dt.notes:
            print(f'  note: {note}')
        for label, fig in (('idle speed', dt.idle_speed_rpm),
                           ('slip modes up to', dt.slip_below_speed_mps),
                           ('highest engine speed seen', dt.max_speed_rpm)):
            if fig is not None:
                print(f'  {label}: {fig.value:.5g} {fig.unit} +- {fig.uncertainty:.2g}')
    if dt.tyre_scale:
        for name, f in dt.tyre_scale.items():
            print(f'  tyre scale {name}: {f.value:.5f} +- {f.uncertainty:.2g}')
    if ident.dynamics:
        print('signal dynamics (|d/dt| between consecutive frames):')
        for r in ident.dynamics:
            print(f'  {r.signal:<34} {r.role:<24} limit {r.limit.value:>11.5g} {r.limit.unit}'
                  f'  q99 {r.q99:.4g}  max {r.max:.4g}')
    print(f'network: {ident.network_status}')
