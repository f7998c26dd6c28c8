"""Turn an identification into files: a complete IDS profile YAML (``load_profile`` reads it)
and a vehicle preset YAML (``simdat_vehicle.vehicle_params`` validates it), each figure with
what it was fitted on in a header comment and in ``provenance``.

The profile starts from the skeleton (every key the skeleton sets and identification does not
fit is kept) or, with a DBC only, from the signals the roles found. The preset starts from a
base preset (the RAV4 for a converter automatic, else the Golf; ``base`` overrides) and
replaces what was identified: the overall gear ratios (final drives 1.0: only gear x final
drive is observable), the tyre radius they were written for, the idle speed, the converter's
lock-up speeds. The ECU timing part goes to a file of its own beside the preset
(``<preset>.ecu_timing.yaml``, the ``ecu_timing:`` document ``load_ecu_timing`` reads),
because presets and timing are separate files in the simulator.
"""

from __future__ import annotations

import copy
import math
import os
from pathlib import Path
from typing import Any

import yaml

from simdat_ids.identify.drivetrain import MIN_SPEED_MPS, DrivetrainFit
from simdat_ids.identify.dynamics import RateFit
from simdat_ids.identify.fitted import Fitted
from simdat_ids.identify.roles import Roles

RPM_PER_RADPS = 60.0 / (2.0 * math.pi)
TAIL_FIT = {'method': 'tail', 'false_alarm_per_frame': 1.0e-6, 'tail_fraction': 0.1,
            'periodicity': 'clock_offset', 'offset_block_s': 0.5, 'event_gap_s': 1.0}
"""Fit settings of a profile written from scratch: road_profile.yaml's (chosen without data
there, see its comments)."""
ENABLED_RATE_ROLES = ('brake pressure gradient',)
"""Roles whose identified rate limit becomes a rate rule in the profile (besides the signals
the skeleton lists under rate_limits, which get their identified limit). The others are
identified and recorded in provenance only: the rate rule compares a frame with the previous
frame of its id, so one injected frame makes the next genuine one violate too (hand-written
profiles leave wheel and vehicle speeds out for that reason; the engine speed's limit goes to
the coupling's max_engine_accel_rpm_per_s instead)."""
RELATIVE_TOLERANCE_FLOOR = 0.005
"""Each gear band at least +-0.5 % of its line (sensor quantisation and tyre growth)."""
LINE_SD_FACTOR = 4.0
"""Band half-width in line robust sds (a normal line stays inside with p ~ 6e-5)."""


def _round(x: float, digits: int = 6) -> float:
    return float(f'{x:.{digits}g}')


def _signal_entries(roles: Roles, skeleton: dict[str, Any]) -> list[Any]:
    if skeleton.get('signals'):
        return list(skeleton['signals'])
    names = [roles.engine_speed, roles.gear, roles.target_gear, *roles.wheel_speeds,
             roles.vehicle_speed, roles.pedal, roles.brake_pressure]
    out: list[Any] = []
    for n in names:
        if n and n not in out:
            out.append(n)
    return out


def _engine_section(fit: DrivetrainFit, roles: Roles, dynamics: tuple[RateFit, ...],
                    base: dict[str, Any]) -> dict[str, Any]:
    engine = dict(base)
    engine.pop('enabled', None)
    engine['engine_speed'] = roles.engine_speed
    if roles.gear:
        engine['gear'] = roles.gear
    if roles.target_gear:
        engine['target_gear'] = roles.target_gear
    engine['wheel_speeds'] = list(roles.driven_wheels)
    slipping = any(not g.locked for g in fit.gears)
    engine['transmission'] = 'automatic' if slipping else engine.get('transmission', 'dct')
    engine['gear_ratios'] = {g.gear: _round(g.overall_ratio.value) for g in fit.gears}
    engine['final_drive_ratio'] = 1.0
    engine['tyre_radius_m'] = fit.tyre_radius_m
    engine.setdefault('min_speed_mps', MIN_SPEED_MPS)
    if fit.idle_speed_rpm is not None:
        engine['idle_speed_rpm'] = _round(fit.idle_speed_rpm.value, 4)
    spreads = [_line_sd(g.overall_ratio) for g in fit.gears if g.locked]
    if spreads:
        engine['relative_tolerance'] = _round(max(RELATIVE_TOLERANCE_FLOOR,
                                                  LINE_SD_FACTOR * max(spreads)), 3)
    for rate in dynamics:
        if rate.role == 'engine speed':
            engine['max_engine_accel_rpm_per_s'] = _round(rate.limit.value * RPM_PER_RADPS, 4)
    if slipping and fit.slip_below_speed_mps is not None:
        conv = dict(engine.get('converter') or {})
        conv['lockup_min_speed_mps'] = _round(fit.slip_below_speed_mps.value, 4)
        conv.setdefault('min_speed_ratio', 0.7)
        if fit.stall_speed_rpm is not None:
            conv['stall_speed_rpm'] = _round(max(fit.stall_speed_rpm.value,
                                                 conv.get('stall_speed_rpm', 0.0)), 4)
        conv.setdefault('stall_speed_rpm', 3000.0)
        if fit.release_signals and not conv.get('release'):
            # The log showed the lock-up released off the pedal (drivetrain step 3): the
            # band may open whenever one of the signals that told it says so.
            conv['release'] = [{'signal': n, 'values': [1]} for n in fit.release_signals]
        engine['converter'] = conv
    elif not slipping:
        engine.pop('converter', None)
    if engine['transmission'] != 'automatic':
        engine.pop('converter', None)
    return engine


