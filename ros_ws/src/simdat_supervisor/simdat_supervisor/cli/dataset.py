"""`simdat dataset build|verify`: a benchmark suite users can regenerate bit for bit.

``simdat dataset build --suite standard|mini|FILE.yaml --out DIR [--workers N]`` records every
run of the suite's grid on Dask (in process) into DIR: per run a candump log, the Parquet
tables and per-frame labels, plus suite.json (every run's parameters, scenario digest, seed,
recording and file SHA-256) and DATASHEET.md. ``simdat dataset verify DIR [--subset K | --runs
ID ...]`` checks the files against suite.json and regenerates the selected runs (all by
default, K spread evenly with --subset) and compares every hash: exit 0 if all match, 1 with
one line naming the first mismatch, 2 on bad input. Format: simdat_ids/evaluation/suite.py.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from simdat_supervisor.dataset.build import build_suite, plan_for
from simdat_supervisor.dataset.suites import SUITE_NAMES, load_suite_definition
from simdat_supervisor.dataset.verify import SuiteMismatch, verify_suite
from simdat_vehicle.outputs import check_outputs

EXIT_MISMATCH = 1
_MIB = 1024 * 1024


def add_subparser(subparsers: Any) -> None:
    """Register simdat dataset build / verify."""
    parser = subparsers.add_parser('dataset', help='build or verify a benchmark suite',
                                   description=__doc__,
                                   formatter_class=argparse.RawDescriptionHelpFormatter)
    commands = parser.add_subparsers(dest='dataset_command', required=True, metavar='COMMAND')
    build = commands.add_parser('build', help='record a suite into a folder')
    build.add_argument('--suite', required=True, metavar='|'.join(SUITE_NAMES) + '|FILE.yaml',
                       help='a packaged suite or a suite definition file')
    build.add_argument('--out', required=True, type=Path, metavar='DIR',
                       help='the suite folder (must not exist or be empty)')
    _dask_options(build)
    build.set_defaults(handler=run_build)
    verify = commands.add_parser('verify', help='regenerate runs of a suite and compare hashes')
    verify.add_argument('suite_dir', type=Path, metavar='DIR')
    which = verify.add_mutually_exclusive_group()
    which.add_argument('--subset', type=int, default=None, metavar='K',
                       help='regenerate K runs spread evenly over the suite (default: all)')
    which.add_argument('--runs', nargs='+', default=None, metavar='RUN_ID',
                       help='regenerate these runs')
    _dask_options(verify)
    verify.set_defaults(handler=run_verify)


def _dask_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--workers', type=int, default=2, metavar='N',
                        help='LocalCluster worker processes (default 2)')
    parser.add_argument('--scheduler', default=None, metavar='tcp://HOST:8786',
                        help='a running Dask scheduler (DIR on a shared file system)')


def run_build(args: argparse.Namespace) -> int:
    """Build the suite and print what it holds."""
    spec = load_suite_definition(args.suite)
    check_outputs([('--out', args.out)], [('--suite', spec.path)])
    plan = plan_for(spec)
    print(f'suite {spec.definition.name}: {len(plan.runs)} runs planned, '
          f'{len(plan.unavailable)} preset/attack pairs not available', file=sys.stderr)
    built = build_suite(plan, args.out, workers=args.workers, scheduler=args.scheduler)
    print(f'suite:      {spec.definition.name}, {built.runs} runs, {built.out_dir}')
    print(f'size:       {built.bytes} bytes ({built.bytes / _MIB:.1f} MiB)')
    print(f'wall time:  {built.wall_s:.1f} s with {args.workers} workers '
          f'({60.0 * built.runs / built.wall_s:.1f} runs/min)')
    print(f'datasheet:  {built.out_dir / "DATASHEET.md"}')
    return 0


def run_verify(args: argparse.Namespace) -> int:
    """Verify the suite: exit 0 iff every checked file and regenerated run matches."""
    try:
        verified = verify_suite(args.suite_dir, args.subset, args.runs, workers=args.workers,
                                scheduler=args.scheduler)
    except SuiteMismatch as err:
        print(f'error: {err}', file=sys.stderr)
        return EXIT_MISMATCH
    print(f'verified:   {len(verified.runs)} runs regenerated identical, {verified.files} '
          f'files match suite.json ({verified.wall_s:.1f} s)')
    return 0
