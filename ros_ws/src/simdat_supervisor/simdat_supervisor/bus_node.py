"""`ros2 run simdat_supervisor bus`: the CAN interconnect's bus node as a lockstep client."""

from __future__ import annotations

from simdat_msgs.msg import BusState
from simdat_msgs.srv import BusStep
from simdat_supervisor.bus_client import BusClient
from simdat_vehicle.step_service_node import run_client_node


def main(args: list[str] | None = None) -> None:
    run_client_node('bus', BusStep, BusState, BusClient, args)


if __name__ == '__main__':
    main()
