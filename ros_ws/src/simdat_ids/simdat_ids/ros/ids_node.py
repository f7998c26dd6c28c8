"""`ros2 run simdat_ids ids`: an IDS detector as a lockstep client.

Without ``detector`` the node is the client ``ids`` (the built-in rules). With
``-p detector:=ids_<x>`` it is the scenario's plug-in detector of that name: node
``ids_<x>`` serving ``/simdat/ids_<x>/step`` (the node name and service follow the parameter,
so it is read from the command line before the node exists).
"""

from __future__ import annotations

import sys

from simdat_ids.detection.ids_client import BUILTIN_CLIENT, IdsClient
from simdat_ids.errors import IdsError
from simdat_msgs.msg import IdsState
from simdat_msgs.srv import IdsStep
from simdat_vehicle.ros.node_params import ParamSpec
from simdat_vehicle.ros.step_service_node import run_client_node

DETECTOR_PARAM = ParamSpec(
    'detector', '', 'plug-in detector of the scenario\'s ids.detector to run (its client '
    'name ids_<x>; the node and its step service take that name); empty: the built-in rules')


def detector_name(argv: list[str]) -> str:
    """The ``detector:=NAME`` value of a ROS command line ('' if not given; the last wins)."""
    name = ''
    for token in argv:
        if token.startswith('detector:='):
            name = token[len('detector:='):]
    return name


def main(args: list[str] | None = None) -> None:
    """Run an IDS detector as a lockstep client node (ros2 run simdat_ids ids)."""
    name = detector_name(sys.argv[1:] if args is None else args) or BUILTIN_CLIENT
    run_client_node(name, IdsStep, IdsState, IdsClient, args, core_params=(DETECTOR_PARAM,),
                    fatal_errors=(IdsError,))  # a bad attacks:/ids: section: one line


if __name__ == '__main__':
    main()
