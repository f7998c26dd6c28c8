"""`ros2 run simdat_vehicle sensor`: the sensor ECU as a lockstep client."""

from __future__ import annotations

from simdat_msgs.msg import SensorState
from simdat_msgs.srv import SensorStep
from simdat_vehicle.sensor_ecu import SensorEcu
from simdat_vehicle.step_service_node import run_client_node


def main(args: list[str] | None = None) -> None:
    run_client_node('sensor', SensorStep, SensorState, SensorEcu, args)


if __name__ == '__main__':
    main()
