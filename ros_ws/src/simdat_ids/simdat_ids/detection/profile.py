"""Vehicle profiles: which signals the IDS decodes and the drivetrain figures of the car.

A profile YAML (schema: ``profile_schema.ProfileModel``) names signals from a DBC, as
``MESSAGE.SIGNAL`` or as a bare name that is unique in the DBC, or gives their bit layouts,
so the rules apply to any vehicle. Keys (all optional except ``name``)::

    name: simdat
    dbc: {package: simdat_vehicle, path: dbc/simdat_vehicle.dbc}   # or a path from the YAML
    signals: [ENGINE_DATA.EngineSpeed, {name: X, id: 0x6E0, start_bit: 7, length: 16, ...}]
    auto_byte_fields: true        # also learn every byte/nibble of every id (no DBC)
    periodicity: {min_frames: 20, aperiodic_jitter_fraction: 0.5, min_tolerance_s: 0.0}
    range: {margin_fraction: 0.1}
    burst: {window_s: 0.1, count_margin: 2}
    calibration: {quantile: 0.99, scale: 1.0}
    kinematic: {engine: {...}, consistency_groups: [...], rate_limits: [...]}
    secoc: {messages: [AEB_COMMAND], window_ticks: 3}   # SecOC layouts from the DBC
    integrity: [{message: SPEED, checksum: toyota}, ...]  # checksum / counter per message
    provenance: {figures: ..., fitted: ...}               # where the numbers come from
    fit: {method: tail, periodicity: clock_offset, ...}  # detection/fit_settings.py

A DBC that cantools' strict load refuses still loads (``dbc.py``); what was skipped is in
``Profile.warnings`` and issued as a ``ProfileWarning``.
"""

from __future__ import annotations

import importlib.util
import math
import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from simdat_ids.detection import profile_schema as ps
from simdat_ids.detection.dbc import DbcSignals, load_dbc
from simdat_ids.detection.fit_settings import FitSettings, parse_fit
from simdat_ids.detection.frames import EXTENDED_KEY_BIT
from simdat_ids.detection.signals import SignalSpec
from simdat_ids.errors import ProfileError
from simdat_ids.rules.secoc_rule import SecuredMessage
from simdat_vehicle.schema import error_lines, load_mapping, validate_config

RPM = 2.0 * math.pi / 60.0  # rad/s per rpm


class ProfileWarning(UserWarning):
    """Something of the profile's DBC was skipped (the rest is used)."""


@dataclass(frozen=True)
class DecoupledState:
    """Signal values that mean the engine is decoupled (clutch pressed, neutral, park)."""

    signal: str
    values: tuple[float, ...]
    max_age_s: float = 2.0  # a state message may be slow (GEAR_PACKET: 1 Hz)


@dataclass(frozen=True)
class Converter:
    """Torque-converter slip band (automatic): below lock-up speed, and within
    ``release_hold_s`` [s] of a frame of a ``release`` signal holding one of its values
    (signal, values), where the TCM may have opened lock-up (braking, closed throttle)."""

    lockup_min_speed_mps: float
    min_speed_ratio: float  # lowest turbine / engine speed ratio while slipping in motion
    stall_speed_radps: float
    release: tuple[tuple[str, tuple[float, ...]], ...] = ()
    release_hold_s: float = 1.5


@dataclass(frozen=True)
class ShiftCause:
    """Without a gear signal, a downshift needs a cause (rules/shift_cause.py): a rise of a
    demand signal (pedal, torque) within ``window_s`` [s], or the engine low in its gear
    (coasting down, below ``coast_max_radps``, the prior that training may raise).
    ``auto_mode`` (signal, values, max age [s]): the selector modes in which the box shifts
    by itself (None: always)."""

    demand: tuple[str, ...]
    window_s: float
    coast_max_radps: float = 0.0
    max_age_s: float = 0.1
    auto_mode: DecoupledState | None = None  # here: the values are the automatic modes


@dataclass(frozen=True)
class IntegrityCheck:
    """Checksum and/or counter of one message (kinds: toyota, honda, autosar_e2e_p1)."""

    message: str
    frame_key: int
    length: int  # DLC of the message [bytes]
    checksum: str | None
    checksum_spec: SignalSpec | None
    counter_spec: SignalSpec | None
    counter_modulo: int
    data_id: int


