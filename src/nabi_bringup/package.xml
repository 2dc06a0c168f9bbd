<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>nabi_bringup</name>
  <version>0.1.0</version>
  <description>NABi-2 bringup: Python start scripts for the simulated and the real robot graph, YAML configuration, teleop, MCAP recording and analysis tools.</description>
  <maintainer email="maintainers@nabi-stack.org">NABi-2 stack maintainers</maintainer>
  <license>BSD-3-Clause</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>nabi_msgs</exec_depend>
  <exec_depend>nabi_hw</exec_depend>
  <exec_depend>nabi_sim</exec_depend>
  <exec_depend>nabi_estimation</exec_depend>
  <exec_depend>nabi_control</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>nabi_testing</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