def _line_sd(f: Fitted) -> float:
    """The robust sd in log ratio that the line's method text records."""
    marker = 'robust sd '
    if marker not in f.method:
        return 0.0
    try:
        return float(f.method.split(marker, 1)[1].split()[0].rstrip(';,'))
    except ValueError:
        return 0.0


def dbc_entry(entry: Any, out_dir: Path) -> Any:
    """The ``dbc:`` value for a profile written into ``out_dir``: a packaged file stays
    packaged, a file inside an importable simdat package becomes one, others a relative
    path."""
    if entry is None or isinstance(entry, dict):
        return entry
    path = Path(str(entry)).resolve()
    import simdat_vehicle

    package_dir = Path(simdat_vehicle.__file__).resolve().parent
    if path.is_relative_to(package_dir):
        return {'package': 'simdat_vehicle', 'path': path.relative_to(package_dir).as_posix()}
    return os.path.relpath(path, out_dir.resolve())


def profile_document(name: str, roles: Roles, fit: DrivetrainFit,
                     dynamics: tuple[RateFit, ...], network_fragment: dict[str, Any] | None,
                     provenance: dict[str, str], out_dir: Path) -> dict[str, Any]:
    """The IDS profile as a mapping (validated by the caller with parse_profile)."""
    skeleton = copy.deepcopy(roles.skeleton)
    doc: dict[str, Any] = {'name': skeleton.get('name', name)}
    if roles.dbc_entry is not None:
        doc['dbc'] = dbc_entry(roles.dbc_entry, out_dir)
    doc['signals'] = _signal_entries(roles, skeleton)
    for key in ('all_dbc_signals', 'auto_byte_fields', 'periodicity', 'range', 'burst',
                'calibration', 'secoc', 'integrity'):
        if key in skeleton:
            doc[key] = skeleton[key]
    doc['fit'] = skeleton.get('fit', dict(TAIL_FIT))
    kin = dict(skeleton.get('kinematic') or {})
    base_engine = kin.get('engine') or {}
    if fit.ok:
        kin['engine'] = _engine_section(fit, roles, dynamics, base_engine)
    elif base_engine and base_engine.get('enabled', True) and not base_engine.get(
            'gear_ratios'):
        kin['engine'] = {'enabled': False}
    elif not base_engine:
        kin['engine'] = {'enabled': False}
    if not kin.get('consistency_groups'):
        group = [*roles.wheel_speeds] + ([roles.vehicle_speed] if roles.vehicle_speed else [])
        if len(group) >= 2:
            kin['consistency_groups'] = [{'name': 'wheel_speeds', 'signals': group,
                                          'max_age_s': 0.05}]
    limits = {r['signal']: r for r in kin.get('rate_limits') or []}
    for rate in dynamics:
        if rate.signal in limits or rate.role in ENABLED_RATE_ROLES:
            limits[rate.signal] = {'signal': rate.signal,
                                   'max_rate_per_s': _round(rate.limit.value, 5)}
    if limits:
        kin['rate_limits'] = [limits[k] for k in sorted(limits)]
    doc['kinematic'] = kin
    listed = {s if isinstance(s, str) else s.get('name') for s in doc['signals']}
    release = ((kin.get('engine') or {}).get('converter') or {}).get('release') or []
    for r in [*kin.get('rate_limits', []), *release]:
        if r['signal'] not in listed:
            doc['signals'].append(r['signal'])
            listed.add(r['signal'])
    if network_fragment:
        for key, value in network_fragment.items():
            if key == 'integrity':
                known = {i.get('message') for i in doc.get('integrity', [])}
                doc['integrity'] = list(doc.get('integrity', [])) + [
                    i for i in value if i.get('message') not in known]
            elif key == 'periodicity':
                doc['periodicity'] = {**doc.get('periodicity', {}), **value}
            elif key == 'provenance':
                provenance = {**provenance, **{str(k): str(v) for k, v in value.items()}}
            elif key not in doc:
                doc[key] = value
    doc['provenance'] = {**{str(k): str(v) for k, v in
                            (skeleton.get('provenance') or {}).items()}, **provenance}
    return doc