@dataclass(frozen=True)
class EngineCoupling:
    """Eq. 4 of the paper, |omega_eng - omega_wheel * i_gear * i_final| <= eps, with the gear
    tracked as a state over time (rules/gear_tracker.py). Speeds in rad/s."""

    engine_speed: str
    gear: str | None
    wheel_speeds: tuple[str, ...]
    gear_ratios: dict[int, float]
    final_drive_ratio: float
    tyre_radius_m: float
    min_speed_mps: float
    max_age_s: float
    target_gear: str | None = None  # gear being shifted into (== gear when not shifting)
    transmission: str = 'dct'  # automatic | manual | dct
    idle_speed_radps: float = 0.0
    max_speed_radps: float = math.inf  # redline / fuel cut-off
    max_accel_radps2: float = math.inf  # free engine: peak torque / inertia
    shift_time_s: float = 0.5  # longest time the engine speed is between two gears' lines
    settle_s: float = 0.0  # with target_gear: between-lines time after a reported change
    min_gear_dwell_s: float = 0.1  # no gear signal: time on a new line before adopting it
    sample_skew_s: float = 0.0  # engine vs wheel sample time difference allowed for [s]
    max_gear_step: int = 2
    min_tolerance_radps: float = 0.0  # floor of the calibrated tolerance
    relative_tolerance: float = 0.0  # band +- this fraction of each gear's line (tyre radius)
    clutch: DecoupledState | None = None
    neutral: DecoupledState | None = None
    converter: Converter | None = None
    shift_cause: ShiftCause | None = None

    @property
    def overall_ratios(self) -> tuple[float, ...]:
        """Gear x final drive, in gear order."""
        return tuple(self.gear_ratios[g] * self.final_drive_ratio
                     for g in sorted(self.gear_ratios))


@dataclass(frozen=True)
class ConsistencyGroup:
    """Signals that measure the same speed and must agree (spread in SI units)."""

    name: str
    signals: tuple[str, ...]
    max_age_s: float
    min_tolerance: float = 0.0  # physical floor of the spread tolerance [SI]


@dataclass(frozen=True)
class RateLimit:
    """|d signal / dt| bound [SI unit / s]; None = calibrate from the training set."""

    signal: str
    max_rate_per_s: float | None


@dataclass(frozen=True)
class Profile:
    """A resolved profile: signal layouts by the names the profile uses, rule settings."""

    name: str
    signals: dict[str, SignalSpec]
    auto_byte_fields: bool = False
    min_frames: int = 20
    aperiodic_jitter_fraction: float = 0.5
    min_tolerance_s: float = 0.0  # floor of the early/late tolerances [s]
    margin_fraction: float = 0.1
    learn_byte_states: bool = True
    window_s: float = 0.1
    count_margin: int = 2
    quantile: float = 0.99
    tolerance_scale: float = 1.0
    engine: EngineCoupling | None = None
    consistency_groups: tuple[ConsistencyGroup, ...] = ()
    rate_limits: tuple[RateLimit, ...] = ()
    secoc_messages: tuple[SecuredMessage, ...] = ()
    secoc_window_ticks: int = 3
    integrity: tuple[IntegrityCheck, ...] = ()
    fit: FitSettings = FitSettings()
    provenance: dict[str, str] = field(default_factory=dict, compare=False)
    warnings: tuple[str, ...] = field(default=(), compare=False)
    source: str = field(default='', compare=False)




def load_profile(path: str | Path) -> Profile:
    """Read, validate and resolve a profile YAML (raises ProfileError with one line)."""
    path = Path(path)
    doc = load_mapping(path, error=ProfileError)
    profile = parse_profile(doc, path)
    for line in profile.warnings:
        warnings.warn(line, ProfileWarning, stacklevel=2)
    return profile


