cmake_minimum_required(VERSION 3.8)
project(simdat_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/Actor.msg"
  "msg/AttackState.msg"
  "msg/BrakeState.msg"
  "msg/BusState.msg"
  "msg/CanFrame.msg"
  "msg/EcuState.msg"
  "msg/IdsAlert.msg"
  "msg/IdsState.msg"
  "msg/LiveRxFrame.msg"
  "msg/PowertrainState.msg"
  "msg/RadarTarget.msg"
  "msg/RunEnd.msg"
  "msg/SensorState.msg"
  "msg/WorldState.msg"
  "srv/AttackStep.srv"
  "srv/BrakeStep.srv"
  "srv/BusStep.srv"
  "srv/EcuStep.srv"
  "srv/IdsStep.srv"
  "srv/PowertrainStep.srv"
  "srv/SensorStep.srv"
  DEPENDENCIES std_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
