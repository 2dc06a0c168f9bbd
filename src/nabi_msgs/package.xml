<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>nabi_msgs</name>
  <version>0.1.0</version>
  <description>NABi-2 interfaces (joint commands in the BEAR modes, actuator status, contacts,
    gait and estimator state, gait and simulation services), the MJCF robot model that MuJoCo and
    pinocchio both load, and nabi_model, the ROS-free Python package that loads it.</description>
  <maintainer email="maintainers@nabi-stack.org">NABi-2 stack maintainers</maintainer>
  <license>BSD-3-Clause</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>ament_cmake_python</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>

  <depend>builtin_interfaces</depend>
  <depend>std_msgs</depend>
  <depend>geometry_msgs</depend>

  <exec_depend>rosidl_default_runtime</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <!-- mujoco and pin (pinocchio) come from PyPI, pinned in requirements.lock -->
  <exec_depend>pinocchio</exec_depend>
  <!-- the URDF is generated from the MJCF at build time with mujoco (PyPI, requirements.lock) -->

  <test_depend>ament_cmake_pytest</test_depend>
  <test_depend>tf2_msgs</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>nabi_testing</test_depend>

  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