def parse_profile(doc: dict[str, Any], path: Path) -> Profile:
    """A validated, DBC-resolved Profile from a parsed YAML mapping."""
    where = str(path)
    model = validate_config(ps.ProfileModel, doc, where, error=ProfileError)
    dbc_path = _dbc_path(model.dbc, path, where) if model.dbc is not None else None
    dbc = _load(dbc_path, where) if dbc_path is not None else None
    signals: dict[str, SignalSpec] = {}
    for k, item in enumerate(model.signals):
        key = f'{where}: signals[{k}]'
        if isinstance(item, str):
            if dbc is None:
                raise ProfileError(f'{key}: {item!r} needs a dbc (or give a bit layout)')
            try:
                full = dbc.resolve(item)
            except ProfileError as err:
                raise ProfileError(f'{key}: {err}') from err
            signals[item] = _renamed(dbc.signals[full], item)
        else:
            spec = _layout(_layout_model(item, where, k), key)
            signals[spec.name] = spec
    if model.all_dbc_signals and dbc is not None:
        signals = {**dbc.signals, **signals}
    kin = model.kinematic
    engine = (_engine(kin.engine, signals, f'{where}: kinematic.engine')
              if kin.engine is not None and kin.engine.enabled else None)
    groups = []
    for k, g in enumerate(kin.consistency_groups):
        for s in g.signals:
            _require_signal(s, signals, f'{where}: kinematic.consistency_groups[{k}].signals')
        groups.append(ConsistencyGroup(g.name, tuple(g.signals), g.max_age_s, g.min_tolerance))
    limits = []
    for k, r in enumerate(kin.rate_limits):
        _require_signal(r.signal, signals, f'{where}: kinematic.rate_limits[{k}].signal')
        limits.append(RateLimit(r.signal, r.max_rate_per_s))
    secured = _secoc(model.secoc.messages, dbc_path, f'{where}: secoc')
    checks = tuple(_integrity(item, dbc, dbc_path, f'{where}: integrity[{k}]')
                   for k, item in enumerate(model.integrity))
    return Profile(
        name=model.name,
        signals=signals,
        auto_byte_fields=model.auto_byte_fields,
        min_frames=model.periodicity.min_frames,
        aperiodic_jitter_fraction=model.periodicity.aperiodic_jitter_fraction,
        min_tolerance_s=model.periodicity.min_tolerance_s,
        margin_fraction=model.range.margin_fraction,
        learn_byte_states=model.range.learn_byte_states,
        window_s=model.burst.window_s,
        count_margin=model.burst.count_margin,
        quantile=model.calibration.quantile,
        tolerance_scale=model.calibration.scale,
        engine=engine,
        consistency_groups=tuple(groups),
        rate_limits=tuple(limits),
        secoc_messages=secured,
        secoc_window_ticks=model.secoc.window_ticks,
        integrity=checks,
        fit=parse_fit(model.fit, where),
        provenance=dict(model.provenance),
        warnings=dbc.warnings if dbc is not None else (),
        source=path.name,
    )


def _load(dbc_path: Path, where: str) -> DbcSignals:
    try:
        return load_dbc(dbc_path)
    except ProfileError as err:
        raise ProfileError(f'{where}: dbc: {err}') from err


def _renamed(spec: SignalSpec, name: str) -> SignalSpec:
    return replace(spec, name=name)


def _require_signal(name: str, signals: dict[str, SignalSpec], where: str) -> None:
    if name not in signals:
        raise ProfileError(f'{where}: signal {name!r} is not listed under signals')


def _dbc_path(entry: str | ps.PackagedFile, profile_path: Path, where: str) -> Path:
    if isinstance(entry, str):
        return (profile_path.parent / entry).resolve()
    try:
        spec = importlib.util.find_spec(entry.package)
    except (ImportError, ValueError):
        spec = None
    if spec is None or not spec.submodule_search_locations:
        raise ProfileError(f'{where}: dbc.package: {entry.package!r} is not importable')
    return Path(list(spec.submodule_search_locations)[0]) / entry.path


