<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>simdat_vehicle</name>
  <version>0.1.0</version>
  <description>SimDAT-AV virtual vehicle: scenario backend, powertrain, brake and sensor ECUs.</description>
  <maintainer email="dev@simdat-av.invalid">SimDAT-AV developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>simdat_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-pydantic</exec_depend>
  <exec_depend>python3-cantools-pip</exec_depend>
  <exec_depend>python3-cryptography</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>
  <exec_depend>python3-highway-env-pip</exec_depend>
  <exec_depend>python3-gymnasium-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <test_depend>python3-opendbc-pip</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