def preset_document(base: dict[str, Any], base_name: str, fit: DrivetrainFit,
                    message_periods_ms: dict[str, float]) -> tuple[dict[str, Any], list[str]]:
    """A vehicle preset mapping from a base preset and the identified drivetrain, and notes on
    what was replaced."""
    doc = copy.deepcopy(base)
    notes = [f'base preset: {base_name}']
    doc['name'] = f'{base.get("name", "vehicle")} (identified)'
    trans = doc['transmission']
    gears = [g.overall_ratio.value for g in fit.gears]
    if gears:
        trans['gear_ratios'] = [_round(r) for r in gears]
        trans['final_drive_ratios'] = [1.0] * len(gears)
        notes.append('transmission.gear_ratios: identified overall ratios (final drives 1.0)')
        schedule = trans.get('shift_schedule')
        if schedule is not None and len(schedule['upshift_speed_kmh']) != len(gears) - 1:
            lines = len(gears) - 1
            up = schedule['upshift_speed_kmh']
            down = schedule['downshift_speed_kmh']
            trans['shift_schedule'] = {**schedule,
                                       'upshift_speed_kmh': [up[min(i, len(up) - 1)]
                                                             for i in range(lines)],
                                       'downshift_speed_kmh': [down[min(i, len(down) - 1)]
                                                               for i in range(lines)]}
            notes.append(f'shift_schedule: base lines cut/repeated to {lines} (not identified)')
    doc['body']['tyre_rolling_radius_m'] = fit.tyre_radius_m
    notes.append(f'body.tyre_rolling_radius_m: {fit.tyre_radius_m} ({fit.tyre_radius_source};'
                 ' not identifiable from engine and wheel speeds)')
    if fit.idle_speed_rpm is not None:
        idle = _round(fit.idle_speed_rpm.value, 4)
        eng = doc['engine']
        if eng['full_load_speed_rpm'][0] <= idle < eng['max_speed_rpm']:
            eng['idle_speed_rpm'] = idle
            notes.append(f'engine.idle_speed_rpm: {fit.idle_speed_rpm.text()}')
    tc = doc.get('torque_converter')
    if tc is not None and fit.slip_below_speed_mps is not None:
        locked = [g.gear for g in fit.gears if g.locked]
        on_kmh = _round(fit.slip_below_speed_mps.value * 3.6, 4)
        if locked and on_kmh > 1.0:
            tc['lockup_min_gear'] = min(locked)
            tc['lockup_on_speed_kmh'] = on_kmh
            tc['lockup_off_speed_kmh'] = _round(on_kmh * 0.8, 4)
            notes.append(f'torque_converter: lock-up from gear {min(locked)} above '
                         f'{on_kmh} km/h (slip modes up to {fit.slip_below_speed_mps.text()});'
                         ' off speed 0.8 x on (not identified)')
    if tc is not None and fit.lockup_released_off_pedal is not None:
        tc['lockup_release_off_pedal'] = fit.lockup_released_off_pedal
        notes.append(f'torque_converter.lockup_release_off_pedal: '
                     f'{fit.lockup_released_off_pedal} ({fit.released_samples} coast samples '
                     f'below a coupled line, {fit.held_samples} on one)')
    messages = (doc.get('can') or {}).get('messages') or {}
    for name, entry in messages.items():
        if name in message_periods_ms:
            entry['cycle_time_ms'] = _round(message_periods_ms[name], 5)
            notes.append(f'can.messages.{name}.cycle_time_ms: identified period')
    return doc, notes


def dump_yaml(doc: dict[str, Any], header: list[str]) -> str:
    """YAML text with a comment header (block style, keys in the order given)."""
    head = ''.join(f'# {line}\n' for line in header)
    return head + yaml.safe_dump(doc, sort_keys=False, default_flow_style=False, width=99,
                                 allow_unicode=True)
