"""`simdat ids benchmark`: plug-in detectors x attack types on a suite of runs (and ROAD).

See :mod:`simdat_ids.evaluation.benchmark` for what is fitted on what and how rows pool.
"""

from __future__ import annotations

import argparse
import functools
import json
from pathlib import Path
from typing import Any

from simdat_ids.cli.errors import add_debug_alias
from simdat_ids.errors import InputError
from simdat_vehicle.outputs import check_outputs

CONFIG = Path(__file__).resolve().parents[1] / 'config'


def add_subparser(subparsers: Any) -> argparse.ArgumentParser:
    """Mount `benchmark` on the `simdat ids` subcommands."""
    parser = subparsers.add_parser(
        'benchmark', help='plug-in detectors x attack types on a suite of runs and on ROAD',
        description='Fit every detector on the benign training runs of SUITE (and on each '
                    'ROAD capture\'s benign start), score it on the rest: one table with '
                    'TPR, FPR, precision, latency and ROC/PR AUC per detector and attack type.')
    parser.add_argument('--suite', required=True, metavar='DIR',
                        help='a suite (simdat dataset build) or a folder of simdat run folders')
    parser.add_argument('--detector', action='append', metavar='X',
                        help='detector: rules, interval, entropy, an entry point of group '
                             'simdat.ids, or module:Class (repeatable; default: rules, '
                             'interval, entropy)')
    parser.add_argument('--road', metavar='DIR',
                        help='ROAD folder (metadata.json + *.log) to add to the table')
    parser.add_argument('--road-profile', default=str(CONFIG / 'road_profile.yaml'),
                        help='profile of the built-in rules on ROAD (default: %(default)s)')
    parser.add_argument('--json', action='store_true', help='print one JSON document')
    parser.add_argument('--out', metavar='ROC.png',
                        help='write the ROC/PR curves of every row with scores (PNG)')
    add_debug_alias(parser)
    parser.set_defaults(handler=run)
    return parser


def run(args: argparse.Namespace) -> int:
    """Handler of `simdat ids benchmark`; bad input raises an IdsError (one line, exit 2)."""
    from simdat_ids.detection.ids_client import ids_config
    from simdat_ids.detection.profile import load_profile
    from simdat_ids.evaluation import benchmark as bm
    from simdat_ids.plugins.loading import build_detector, detector_class

    suite = Path(args.suite)
    road = Path(args.road) if args.road else None
    if args.out:
        inputs = [('--suite', suite)] + ([('--road', road)] if road else [])
        check_outputs([('--out', Path(args.out))], inputs)
    if not suite.is_dir():
        raise InputError(f'--suite: {suite}: not a folder')
    names = tuple(args.detector or bm.DEFAULT_DETECTORS)
    if len(set(names)) != len(names):
        raise InputError('--detector: a detector is named twice')
    for name in names:
        detector_class(name, f'--detector {name}')  # every one importable before any work
    groups = bm.load_groups(suite)
    train = [r for g in groups for r in g.train]
    test = [r for g in groups for r in g.test]
    run_gap = float(load_profile(ids_config(None).profile_path).fit.event_gap_s)
    rows = []
    for name in names:
        rows += bm.suite_rows(name, functools.partial(build_detector, name, None,
                                                      f'--detector {name}'),
                              groups, run_gap)
    if road is not None:
        road_gap = float(load_profile(args.road_profile).fit.event_gap_s)
        for name in names:
            params = {'profile': args.road_profile} if name == 'rules' else {}
            rows += bm.road_rows(name, functools.partial(build_detector, name, params,
                                                         f'--detector {name}'),
                                 road, road_gap)
    result = bm.Benchmark(tuple(rows), str(suite),
                          tuple(str(r.path.relative_to(suite)) for r in train), len(test),
                          None if road is None else str(road))
    if args.out:
        from simdat_ids.evaluation.curve_plot import roc_grid_png

        panels: dict[str, dict[str, Any]] = {}
        for r in rows:
            if r.curves is not None:
                panels.setdefault(r.attack, {})[r.detector] = r.curves
        if not panels:
            raise InputError('--out: no row has both attacked and benign frames: no curves')
        Path(args.out).write_bytes(roc_grid_png(panels, f'simdat ids benchmark: {suite.name}'
                                                + (f' + {road.name}' if road else '')))
    if args.json:
        print(json.dumps(result.to_json(), indent=1, sort_keys=True))
    else:
        print(f'suite {suite}: {len(train)} benign training runs, {len(test)} test runs'
              + (f'; ROAD {road}: each capture fitted on its benign start' if road else ''))
        print('\n'.join(result.markdown()))
        if args.out:
            print(f'curves: {args.out}')
    return 0
