<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>tf2_msgs</name>
  <version>0.36.0</version>
  <description>The one message of ROS 2's tf2_msgs that the NABi-2 graph publishes
    (TFMessage, on /tf and /tf_static), for an environment of ROS 2 PyPI wheels, which carry no
    tf2_msgs. Same name and definition as upstream (ros2/geometry2), so the same type and type
    hash. scripts/nabi builds it only when no tf2_msgs is installed already (a full ROS 2
    install's wins), and its CMakeLists installs nothing when another tf2_msgs is on
    AMENT_PREFIX_PATH.</description>
  <maintainer email="maintainers@nabi-stack.org">NABi-2 stack maintainers</maintainer>
  <license>BSD-3-Clause</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>

  <depend>geometry_msgs</depend>

  <exec_depend>rosidl_default_runtime</exec_depend>

  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
