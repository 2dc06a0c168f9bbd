<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>nabi_sim</name>
  <version>0.1.0</version>
  <description>NABi-2 MuJoCo simulation: the physics and actuator core and the node that stands in for the hardware managers.</description>
  <maintainer email="maintainers@nabi-stack.org">NABi-2 stack maintainers</maintainer>
  <license>BSD-3-Clause</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>nabi_msgs</exec_depend>
  <exec_depend>nabi_hw</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-pil</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>pinocchio</test_depend>
  <test_depend>geometry_msgs</test_depend>
  <test_depend>python3-yaml</test_depend>
  <test_depend>nabi_testing</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
