<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>nabi_estimation</name>
  <version>0.1.0</version>
  <description>NABi-2 state estimation: error-state EKF fusing IMU and leg kinematics (Bloesch et al. 2012), proprioceptive contact detection, the kinematic baseline estimator, and the estimator node.</description>
  <maintainer email="maintainers@nabi-stack.org">NABi-2 stack maintainers</maintainer>
  <license>BSD-3-Clause</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>nabi_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>pinocchio</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>nabi_sim</test_depend>
  <test_depend>python3-filterpy</test_depend>
  <test_depend>python3-scipy</test_depend>
  <test_depend>nabi_control</test_depend>
  <test_depend>geometry_msgs</test_depend>
  <test_depend>nabi_testing</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