def _secoc(names: tuple[str, ...], dbc: Path | None, where: str
           ) -> tuple[SecuredMessage, ...]:
    if not names:
        return ()
    if dbc is None:
        raise ProfileError(f'{where}.messages: need a dbc (the SecOC layouts come from it)')
    from simdat_vehicle.can.database import VehicleNetwork
    from simdat_vehicle.errors import VehicleError

    try:
        network = VehicleNetwork.load(dbc)
    except VehicleError as err:
        raise ProfileError(f'{where}: {err}') from err
    out = []
    for k, name in enumerate(names):
        try:
            spec = network.spec(str(name))
        except VehicleError as err:
            raise ProfileError(f'{where}.messages[{k}]: {err}') from err
        if spec.secoc_layout is None:
            raise ProfileError(f'{where}.messages[{k}]: {name} has no SecOC attributes in the '
                               'DBC')
        message = network.database.get_message_by_name(str(name))
        key = spec.frame_id | (EXTENDED_KEY_BIT if message.is_extended_frame else 0)
        out.append(SecuredMessage(spec.name, key, spec.secoc_layout))
    return tuple(out)


def _layout_model(item: dict[str, Any], where: str, k: int) -> ps.LayoutSignal:
    """signals[k] as a bit layout, errors as ``<file>: signals[k].<key>: <reason>``."""
    try:
        return ps.LayoutSignal.model_validate(item)
    except ValidationError as err:
        line = error_lines(err, '', ps.LayoutSignal)[0]
        raise ProfileError(f'{where}: signals[{k}].{line[2:]}') from err


def _layout(item: ps.LayoutSignal, where: str) -> SignalSpec:
    spec = SignalSpec(
        name=item.name,
        frame_key=item.id | (EXTENDED_KEY_BIT if item.extended else 0),
        start_bit=item.start_bit,
        length=item.length,
        big_endian=item.byte_order == 'big_endian',
        signed=item.signed,
        scale=item.scale,
        offset=item.offset,
        minimum=item.min,
        maximum=item.max,
        unit=item.unit,
    )
    if spec.bytes_needed > 8:
        raise ProfileError(f'{where}: start_bit/length: layout does not fit in 8 bytes')
    return spec


def _decoupled(doc: ps.DecoupledState | None, signals: dict[str, SignalSpec], where: str
               ) -> DecoupledState | None:
    if doc is None:
        return None
    _require_signal(doc.signal, signals, f'{where}.signal')
    return DecoupledState(doc.signal, tuple(doc.decoupled_values), doc.max_age_s)


def _release(items: tuple[ps.LockupRelease, ...], signals: dict[str, SignalSpec], where: str
             ) -> tuple[tuple[str, tuple[float, ...]], ...]:
    for k, item in enumerate(items):
        _require_signal(item.signal, signals, f'{where}[{k}].signal')
    return tuple((item.signal, tuple(item.values)) for item in items)


def _engine(doc: ps.Engine, signals: dict[str, SignalSpec], where: str) -> EngineCoupling:
    assert doc.engine_speed is not None  # the schema requires it when enabled
    _require_signal(doc.engine_speed, signals, f'{where}.engine_speed')
    if doc.gear is not None:
        _require_signal(doc.gear, signals, f'{where}.gear')
    if doc.target_gear is not None:
        _require_signal(doc.target_gear, signals, f'{where}.target_gear')
    for k, w in enumerate(doc.wheel_speeds):
        _require_signal(w, signals, f'{where}.wheel_speeds[{k}]')
    conv = doc.converter
    cause = None
    if doc.shift_cause is not None:
        sc = doc.shift_cause
        for k, name in enumerate(sc.demand):
            _require_signal(name, signals, f'{where}.shift_cause.demand[{k}]')
        mode = None
        if sc.auto_mode is not None:
            _require_signal(sc.auto_mode.signal, signals,
                            f'{where}.shift_cause.auto_mode.signal')
            mode = DecoupledState(sc.auto_mode.signal, tuple(sc.auto_mode.values),
                                  sc.auto_mode.max_age_s)
        cause = ShiftCause(tuple(sc.demand), sc.window_s, sc.coast_downshift_max_rpm * RPM,
                           sc.max_age_s, mode)
    return EngineCoupling(
        engine_speed=doc.engine_speed,
        gear=doc.gear,
        wheel_speeds=tuple(doc.wheel_speeds),
        gear_ratios={int(g): float(r) for g, r in sorted(doc.gear_ratios.items())},
        final_drive_ratio=doc.final_drive_ratio,
        tyre_radius_m=doc.tyre_radius_m,
        min_speed_mps=doc.min_speed_mps,
        max_age_s=doc.max_age_s,
        target_gear=doc.target_gear,
        transmission=doc.transmission,
        idle_speed_radps=doc.idle_speed_rpm * RPM,
        max_speed_radps=math.inf if doc.max_speed_rpm is None else doc.max_speed_rpm * RPM,
        max_accel_radps2=(math.inf if doc.max_engine_accel_rpm_per_s is None
                          else doc.max_engine_accel_rpm_per_s * RPM),
        shift_time_s=doc.shift_time_s,
        settle_s=doc.settle_s,
        min_gear_dwell_s=doc.min_gear_dwell_s,
        sample_skew_s=doc.sample_skew_s,
        max_gear_step=doc.max_gear_step,
        min_tolerance_radps=doc.min_tolerance_rpm * RPM,
        relative_tolerance=doc.relative_tolerance,
        clutch=_decoupled(doc.clutch, signals, f'{where}.clutch'),
        neutral=_decoupled(doc.neutral, signals, f'{where}.neutral'),
        converter=None if conv is None else Converter(
            conv.lockup_min_speed_mps, conv.min_speed_ratio, conv.stall_speed_rpm * RPM,
            _release(conv.release, signals, f'{where}.converter.release'),
            conv.release_hold_s),
        shift_cause=cause,
    )


