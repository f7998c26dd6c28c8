"""The RAV4 profile's engine-speed rate limit on the RAV4 sim's benign drive: what trips it.

Runs the RAV4 preset's benign scenario (simdat_vehicle/config/rav4_scenario.yaml, 120 s,
seed 3, in-process), fits ``rav4_profile.yaml`` on its first 30 s (as tests/test_ids_rav4.py
does) and prints every rate-limit alert of the whole drive, with the powertrain state the run
recorded in the ticks around it (engine speed, converter slip, gear -> target gear, shift in
progress, throttle) and the torque the engine would need for that speed change,
J * d(omega)/dt with the preset's engine inertia. Evidence for which side is wrong, the
vehicle model or the profile (issue 12 note of ids-honest). Then the drive's largest tick-to-
tick J * d(omega)/dt, in and out of shifts, against the engine's peak full-load torque: with
the lock-up closing as a controlled slip (rav4_2018.yaml lockup_engagement_s) no tick outside
a shift needs more than the engine has. Last, the shifts, the skip upshifts and the shifts
undone within 0.5 s of their end (2->4 then 4->3): a shift-schedule artefact, left open (see
/work/notes/s5/lockup.md).

Run: bash -c '. tools/env.sh && python bench/rav4_shift_rate.py'
"""

from __future__ import annotations

import math
import sys
import tempfile
import warnings
from itertools import pairwise
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import yaml
from common import ROOT

from simdat_ids.detection.detector import Detector
from simdat_ids.detection.ids_client import packaged
from simdat_ids.detection.model import calibrate
from simdat_ids.detection.profile import load_profile
from simdat_ids.evaluation.sim_run import read_run
from simdat_supervisor import cli

VEHICLE = ROOT / 'ros_ws/src/simdat_vehicle/simdat_vehicle/config'
TRAIN_UNTIL_NS = 30_000_000_000


def main() -> int:
    """Run the drive and print the rate-limit alerts with their context."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / 'run'
        if cli.main(['run', '--scenario', str(VEHICLE / 'rav4_scenario.yaml'), '--mode',
                     'inprocess', '--duration', '120', '--seed', '3', '--clients',
                     'brake,bus,powertrain,sensor', '--out', str(out), '--quiet']) != 0:
            return 1
        frames = read_run(out).frames
        states = pq.read_table(out / 'parquet' / 'ecu_states.parquet').to_pydict()
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')  # the DBC's skipped message (PCS_HUD)
        profile = load_profile(packaged('rav4_profile.yaml'))
    train = frames.take(np.nonzero(frames.time_ns < TRAIN_UNTIL_NS)[0])
    detector = Detector(profile, calibrate(train, profile, 'rav4_scenario.yaml seed 3, 0-30 s'))
    alerts = [a for a in detector.detect(frames) if 'rate' in a.detail]
    preset = yaml.safe_load((VEHICLE / 'rav4_2018.yaml').read_text())
    inertia = _find(preset, 'inertia_kgm2')
    peak_nm = max(preset['engine']['full_load_torque_nm'])
    limit = yaml.safe_load(packaged('rav4_profile.yaml').read_text())['kinematic']['engine'][
        'max_engine_accel_rpm_per_s']
    t_s = np.array(states['time_ns']) * 1e-9
    rpm = np.array(states['powertrain_engine_speed_radps']) * 60 / (2 * math.pi)
    print(f'{len(alerts)} rate-limit alerts on the 120 s benign drive (limit {limit:.0f} '
          f'rpm/s, rav4_profile.yaml); engine inertia {inertia} kg m^2 (rav4_2018.yaml)')
    torque = inertia * np.diff(rpm) * 2 * math.pi / 60 / np.diff(t_s)
    shifting = np.array(states['powertrain_shift_in_progress'][1:], bool)
    for name, mask in (('outside shifts', ~shifting), ('in shifts', shifting)):
        k = int(np.argmax(np.where(mask, np.abs(torque), -1.0)))
        above = int((mask & (np.abs(torque) > peak_nm)).sum())
        print(f'largest |J dw/dt| {name}: {abs(torque[k]):.0f} Nm at {t_s[k + 1]:.2f} s; ticks '
              f'above the engine peak {peak_nm:.0f} Nm: {above}')
    _print_shifts(t_s, states)
    for a in alerts:
        i = int(np.searchsorted(t_s, a.time_ns * 1e-9))
        print(f'alert at {a.time_ns * 1e-9:.3f} s: {a.residual:.0f} rad/s^2')
        for j in range(max(i - 3, 1), min(i + 2, t_s.shape[0])):
            d_radps = (rpm[j] - rpm[j - 1]) * 2 * math.pi / 60
            torque = inertia * d_radps / (t_s[j] - t_s[j - 1])
            print(f'  {t_s[j]:7.2f} s  {rpm[j]:5.0f} rpm  slip '
                  f'{states["powertrain_converter_slip"][j]:.3f}  gear '
                  f'{states["powertrain_gear"][j]}->{states["powertrain_target_gear"][j]}  '
                  f'shift {int(states["powertrain_shift_in_progress"][j])}  throttle '
                  f'{states["powertrain_throttle"][j]:.2f}  J dw/dt {torque:7.0f} Nm')
    return 0


def _print_shifts(t_s: np.ndarray, states: dict[str, list]) -> None:
    """Shifts, skip upshifts, and shifts reversed within 0.5 s of a shift's end."""
    gear, target = states['powertrain_gear'], states['powertrain_target_gear']
    shifting = states['powertrain_shift_in_progress']
    throttle = states['powertrain_throttle']
    shifts: list[tuple[float, float, int, int]] = []  # (start s, end s, from, to)
    start, dropped = -1, 0
    for k, now in enumerate(shifting):
        if now and start < 0:
            start = k
        elif not now and start >= 0:
            shifts.append((t_s[start], t_s[k], gear[start], target[start]))
            start = -1
            dropped += throttle[k] == 0.0 and throttle[k - 1] > 0.1  # closed at the end tick
    skips = sum(b - a > 1 for _, _, a, b in shifts)
    undone = [f'{s0:.2f} s {a}->{b} then {c}->{d}'
              for (s0, e0, a, b), (s1, _, c, d) in pairwise(shifts)
              if s1 - e0 <= 0.5 and (b - a) * (d - c) < 0]
    print(f'{len(shifts)} shifts, {skips} skip upshifts, {len(undone)} reversed within 0.5 s of '
          f'the end: {", ".join(undone) or "none"}; throttle closing to 0 at the end tick of '
          f'{dropped}')


def _find(doc: object, key: str) -> float:
    """The first value of ``key`` in the engine section of a nested preset document."""
    if isinstance(doc, dict):
        engine = doc.get('engine')
        if isinstance(engine, dict) and key in engine:
            return float(engine[key])
        for value in doc.values():
            found = _find(value, key)
            if not math.isnan(found):
                return found
    return math.nan


if __name__ == '__main__':
    sys.exit(main())
