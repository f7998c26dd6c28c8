"""`simdat ids train`: calibrate an IDS model from benign simulated runs or CAN logs.

With ``--labels METADATA`` (ROAD metadata.json) or ``--train-until SECONDS`` the arguments
are CAN logs, and the model is fitted on the benign start of each (the frames before its
injection onset, or before SECONDS from its first frame), all of them pooled
(detection/training.py). The shipped ROAD model is made by (from the repository root)::

    python -m simdat_supervisor.cli ids train ../shared/data/road/*_attack_1.log \
      --labels ../shared/data/road/metadata.json \
      --profile ros_ws/src/simdat_ids/simdat_ids/config/road_profile.yaml \
      --out ros_ws/src/simdat_ids/simdat_ids/config/road_model.json

Every tolerance is the profile's quantile (99th) of the benign residuals of all runs together
(paper VI-B); the SecOC rule is enforced for a message when its benign PDUs verified with the
run's seed. The runs are appended in the given order, each starting 1 s after the previous
one ended, so no window or inter-arrival spans two runs' frames in a misleading way.

The shipped ``config/sim_model.json`` is made by (from the repository root, after
``. tools/env.sh``; 5 drives x 2 seeds, dry to heavy rain, 40 s each)::

    S=ros_ws/src/simdat_ids/simdat_ids/config/scenarios/train
    for f in benign_dry_cruise benign_rain benign_heavy_rain_brake benign_aeb_emergency \\
        benign_highway; do
      for seed in 1 2; do
        python -m simdat_supervisor.cli run --mode inprocess --scenario $S/$f.yaml \\
          --seed $seed --clients brake,bus,powertrain,sensor --out /tmp/simdat_train/$f-$seed
      done
    done
    python -m simdat_supervisor.cli ids train /tmp/simdat_train/* \\
      --profile ros_ws/src/simdat_ids/simdat_ids/config/simdat_profile.yaml \\
      --out ros_ws/src/simdat_ids/simdat_ids/config/sim_model.json
"""

from __future__ import annotations

import argparse
import hashlib
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from simdat_ids.cli.errors import add_debug_alias
from simdat_ids.cli.log_options import add_channel
from simdat_ids.detection.frames import FrameBatch
from simdat_ids.detection.ids_client import ids_config
from simdat_ids.detection.model import Model, calibrate
from simdat_ids.detection.profile import Profile, load_profile
from simdat_ids.detection.training import Segment, calibrate_segments
from simdat_ids.errors import LogFormatError, RunFileError
from simdat_ids.evaluation.log_reader import read_log
from simdat_ids.evaluation.scoring import road_capture
from simdat_ids.evaluation.sim_run import SimRun, read_run
from simdat_ids.rules import secoc_rule
from simdat_vehicle.outputs import check_outputs

RUN_GAP_NS = 1_000_000_000  # between appended runs: longer than any period or window


def train(runs: Sequence[SimRun], profile: Profile, secoc_key: bytes) -> Model:
    """Calibrate on the frames of benign ``runs`` (raises RunFileError on an attacked one)."""
    if not runs:
        raise RunFileError('no runs to train on')
    batches = []
    counts: dict[int, tuple[int, int]] = {}
    offset_ns = 0
    digest = hashlib.sha256()
    for run in runs:
        if np.any(run.sender == 'attacker') or any(s.active for s in run.attack_states):
            raise RunFileError(f'{run.path}: has attacker frames; train on benign runs only')
        if len(run.frames) == 0:
            raise RunFileError(f'{run.path}: no CAN frames')
        context = secoc_rule.SecOcContext(run.seed, secoc_key, run.tick_period_ns,
                                          profile.secoc_window_ticks)
        for key, (n, ok) in secoc_rule.calibrate(run.frames, profile.secoc_messages,
                                                 context).items():
            total = counts.get(key, (0, 0))
            counts[key] = (total[0] + n, total[1] + ok)
        shifted = FrameBatch(run.frames.time_ns + offset_ns, run.frames.arbitration_id,
                             run.frames.dlc, run.frames.data, run.frames.is_extended)
        batches.append(shifted)
        offset_ns = int(shifted.time_ns.max()) + RUN_GAP_NS
        digest.update(run.mcap_sha256.encode())
    source = ', '.join(f'{r.scenario_name} seed {r.seed}' for r in runs)
    return calibrate(FrameBatch.concat(batches), profile, source, digest.hexdigest(), counts)