_CHECKSUM_DEFAULT = {'toyota': 'CHECKSUM', 'honda': 'CHECKSUM'}


def _integrity(item: ps.Integrity, dbc: DbcSignals | None, dbc_path: Path | None, where: str
               ) -> IntegrityCheck:
    if dbc is None:
        raise ProfileError(f'{where}.message: needs a dbc (layouts come from it)')
    if item.message not in dbc.messages:
        raise ProfileError(f'{where}.message: {item.message!r} is not a message of the DBC')
    key, length = dbc.messages[item.message]

    def spec_of(name: str | None, sub: str) -> SignalSpec | None:
        if name is None:
            return None
        full = f'{item.message}.{name}'
        if full not in dbc.signals:
            raise ProfileError(f'{where}.{sub}: {item.message} has no signal {name!r}')
        return dbc.signals[full]

    checksum_name = item.checksum_signal or _CHECKSUM_DEFAULT.get(item.checksum or '')
    checksum = spec_of(checksum_name, 'checksum_signal') if item.checksum else None
    counter = spec_of(item.counter_signal, 'counter_signal')
    if item.checksum == 'autosar_e2e_p1':
        assert checksum is not None
        if checksum.length != 8 or checksum.big_endian or checksum.start_bit % 8:
            raise ProfileError(f'{where}.checksum_signal: an E2E CRC-8 must be one whole byte')
    if item.checksum == 'honda' and checksum is not None and checksum.length != 4:
        raise ProfileError(f'{where}.checksum_signal: the Honda checksum is 4 bits')
    if item.counter_modulo is not None:
        modulo = item.counter_modulo
    elif item.checksum == 'autosar_e2e_p1':
        modulo = 15
    else:
        modulo = 1 << counter.length if counter is not None else 0
    data_id = item.data_id
    if data_id is None and item.checksum == 'autosar_e2e_p1':
        data_id = _e2e_data_id(dbc_path, item.message, key & 0x1FFFFFFF)
    return IntegrityCheck(item.message, key, length, item.checksum, checksum, counter,
                          modulo, data_id if data_id is not None else 0)


def _e2e_data_id(dbc_path: Path | None, message: str, frame_id: int) -> int:
    """The DBC's E2EDataId attribute of ``message`` (the simulator's convention), else the id."""
    if dbc_path is None:
        return frame_id & 0xFFFF
    import cantools

    from simdat_ids.detection.dbc import dbc_text

    attr = None
    try:
        db = cantools.database.load_string(dbc_text(dbc_path), database_format='dbc',
                                           strict=False)
        if isinstance(db, cantools.database.can.Database):
            specifics = db.get_message_by_name(message).dbc
            attr = specifics.attributes.get('E2EDataId') if specifics is not None else None
    except (KeyError, cantools.database.errors.Error):
        attr = None
    return int(attr.value) if attr is not None else frame_id & 0xFFFF
