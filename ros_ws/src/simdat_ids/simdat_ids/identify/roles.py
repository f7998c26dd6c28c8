"""Which signal plays which part: engine speed, driven-wheel speeds, vehicle speed, gear,
pedal, pedal-released bit, brake pressure, brake switch; from a skeleton profile (the names it
gives) or from a DBC (by name).

A skeleton is an IDS profile YAML (``simdat schema profile``) whose drivetrain figures may be
missing: ``kinematic.engine`` may name the signals and leave out ``gear_ratios``. Without a
skeleton the DBC's signal names are matched against the patterns below (the spellings of the
simulator's DBC and opendbc's); a role no signal matches stays empty and what needs it is
reported as not identifiable.
"""

from __future__ import annotations

import copy
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from simdat_ids.detection.dbc import load_dbc
from simdat_ids.detection.profile import Profile, parse_profile
from simdat_ids.detection.signals import SignalSpec
from simdat_ids.errors import ProfileError
from simdat_vehicle.schema import load_mapping

_ENGINE = re.compile(r'(^|\.)(RPM|ENGINE_?SPEED|ENG_?SPEED|ENGINESPEED)$', re.I)
_WHEEL = re.compile(r'(^|\.)WHEEL_?SPEED_?(FL|FR|RL|RR)$', re.I)
_VEHICLE = re.compile(r'(^|\.)(VEHICLE_?SPEED|SPEED)$', re.I)
_GEAR = re.compile(r'(^|\.)GEAR_?ACTUAL$', re.I)
_GEAR_TARGET = re.compile(r'(^|\.)GEAR_?TARGET$', re.I)
_PEDAL = re.compile(r'(^|\.)(THROTTLE_?POSITION|GAS_PEDAL|ACCEL_?PEDAL(_?POS(ITION)?)?)$',
                    re.I)
_BRAKE = re.compile(r'(^|\.)BRAKE_?(LINE_?)?PRESSURE$', re.I)
_BRAKE_SWITCH = re.compile(r'(^|\.)BRAKE_?(PRESSED|SWITCH|LIGHT_?SWITCH)$', re.I)
_PEDAL_RELEASED = re.compile(r'(^|\.)(GAS|ACCEL_?PEDAL|THROTTLE)_?(RELEASED|IDLE)$', re.I)
SPEED_UNITS = ('km/h', 'm/s')


@dataclass(frozen=True)
class Roles:
    """Signal names (keys of ``signals``) by role; '' or () where none was found."""

    signals: dict[str, SignalSpec]
    engine_speed: str = ''
    wheel_speeds: tuple[str, ...] = ()
    """All wheel-speed signals, in FL, FR, RL, RR order where the names say it."""
    driven_wheels: tuple[str, ...] = ()
    """The wheels the engine drives (the skeleton's kinematic.engine.wheel_speeds, else the
    front axle)."""
    vehicle_speed: str = ''
    gear: str = ''
    target_gear: str = ''
    pedal: str = ''
    brake_pressure: str = ''
    brake_switches: tuple[str, ...] = ()
    """Stop-light switch bits (1: brake on), every name that matches: a DBC may define the
    bit in several messages and a car sends only some (the first one the log holds is used)."""
    pedal_released: tuple[str, ...] = ()
    """Accelerator-released (idle contact) bits (1: released), every name that matches; the
    first the log holds is used."""
    source: str = ''
    skeleton: dict[str, Any] = field(default_factory=dict, compare=False)
    """The skeleton profile as read (empty with --dbc), the writer's starting point."""
    dbc_entry: Any = None
    """What the written profile's ``dbc:`` key should say (None: no DBC)."""


def _first(names: list[str], pattern: re.Pattern[str],
           signals: dict[str, SignalSpec], units: tuple[str, ...] = ()) -> str:
    hits = [n for n in names if pattern.search(n)
            and (not units or signals[n].unit.lower() in units)]
    return hits[0] if hits else ''


