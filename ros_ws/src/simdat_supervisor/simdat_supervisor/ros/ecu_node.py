"""`ros2 run simdat_supervisor ecu -p ecu_name:=ecu_1`: an extra load ECU as a lockstep client.

The node ``ecu_<x>`` serves ``/simdat/ecu_<x>/step`` (the node name and service follow the
``ecu_name`` parameter, so it is read from the command line before the node exists) and
queues one frame of each configured DBC message per tick (``can/ecu_client``).
"""

from __future__ import annotations

import sys

from simdat_msgs.msg import EcuState
from simdat_msgs.srv import EcuStep
from simdat_supervisor.can.ecu_client import ECU_CLIENT_NAME, EcuClient
from simdat_supervisor.errors import SimdatError
from simdat_vehicle.ros.node_params import ParamSpec
from simdat_vehicle.ros.step_service_node import run_client_node

DEFAULT_NAME = 'ecu_1'
ECU_PARAMS = (
    ParamSpec('ecu_name', DEFAULT_NAME, 'client name ecu_<x>: the node and its step service '
              'take that name'),
    ParamSpec('messages', '', 'DBC messages to send every tick, comma-separated; empty: '
              'every message the vehicle\'s ECUs schedule'),
)


def ecu_name(argv: list[str]) -> str:
    """The ``ecu_name:=NAME`` value of a ROS command line ('' if not given; the last wins)."""
    name = ''
    for token in argv:
        if token.startswith('ecu_name:='):
            name = token[len('ecu_name:='):]
    return name


def main(args: list[str] | None = None) -> None:
    """Run an extra load ECU as a lockstep node (ros2 run simdat_supervisor ecu)."""
    name = ecu_name(sys.argv[1:] if args is None else args) or DEFAULT_NAME
    if not ECU_CLIENT_NAME.match(name):  # before it becomes a node name: one line, exit 2
        print(f'error: ecu_name: {name!r} is not an extra ECU client name (ecu_<x>, lower '
              'case)', file=sys.stderr)
        sys.exit(2)
    run_client_node(name, EcuStep, EcuState, EcuClient, args, core_params=ECU_PARAMS,
                    fatal_errors=(SimdatError,))


if __name__ == '__main__':
    main()
