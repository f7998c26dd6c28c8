"""One identification of a benign log: drivetrain, signal dynamics and network, and the files
they become (what ``simdat identify`` runs).

The network part is ``identify.network.identify_network`` (per-id periods, send types,
jitter, skew, DLC, counters, checksums); where it is missing or fails on a log, the rest is
still written and the report says so.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from simdat_ids.detection.dbc import dbc_text
from simdat_ids.detection.frames import FrameBatch
from simdat_ids.errors import ProfileError
from simdat_ids.identify.drivetrain import DrivetrainFit, identify_drivetrain
from simdat_ids.identify.dynamics import RateFit, identify_dynamics, per_gear_engine_rates
from simdat_ids.identify.roles import Roles
from simdat_ids.identify.series import series


@dataclass(frozen=True)
class Identification:
    """Everything identified on the training frames of one log."""

    roles: Roles
    frames: int
    training_frames: int
    train_span_s: tuple[float, float]
    drivetrain: DrivetrainFit
    dynamics: tuple[RateFit, ...]
    gear_dynamics: tuple[RateFit | None, ...]
    network: Any = None
    network_status: str = ''
    notes: tuple[str, ...] = field(default=())

    def profile_fragment(self) -> dict[str, Any] | None:
        """The network part's IDS-profile entries (None without a network result); with the
        roles' DBC its counters and checksums become ``integrity:`` entries."""
        if self.network is None or not hasattr(self.network, 'profile_fragment'):
            return None
        return dict(self.network.profile_fragment(_database(self.roles.dbc_entry)))

    def timing_fragment(self) -> dict[str, Any] | None:
        """The network part's ECU timing (EcuTimingParams-shaped), None without one."""
        if self.network is None or not hasattr(self.network, 'timing_fragment'):
            return None
        return dict(self.network.timing_fragment())

    def to_json(self) -> dict[str, Any]:
        """A JSON-able summary (what ``--json`` prints)."""
        dt = self.drivetrain
        out: dict[str, Any] = {
            'frames': self.frames, 'training_frames': self.training_frames,
            'train_span_s': [round(x, 6) for x in self.train_span_s],
            'roles': {k: getattr(self.roles, k) for k in (
                'engine_speed', 'wheel_speeds', 'driven_wheels', 'vehicle_speed', 'gear',
                'target_gear', 'pedal', 'pedal_released', 'brake_pressure', 'brake_switches',
                'source')},
            'drivetrain': {
                'status': dt.status, 'tyre_radius_m': dt.tyre_radius_m,
                'tyre_radius_source': dt.tyre_radius_source,
                'gear_count': len(dt.gears),
                'mixture_components_by_bic': dt.components_chosen,
                'bic': [[k, round(b, 3)] for k, b in dt.bic],
                'steady_samples': dt.steady_samples, 'moving_samples': dt.moving_samples,
                'off_line_share': None if math.isnan(dt.off_line_share)
                else round(dt.off_line_share, 6),
                'gears': [{'gear': g.gear, 'locked': g.locked,
                           'overall_ratio': g.overall_ratio.to_json()} for g in dt.gears],
                'lines': [{'ratio_rad_per_m': ln.ratio_rad_per_m.to_json(),
                           'slip_mode': ln.slipping,
                           'coast_share': None if math.isnan(ln.coast_share)
                           else round(ln.coast_share, 4),
                           'reported_gear': ln.reported_gear} for ln in dt.lines],
                'slip_below_speed_mps': _j(dt.slip_below_speed_mps),
                'coast_source': dt.coast_source, 'coast_samples': dt.coast_samples,
                'released_samples': dt.released_samples, 'held_samples': dt.held_samples,
                'lockup_released_off_pedal': dt.lockup_released_off_pedal,
                'release_signals': list(dt.release_signals),
                'overrun_slip': _j(dt.overrun_slip),
                'idle_speed_rpm': _j(dt.idle_speed_rpm),
                'max_speed_seen_rpm': _j(dt.max_speed_rpm),
                'stall_speed_rpm_lower_bound': _j(dt.stall_speed_rpm),
                'tyre_scale': ({k: v.to_json() for k, v in dt.tyre_scale.items()}
                               if dt.tyre_scale else None),
                'notes': list(dt.notes),
            },
            'dynamics': [{'signal': r.signal, 'role': r.role, 'limit': r.limit.to_json(),
                          'q99': _r(r.q99), 'q999': _r(r.q999), 'max': _r(r.max),
                          'tail_mean_excess': _r(r.tail_mean_excess)}
                         for r in self.dynamics],
            'engine_rate_per_gear': [None if r is None else
                                     {'role': r.role, 'limit': r.limit.to_json(),
                                      'q99': _r(r.q99), 'max': _r(r.max)}
                                     for r in self.gear_dynamics],
            'network_status': self.network_status,
            'notes': list(self.notes),
        }
        if self.network is not None and hasattr(self.network, 'to_json'):
            out['network'] = self.network.to_json()
        return out


def _r(x: float) -> float | None:
    return None if not math.isfinite(x) else float(f'{x:.6g}')


def _j(f: Any) -> Any:
    return None if f is None else f.to_json()


def _network(batch: FrameBatch, train_end_ns: int | None) -> tuple[Any, str]:
    try:
        from simdat_ids.identify.network import identify_network
    except ImportError as err:
        return None, f'not available ({err})'
    return identify_network(batch, train_end_ns), 'identified'


def _database(entry: Any) -> Any:
    """The cantools database of a DBC path (leniently, as detection.dbc loads real-car DBCs);
    None for no DBC or one that does not load (the integrity entries are then left out)."""
    import cantools

    if not isinstance(entry, str) or not Path(entry).is_file():
        return None
    try:
        return cantools.database.load_string(dbc_text(Path(entry)), database_format='dbc',
                                             strict=False)
    except (ProfileError, cantools.database.errors.Error):
        return None


def identify(batch: FrameBatch, roles: Roles, train_end_ns: int | None,
             tyre_radius_m: float, tyre_radius_source: str, network: bool = True
             ) -> Identification:
    """Identify drivetrain, dynamics and (optionally) the network on the frames of ``batch``
    before ``train_end_ns`` (all frames when None)."""
    t0 = int(batch.time_ns.min()) if len(batch) else 0
    train = batch if train_end_ns is None else batch.take(
        np.nonzero(batch.time_ns < train_end_ns)[0])
    span = ((float(train.time_ns.min() - t0) / 1e9, float(train.time_ns.max() - t0) / 1e9)
            if len(train) else (math.nan, math.nan))
    dt = identify_drivetrain(batch, roles, train_end_ns, tyre_radius_m, tyre_radius_source)
    dyn = identify_dynamics(batch, roles, train_end_ns)
    per_gear: tuple[RateFit | None, ...] = ()
    if dt.ok and roles.engine_speed:
        engine = series(train, roles.signals[roles.engine_speed], roles.engine_speed)
        locked = [dt.line_times_ns[i] for g in dt.gears for i in g.lines[:1]]
        per_gear = per_gear_engine_rates(engine, locked, t0)
    net, status = (_network(batch, train_end_ns) if network else (None, 'not run'))
    return Identification(roles, len(batch), len(train), span, dt, dyn, per_gear, net, status)
