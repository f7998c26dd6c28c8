"""`simdat identify`'s drivetrain fit on the simulated RAV4 with and without the lock-up released
off the pedal, with and without the fit's coast-sample rejection (identify/drivetrain.py step 3).

The RAV4 preset's benign scenario (rav4_scenario.yaml, 120 s, seed 3, in-process) is run twice:
with the preset as shipped (torque_converter.lockup_release_off_pedal: true) and with a copy
that keeps lock-up on the overrun (false, the simulator before session 7). Each drive is
exported to candump and identified with the Toyota DBC and the preset's tyre radius, once as
shipped and once with the rejection switched off (``_released`` drops nothing: the fit of
session 6 in its coast handling). Prints per case the overall ratios against the preset's,
the released coast samples, the overrun slip and the fit's CPU time (the rejection's drive-only
mixture fit is most of the difference).

Run: bash -c '. tools/env.sh && python bench/identify_lockup.py'
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

from simdat_ids.evaluation.log_reader import read_log
from simdat_ids.identify import drivetrain
from simdat_ids.identify.drivetrain import DrivetrainFit, identify_drivetrain
from simdat_ids.identify.roles import roles_from_dbc
from simdat_supervisor import cli
from simdat_vehicle.vehicle_params import load_preset

ROOT = Path(__file__).resolve().parents[1]
VEHICLE = ROOT / 'ros_ws/src/simdat_vehicle/simdat_vehicle'
PRESET = load_preset('rav4_2018_2.5')


def _log(where: Path, release: bool) -> Path:
    """The benign drive with the preset's release switch set to ``release``, as candump."""
    preset = yaml.safe_load((VEHICLE / 'config/rav4_2018.yaml').read_text(encoding='utf-8'))
    preset['torque_converter']['lockup_release_off_pedal'] = release
    preset_path = where / 'rav4.yaml'
    preset_path.write_text(yaml.safe_dump(preset), encoding='utf-8')
    scenario = yaml.safe_load((VEHICLE / 'config/rav4_scenario.yaml').read_text(
        encoding='utf-8'))
    scenario['vehicle'] = str(preset_path)
    scenario_path = where / 'scenario.yaml'
    scenario_path.write_text(yaml.safe_dump(scenario), encoding='utf-8')
    run = where / 'run'
    if cli.main(['run', '--scenario', str(scenario_path), '--mode', 'inprocess', '--seed',
                 '3', '--duration', '120', '--clients', 'brake,bus,powertrain,sensor',
                 '--out', str(run), '--quiet']) != 0:
        raise SystemExit('simdat run failed')
    log = where / 'drive.log'
    if cli.main(['export', str(run), '--out', str(log)]) != 0:
        raise SystemExit('simdat export failed')
    return log


def _fit(log: Path, reject: bool) -> tuple[DrivetrainFit, float]:
    """The drivetrain fit of ``log``, and its CPU time [s]."""
    batch, _ = read_log(str(log))
    roles = roles_from_dbc(VEHICLE / 'dbc/toyota_new_mc_pt.dbc')
    kept = drivetrain._released
    if not reject:
        drivetrain._released = lambda xs, coast: (np.zeros(xs.shape[0], bool), np.zeros(0), 0)
    try:
        start = time.process_time()
        fit = identify_drivetrain(batch, roles, None, PRESET.body.tyre_rolling_radius_m,
                                  'the preset')
        return fit, time.process_time() - start
    finally:
        drivetrain._released = kept


def main() -> int:
    """Print one block per (simulator release, fit rejection) case."""
    trans = PRESET.transmission
    truth = [trans.overall_ratio(g) for g in range(1, trans.gear_count + 1)]
    print('preset overall ratios: ' + ', '.join(f'{r:.4f}' for r in truth))
    with tempfile.TemporaryDirectory() as tmp:
        for release in (False, True):
            where = Path(tmp) / f'release_{release}'
            where.mkdir()
            log = _log(where, release)
            for reject in (False, True):
                fit, cpu_s = _fit(log, reject)
                gears = ', '.join(
                    f'{g.overall_ratio.value:.4f}{"" if g.locked else "*"}' for g in fit.gears)
                errors = ', '.join(f'{g.overall_ratio.value / t - 1.0:+.2%}'
                                   for g, t in zip(fit.gears, truth, strict=False))
                slip = fit.overrun_slip.value if fit.overrun_slip is not None else float('nan')
                print(f'simulator release {release!s:5} | fit rejection {reject!s:5} | '
                      f'{len(fit.gears)} gears: {gears} (* slip only)\n    against the preset,'
                      f' gear by gear: {errors}; released samples {fit.released_samples} of '
                      f'{fit.coast_samples} coast, overrun slip {slip:.2%}; fit {cpu_s:.2f} s CPU')
    return 0


if __name__ == '__main__':
    sys.exit(main())