def _wheel_order(name: str) -> int:
    m = _WHEEL.search(name)
    return ('FL', 'FR', 'RL', 'RR').index(m.group(2).upper()) if m else 9


def roles_from_dbc(path: Path) -> Roles:
    """Roles by signal name in the DBC at ``path`` (raises ProfileError if unreadable)."""
    dbc = load_dbc(path)
    signals = dict(dbc.signals)
    names = sorted(signals)
    wheels = sorted((n for n in names if _WHEEL.search(n)
                     and signals[n].unit.lower() in SPEED_UNITS), key=_wheel_order)
    front = tuple(w for w in wheels if _wheel_order(w) < 2)
    return Roles(
        signals=signals,
        engine_speed=_first(names, _ENGINE, signals, ('rpm',)),
        wheel_speeds=tuple(wheels),
        driven_wheels=front or tuple(wheels),
        vehicle_speed=_first(names, _VEHICLE, signals, SPEED_UNITS),
        gear=_first(names, _GEAR, signals),
        target_gear=_first(names, _GEAR_TARGET, signals),
        pedal=_first(names, _PEDAL, signals),
        brake_pressure=_first(names, _BRAKE, signals),
        brake_switches=tuple(n for n in names if _BRAKE_SWITCH.search(n)),
        pedal_released=tuple(n for n in names if _PEDAL_RELEASED.search(n)),
        source=f'dbc {path.name} (roles by signal name)',
        dbc_entry=str(path.resolve()),
    )


def _resolvable(doc: dict[str, Any]) -> dict[str, Any]:
    """The skeleton with placeholder gear ratios, so that the profile schema accepts it."""
    out = copy.deepcopy(doc)
    engine = (out.get('kinematic') or {}).get('engine')
    if isinstance(engine, dict) and engine.get('enabled', True) and not engine.get(
            'gear_ratios'):
        engine['gear_ratios'] = {1: 1.0}
    return out


def roles_from_skeleton(path: Path) -> Roles:
    """Roles as the skeleton profile at ``path`` names them (raises ProfileError)."""
    doc = load_mapping(path, error=ProfileError)
    profile: Profile = parse_profile(_resolvable(doc), path)
    signals = dict(profile.signals)
    engine = profile.engine
    kin = doc.get('kinematic') or {}
    groups = [g.signals for g in profile.consistency_groups]
    wheels: list[str] = []
    for group in groups:
        for name in group:
            if name not in wheels:
                wheels.append(name)
    vehicle = ''
    for name in list(wheels):
        if _VEHICLE.search(name) and not _WHEEL.search(name):
            vehicle = name
            wheels.remove(name)
    names = sorted(signals)
    driven = engine.wheel_speeds if engine is not None else tuple(
        w for w in wheels if _wheel_order(w) < 2) or tuple(wheels)
    brake = _first(names, _BRAKE, signals)
    for limit in profile.rate_limits:
        if _BRAKE.search(limit.signal):
            brake = limit.signal
    dbc_entry = doc.get('dbc')
    if isinstance(dbc_entry, str):
        dbc_entry = str((path.parent / dbc_entry).resolve())
    del kin
    return Roles(
        signals=signals,
        engine_speed=engine.engine_speed if engine is not None else '',
        wheel_speeds=tuple(wheels) or tuple(driven),
        driven_wheels=tuple(driven),
        vehicle_speed=vehicle or _first(names, _VEHICLE, signals, SPEED_UNITS),
        gear=(engine.gear or '') if engine is not None else '',
        target_gear=(engine.target_gear or '') if engine is not None else '',
        pedal=_first(names, _PEDAL, signals),
        brake_pressure=brake,
        brake_switches=tuple(n for n in names if _BRAKE_SWITCH.search(n)),
        pedal_released=tuple(n for n in names if _PEDAL_RELEASED.search(n)),
        source=f'skeleton {path.name}',
        skeleton=doc,
        dbc_entry=dbc_entry,
    )