def benign_start(log: str | Path, labels: str | Path | None, train_until_s: float | None,
                 channel: str | None = None) -> Segment:
    """The training segment of a CAN log: frames before its injection onset (``labels``; all
    of a capture the labels call benign) or before ``train_until_s`` seconds from its first
    line (``channel``: that interface's frames only)."""
    batch, report = read_log(log, channel)
    start_ns = report.first_time_ns if report.first_time_ns >= 0 else int(batch.time_ns[0])
    until = train_until_s
    if until is None:
        if labels is None:
            raise LogFormatError(f'{log}: give --labels or --train-until to train on a log')
        attack = road_capture(labels, str(log))
        if attack is None:
            return Segment(batch, report.path, report.sha256)
        until = attack.interval_s[0]
    keep = np.nonzero((batch.time_ns - start_ns) * 1e-9 < until)[0]
    if keep.shape[0] == 0:
        raise LogFormatError(f'{log}: no frames before {until} s to train on')
    return Segment(batch.take(keep), report.path, report.sha256)


def add_subparser(subparsers: Any) -> argparse.ArgumentParser:
    """Register simdat ids train."""
    parser = subparsers.add_parser(
        'train', help='calibrate an IDS model from benign simulated runs or CAN logs',
        description='Read benign RUN_DIRs (simdat run folders), or with --labels / '
                    '--train-until the benign starts of CAN logs, calibrate every rule and '
                    'write the model JSON.')
    parser.add_argument('runs', nargs='+', metavar='RUN_DIR|LOG',
                        help='benign run folder, or a CAN log with --labels/--train-until')
    parser.add_argument('--labels', help='ROAD metadata.json: train on each LOG before its '
                                         'injection onset')
    parser.add_argument('--train-until', type=float, metavar='SECONDS',
                        help='train on each LOG before this time from its first frame')
    parser.add_argument('--profile', help='vehicle profile YAML (default: the packaged '
                                          'simdat_profile.yaml)')
    parser.add_argument('--out', required=True, help='model JSON to write')
    add_channel(parser)
    add_debug_alias(parser)
    parser.set_defaults(handler=run)
    return parser


def run(args: argparse.Namespace) -> int:
    """Handler of `simdat ids train`; bad input raises (the CLI prints one line)."""
    config = ids_config(None)
    profile_path = args.profile or config.profile_path
    check_outputs([('--out', Path(args.out))],
                  [('RUN_DIR', Path(p)) for p in args.runs]
                  + [('--profile', Path(profile_path))])
    profile = load_profile(profile_path)
    if args.labels or args.train_until is not None:
        segments = [benign_start(p, args.labels, args.train_until, args.channel)
                    for p in args.runs]
        model = calibrate_segments(segments, profile)
        model.save(args.out)
        for seg in segments:
            span_s = (seg.frames.time_ns[-1] - seg.frames.time_ns[0]) * 1e-9
            print(f'trained on {seg.source}: {len(seg.frames)} frames, {span_s:.3f} s')
        _print_fitted(model)
        print(f'model: {Path(args.out)}')
        return 0
    runs = [read_run(p) for p in args.runs]
    model = train(runs, profile, config.secoc_key)
    model.save(args.out)
    print(f'trained on {len(runs)} runs, {model.provenance.frames} frames')
    _print_fitted(model)
    print(f'model: {Path(args.out)}')
    return 0


def _print_fitted(model: Model) -> None:
    kin = model.kinematic
    eng = '-' if kin.engine_tol_radps is None else f'{kin.engine_tol_radps:.3f} rad/s'
    print(f'engine coupling tolerance: {eng}')
    for name, tol in sorted(kin.group_tol.items()):
        print(f'{name} spread tolerance: {tol:.4f} m/s')
    for key, enforced in zip(model.secoc.keys, model.secoc.enforced, strict=True):
        print(f'SecOC 0x{key:X}: {"enforced" if enforced else "not secured in training"}')
    grid = model.clock_offset
    if grid is not None:
        print(f'clock-offset grids: {int(grid.periodic.sum())} of {grid.keys.shape[0]} ids')
