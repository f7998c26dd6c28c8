"""The registry of lockstep clients: name, step service, state message and in-process core.

Besides the registered clients, any name ``ids_<x>`` or ``<x>_ids`` is an IDS client: it speaks
the IDS step protocol (``simdat_msgs/srv/IdsStep`` on ``/simdat/<name>/step``, state
``simdat_msgs/msg/IdsState`` recorded on ``/simdat/<name>/state``). ``ids_<x>`` names are the
scenario's plug-in detectors (``ids.detector``), served by ``ros2 run simdat_ids ids -p
detector:=<name>`` (and built in-process); any other node serving that service may join a
lockstep graph under such a name (README, "Bring your own IDS").

Any name ``ecu_<x>`` is an extra load ECU (``can/ecu_client``, ``ros2 run simdat_supervisor ecu
-p ecu_name:=ecu_<x>``): it queues one frame of each of the vehicle's scheduled DBC messages
per tick, for growth measurements with more client nodes (bench/scaling.py).
"""

from __future__ import annotations

import functools
import re
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any, Callable

from simdat_ids.attacks.attacker_client import AttackerClient, AttackState
from simdat_ids.detection.ids_client import IdsClient, detector_clients
from simdat_ids.detection.ids_state import IdsState
from simdat_supervisor.can.bus_client import BusClient, BusState
from simdat_supervisor.can.ecu_client import ECU_CLIENT_NAME, EcuClient, EcuState
from simdat_supervisor.errors import ConfigError
from simdat_vehicle.brake.ecu import BrakeEcu
from simdat_vehicle.ecu_states import BrakeState, PowertrainState, SensorState
from simdat_vehicle.powertrain.ecu import PowertrainEcu
from simdat_vehicle.protocol.step import StepClient
from simdat_vehicle.scenario.config import ScenarioConfig
from simdat_vehicle.sensor.ecu import SensorEcu


@dataclass(frozen=True, slots=True)
class ClientSpec:
    """A lockstep client: its name, the executable that serves it, its service and state types, its
    in-process core."""
    name: str
    package: str          # ROS package whose executable serves the client
    executable: str       # console entry point (``ros2 run <package> <executable>``)
    service_type: str     # simdat_msgs/srv/<X>Step
    state_type: str       # simdat_msgs/msg/<X>State
    state_class: type
    factory: Callable[..., StepClient[Any]]  # (scenario, **client_params(config)[name])
    rx_ids: frozenset[int] | None = None  # CAN ids the client reads; None: every frame
    actors: bool = False  # the client reads the world's actors (the others get none)

    @property
    def service_name(self) -> str:
        """The client's step service."""
        return f'/simdat/{self.name}/step'

    @property
    def state_topic(self) -> str:
        """The topic its committed state is published on."""
        return f'/simdat/{self.name}/state'


CLIENTS: dict[str, ClientSpec] = {spec.name: spec for spec in (
    ClientSpec('attacker', 'simdat_ids', 'attacker', 'simdat_msgs/srv/AttackStep',
               'simdat_msgs/msg/AttackState', AttackState, AttackerClient),
    ClientSpec('brake', 'simdat_vehicle', 'brake', 'simdat_msgs/srv/BrakeStep',
               'simdat_msgs/msg/BrakeState', BrakeState, BrakeEcu, BrakeEcu.rx_ids),
    ClientSpec('bus', 'simdat_supervisor', 'bus', 'simdat_msgs/srv/BusStep',
               'simdat_msgs/msg/BusState', BusState, BusClient),
    ClientSpec('ids', 'simdat_ids', 'ids', 'simdat_msgs/srv/IdsStep',
               'simdat_msgs/msg/IdsState', IdsState, IdsClient),
    ClientSpec('powertrain', 'simdat_vehicle', 'powertrain', 'simdat_msgs/srv/PowertrainStep',
               'simdat_msgs/msg/PowertrainState', PowertrainState, PowertrainEcu,
               PowertrainEcu.rx_ids),
    ClientSpec('sensor', 'simdat_vehicle', 'sensor', 'simdat_msgs/srv/SensorStep',
               'simdat_msgs/msg/SensorState', SensorState, SensorEcu, SensorEcu.rx_ids,
               actors=True),
)}

DEFAULT_CLIENTS = ('brake', 'bus', 'ids', 'powertrain', 'sensor')


IDS_CLIENT_NAME = re.compile(r'^(ids_[a-z0-9_]+|[a-z0-9_]+_ids)$')
"""Names of IDS-protocol clients beyond the registered ones (plug-ins and outside nodes)."""


def default_clients(scenario: ScenarioConfig) -> tuple[str, ...]:
    """The clients a scenario needs: the vehicle, bus and IDS, plus the attacker if it attacks,
    plus one client per plug-in detector of ``ids.detector``."""
    return tuple(sorted(DEFAULT_CLIENTS + (('attacker',) if scenario.attacks else ())
                        + detector_clients(scenario)))


def ids_client_spec(name: str) -> ClientSpec:
    """The spec of an IDS-protocol client ``name`` (in-process: the scenario's plug-in of that
    name; in lockstep: whatever node serves /simdat/<name>/step)."""
    return ClientSpec(name, 'simdat_ids', 'ids', 'simdat_msgs/srv/IdsStep',
                      'simdat_msgs/msg/IdsState', IdsState,
                      functools.partial(IdsClient, detector=name))


def ecu_client_spec(name: str) -> ClientSpec:
    """The spec of an extra load ECU client ``name`` (ecu_<x>)."""
    return ClientSpec(name, 'simdat_supervisor', 'ecu', 'simdat_msgs/srv/EcuStep',
                      'simdat_msgs/msg/EcuState', EcuState,
                      functools.partial(EcuClient, ecu_name=name), EcuClient.rx_ids)


def client_spec(name: str) -> ClientSpec | None:
    """A registered client's spec, an IDS-protocol client's, an extra ECU's, or None for an
    unknown name."""
    if name in CLIENTS:
        return CLIENTS[name]
    if IDS_CLIENT_NAME.match(name):
        return ids_client_spec(name)
    return ecu_client_spec(name) if ECU_CLIENT_NAME.match(name) else None


def outside_clients(names: Iterable[str], scenario: ScenarioConfig) -> tuple[str, ...]:
    """IDS-protocol clients the scenario does not define (not ``ids``, not one of its
    ``ids.detector`` plug-ins): nodes outside the project that a lockstep run waits for
    instead of starting them."""
    planned = set(detector_clients(scenario)) | set(CLIENTS)
    return tuple(sorted(n for n in set(names) if IDS_CLIENT_NAME.match(n) and n not in planned))


def client_specs(names: tuple[str, ...] | list[str]) -> tuple[ClientSpec, ...]:
    """Specs of the named clients in sorted order (the commit order of DESIGN.md)."""
    unknown = sorted(n for n in set(names) if client_spec(n) is None)
    if unknown:
        raise ConfigError(f'clients: unknown client {unknown[0]!r} '
                          f'(known: {", ".join(sorted(CLIENTS))}, an IDS client ids_<x> / '
                          '<x>_ids, or an extra ECU ecu_<x>)')
    if len(set(names)) != len(names):
        raise ConfigError('clients: a client is listed twice')
    if not names:
        raise ConfigError('clients: at least one client is needed')
    specs = [client_spec(name) for name in sorted(names)]
    return tuple(s for s in specs if s is not None)
