<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>nabi_testing</name>
  <version>0.1.0</version>
  <description>Test helpers of the NABi-2 stack, declared as a test dependency by the packages that use them: graph processes and ROS domains, the bringup graph helpers, the manifest check and the ROS-isolation check of the cores. It depends on no package of this workspace, so that every one may test-depend on it (rclpy only to wait for a node).</description>
  <maintainer email="maintainers@nabi-stack.org">NABi-2 stack maintainers</maintainer>
  <license>BSD-3-Clause</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
