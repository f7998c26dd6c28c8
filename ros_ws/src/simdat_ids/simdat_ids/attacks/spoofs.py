"""What every spoof attack overrides, per CAN database.

A spoof rewrites signals of one victim message; which message and which signals depends on the
vehicle's DBC (the simdat DBC of the default preset, opendbc's toyota_new_mc_pt on the RAV4).
An attack whose victim message the vehicle's DBC lacks cannot act on that bus: the scenario is
refused before the run (it would otherwise silence the victim and inject nothing).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import PurePath
from typing import Any

from simdat_vehicle.can.database import VehicleNetwork
from simdat_vehicle.errors import NetworkError

# BRAKE_MODULE.BRAKE_PRESSURE counts per Pa, as the RAV4 brake ECU encodes it
# (simdat_vehicle.brake.ecu.TOYOTA_BRAKE_PRESSURE_PER_PA; the DBC gives the signal no unit).
_TOYOTA_BRAKE_PRESSURE_PER_PA = 1e-4


@dataclass(frozen=True, slots=True)
class Override:
    """Attack parameter ``param`` (default ``default``, in its unit; None: always the default)
    written to ``signals`` after multiplying by ``scale`` (parameter unit -> signal unit)."""
    param: str | None
    default: float
    signals: tuple[str, ...]
    scale: float = 1.0

    def value(self, params: Mapping[str, Any]) -> float:
        """The signal value the attack writes, from the entry's parameters."""
        raw = self.default if self.param is None else params.get(self.param, self.default)
        return float(raw) * self.scale


@dataclass(frozen=True, slots=True)
class Spoof:
    """The victim message of a spoof, its overrides and the companions a masquerade keeps
    consistent with it (message -> overrides)."""
    message: str
    overrides: tuple[Override, ...]
    companions: tuple[tuple[str, tuple[Override, ...]], ...] = ()


_WHEELS = ('FL', 'FR', 'RL', 'RR')
SPOOFS: dict[str, dict[str, Spoof]] = {
    'simdat_vehicle.dbc': {
        'rpm_spoof': Spoof('ENGINE_DATA', (Override('rpm', 6500.0, ('EngineSpeed',)),)),
        'speed_spoof': Spoof(
            'WHEEL_SPEEDS',
            (Override('speed_kmh', 150.0, tuple(f'WheelSpeed{w}' for w in _WHEELS)),),
            (('VEHICLE_SPEED', (Override('speed_kmh', 150.0, ('VehicleSpeed',)),)),)),
        'brake_spoof': Spoof('BRAKE_STATUS', (
            Override('pressure_pa', 1.5e7, ('BrakeLinePressure',)),
            Override('decel_mps2', 9.0, ('BrakeDecel',)))),
        'ghost_target': Spoof('RADAR_OBJECT', (
            Override('range_m', 8.0, ('ObjRange',)),
            Override('range_rate_mps', -10.0, ('ObjRangeRate',)),
            Override('valid', 1.0, ('ObjValid',)))),
        'secoc_forgery': Spoof('AEB_COMMAND', (
            Override('decel_mps2', 9.0, ('AEB_DecelRequest',)),
            Override('active', 1.0, ('AEB_Active',)))),
        'secoc_replay': Spoof('AEB_COMMAND', ()),
    },
    # opendbc toyota_new_mc_pt: the signals the RAV4 ECUs send (simdat_vehicle brake/powertrain
    # ecu.py). No radar object or SecOC-protected AEB message exists on that bus.
    'toyota_new_mc_pt.dbc': {
        'rpm_spoof': Spoof('ENGINE_RPM', (Override('rpm', 6500.0, ('RPM',)),)),
        'speed_spoof': Spoof(
            'WHEEL_SPEEDS',
            (Override('speed_kmh', 150.0, tuple(f'WHEEL_SPEED_{w}' for w in _WHEELS)),),
            (('SPEED', (Override('speed_kmh', 150.0, ('SPEED',)),)),)),
        'brake_spoof': Spoof('BRAKE_MODULE', (
            Override('pressure_pa', 1.5e7, ('BRAKE_PRESSURE',), _TOYOTA_BRAKE_PRESSURE_PER_PA),
            Override(None, 1.0, ('BRAKE_PRESSED',)))),
    },
}
"""Spoof attack type -> what it overrides, per DBC file name."""

SPOOF_TYPES = tuple(SPOOFS['simdat_vehicle.dbc'])
"""Every attack type that rewrites a victim message (the catalogue's spoofs)."""


def dbc_name(network: VehicleNetwork) -> str:
    """The file name of a network's DBC (the key of SPOOFS)."""
    return PurePath(network.source).name


def spoof_of(attack_type: str, network: VehicleNetwork) -> Spoof | None:
    """What an attack of this type overrides on this network's bus.

    None for attack types that target no message (flooding, fuzzing, ...) and for spoofs the
    network cannot carry (see :func:`unsupported`)."""
    return SPOOFS.get(dbc_name(network), {}).get(attack_type)


def unsupported(attack_type: str, network: VehicleNetwork) -> str | None:
    """Why a spoof cannot act on this network's bus (None: it can, or it is no spoof)."""
    if attack_type not in SPOOF_TYPES:
        return None
    table = SPOOFS.get(dbc_name(network))
    if table is None:
        return f'{attack_type} has no victim message defined for {dbc_name(network)}'
    spoof = table.get(attack_type)
    if spoof is None:
        return (f'{attack_type} cannot act on the {dbc_name(network)} bus (it has no '
                f'{SPOOFS["simdat_vehicle.dbc"][attack_type].message} message); spoofs there: '
                f'{", ".join(table)}')
    try:
        network.spec(spoof.message)
    except NetworkError as err:  # a table naming a message its DBC lacks
        return str(err)
    return None
