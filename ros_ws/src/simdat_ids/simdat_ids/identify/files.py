"""From an identification to validated documents: the IDS profile (``parse_profile``) and the
vehicle preset plus its ECU timing (``VehicleParams`` / ``EcuTimingParams``), with the comment
headers that say what was fitted on what. Used by ``simdat identify`` and the ROAD table."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from simdat_ids.detection.frames import FrameBatch
from simdat_ids.detection.profile import Profile, parse_profile
from simdat_ids.errors import InputError, ProfileError
from simdat_ids.evaluation.log_reader import ReadReport
from simdat_ids.identify.identification import Identification
from simdat_ids.identify.writer import dump_yaml, preset_document, profile_document
from simdat_vehicle.schema import load_mapping, validate_config

RPM_PER_RADPS = 60.0 / (2.0 * math.pi)


@dataclass(frozen=True)
class ProfileFile:
    """The written profile: its mapping, its YAML text and the resolved Profile."""

    doc: dict[str, Any]
    text: str
    profile: Profile


def provenance(ident: Identification, log_name: str, log_sha256: str) -> dict[str, str]:
    """``provenance:`` entries: one line per identified figure."""
    dt = ident.drivetrain
    a, b = ident.train_span_s
    out = {
        'identified_by': 'simdat identify',
        'identified_on': f'{log_name} sha256 {log_sha256}, training frames '
                         f'{ident.training_frames} of {ident.frames} ({a:.3f}-{b:.3f} s)',
        'roles': ident.roles.source,
        'drivetrain': dt.status,
    }
    if dt.ok:
        out['gear_count'] = (f'{len(dt.gears)} ({dt.components_chosen} mixture components by '
                             f'BIC, merged to ratio lines; BIC by k: '
                             + ', '.join(f'{k}: {v:.1f}' for k, v in dt.bic) + ')')
        for g in dt.gears:
            state = 'locked line' if g.locked else 'slip mode only (bracketed)'
            out[f'gear_ratio_{g.gear}'] = f'{state}: {g.overall_ratio.text()}'
        out['tyre_radius_m'] = (f'{dt.tyre_radius_m} ({dt.tyre_radius_source}); not '
                                'identifiable from engine and wheel speed, the ratios are '
                                'for this radius')
        for key, f in (('idle_speed_rpm', dt.idle_speed_rpm),
                       ('converter_slip_below_mps', dt.slip_below_speed_mps),
                       ('stall_speed_rpm_lower_bound', dt.stall_speed_rpm),
                       ('max_engine_speed_seen_rpm', dt.max_speed_rpm)):
            if f is not None:
                out[key] = f.text()
        if dt.lockup_released_off_pedal is not None:
            slip = dt.overrun_slip.text() if dt.overrun_slip is not None else 'not fitted'
            out['converter_release'] = (
                f'{dt.lockup_released_off_pedal}: {dt.released_samples} of {dt.coast_samples} '
                f'coast samples ({dt.coast_source}) below a coupled line, {dt.held_samples} on '
                f'one; overrun slip {slip}; release signals: '
                f'{", ".join(dt.release_signals) or "none"}')
    if dt.tyre_scale:
        for name, f in dt.tyre_scale.items():
            out[f'tyre_scale {name}'] = f.text()
    for r in ident.dynamics:
        out[f'rate_limit {r.signal}'] = (f'{r.role}: {r.limit.text()}; q99 {r.q99:.4g}, '
                                         f'max {r.max:.4g}')
    for per_gear in ident.gear_dynamics:
        if per_gear is not None:
            rpm_s = per_gear.limit.value * RPM_PER_RADPS
            out[f'rate {per_gear.role}'] = f'{per_gear.limit.text()} ({rpm_s:.4g} rpm/s)'

    out['network'] = ident.network_status
    return out


def profile_file(ident: Identification, name: str, where: Path, log_name: str,
                 log_sha256: str) -> ProfileFile:
    """The identified IDS profile, validated as ``load_profile`` would read it at ``where``."""
    prov = provenance(ident, log_name, log_sha256)
    doc = profile_document(name, ident.roles, ident.drivetrain, ident.dynamics,
                           ident.profile_fragment(), prov, where.parent)
    header = [f'IDS profile written by `simdat identify` from {log_name} '
              f'(training frames {ident.training_frames}, '
              f'{ident.train_span_s[0]:.3f}-{ident.train_span_s[1]:.3f} s).',
              'Every identified figure: what it was fitted on and its uncertainty in '
              'provenance: below.',
              f'Drivetrain: {ident.drivetrain.status}.']
    if not ident.drivetrain.ok:
        header.append('Nothing of the drivetrain is invented: the engine coupling stays as '
                      'the skeleton had it (or disabled).')
    text = dump_yaml(doc, header)
    try:
        profile = parse_profile(doc, where)
    except ProfileError as err:
        raise InputError(f'the identified profile does not validate: {err}') from err
    return ProfileFile(doc, text, profile)


def base_preset(name_or_path: str | None, converter: bool) -> tuple[dict[str, Any], str]:
    """The preset the identified one starts from: a PRESETS name or a YAML path; default the
    RAV4 (converter automatic) or the Golf."""
    from simdat_vehicle.errors import ParameterError
    from simdat_vehicle.vehicle_params import PRESETS

    if name_or_path is None:
        name_or_path = 'rav4_2018_2.5' if converter else 'golf7_1.4tsi_dsg'
    path = PRESETS.get(name_or_path, Path(name_or_path))
    return load_mapping(path, error=ParameterError), str(name_or_path)


def _message_periods_ms(ident: Identification) -> dict[str, float]:
    """Identified nominal period [ms] per DBC message name (cyclic ids only)."""
    net = ident.network
    entry = ident.roles.dbc_entry
    if net is None or entry is None or not hasattr(net, 'by_key'):
        return {}
    from simdat_ids.detection.dbc import load_dbc

    if isinstance(entry, dict):
        import importlib.util

        spec = importlib.util.find_spec(str(entry['package']))
        if spec is None or not spec.submodule_search_locations:
            return {}
        path = Path(list(spec.submodule_search_locations)[0]) / str(entry['path'])
    else:
        path = Path(str(entry))
    by_key = net.by_key()
    out = {}
    for name, (key, _) in load_dbc(path).messages.items():
        finding = by_key.get(key)
        period = getattr(getattr(finding, 'timing', None), 'period_ns', None)
        if period:
            out[name] = period / 1e6
    return out


def preset_files(ident: Identification, base: str | None, where: Path, log_name: str
                 ) -> tuple[str, str | None, list[str]]:
    """The preset YAML text, the ECU timing YAML text (None without a network result) and
    notes. Both are validated by the simulator's schemas."""
    from simdat_vehicle.can.ecu_timing import EcuTimingParams
    from simdat_vehicle.errors import ParameterError
    from simdat_vehicle.vehicle_params import VehicleParams

    dt = ident.drivetrain
    if not dt.ok:
        raise InputError(f'--preset-out: the drivetrain was not identified ({dt.status})')
    converter = any(not g.locked for g in dt.gears)
    doc, base_name = base_preset(base, converter)
    periods = _message_periods_ms(ident)
    preset, notes = preset_document(doc, base_name, dt, periods)
    fragment = ident.timing_fragment()
    if fragment is not None:  # the ECUs transmit by the fitted timing (path beside the preset)
        can = dict(preset.get('can') or {'dbc': 'simdat_vehicle.dbc'})
        can['ecu_timing'] = where.with_suffix('.ecu_timing.yaml').name
        preset['can'] = can
    validate_config(VehicleParams, preset, where, error=ParameterError)
    header = [f'Vehicle preset written by `simdat identify` from {log_name}.',
              *[f'- {n}' for n in notes],
              'Everything else is the base preset\'s, with its sources in that file.']
    timing_text = None
    if fragment is not None:
        fragment = dict(fragment)
        fragment.setdefault('fitted_on', {})
        timing = validate_config(EcuTimingParams, fragment, where.with_suffix(
            '.ecu_timing.yaml'), error=ParameterError)
        del timing
        timing_text = dump_yaml({'ecu_timing': fragment},
                                [f'ECU timing written by `simdat identify` from {log_name} '
                                 '(network identification: simdat_ids/identify/network.py).'])
    return dump_yaml(preset, header), timing_text, notes


def identified_profile(batch: FrameBatch, report: ReadReport, skeleton: Path,
                       train_until_s: float, where: Path) -> Profile:
    """Identify on the frames before ``train_until_s`` (from the capture's first frame) with
    the skeleton's roles and return the profile ``simdat identify`` would write at ``where``
    (the ROAD table's identified rows)."""
    from simdat_ids.identify.identification import identify
    from simdat_ids.identify.roles import roles_from_skeleton

    roles = roles_from_skeleton(skeleton)
    t0 = report.first_time_ns if report.first_time_ns >= 0 else int(batch.time_ns.min())
    engine = (roles.skeleton.get('kinematic') or {}).get('engine') or {}
    radius = float(engine.get('tyre_radius_m', 0.3)) if isinstance(engine, dict) else 0.3
    ident = identify(batch, roles, t0 + int(round(train_until_s * 1e9)), radius,
                     f'skeleton {skeleton.name}')
    return profile_file(ident, skeleton.stem, where, report.path, report.sha256).profile
