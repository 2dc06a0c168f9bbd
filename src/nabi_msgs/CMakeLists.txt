cmake_minimum_required(VERSION 3.16)
project(nabi_msgs)

# Interfaces of the NABi-2 graph, plus the robot model (model/nabi2.xml, the single robot MJCF that
# pinocchio loads, and model/scene.xml, which includes it on a floor for MuJoCo) and the small
# ROS-free Python package `nabi_model` that finds and loads it.
find_package(ament_cmake REQUIRED)
find_package(ament_cmake_python REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/JointCommand.msg"
  "msg/ActuatorStatus.msg"
  "msg/FootContact.msg"
  "msg/GaitState.msg"
  "msg/EstimatorStatus.msg"
  "srv/SetGait.srv"
  "srv/ResetSim.srv"
  "srv/ApplyPush.srv"
  "srv/SetGroundTilt.srv"
  DEPENDENCIES builtin_interfaces std_msgs geometry_msgs
)

install(DIRECTORY model DESTINATION share/${PROJECT_NAME})

# The URDF (robot_description) generated from the MJCF at build time, the MJCF staying the one
# source: nabi_model.urdf with the Python the workspace runs on (mujoco from the wheels).
find_package(Python3 REQUIRED COMPONENTS Interpreter)
set(NABI_URDF "${CMAKE_CURRENT_BINARY_DIR}/urdf/nabi2.urdf")
add_custom_command(
  OUTPUT "${NABI_URDF}"
  COMMAND ${CMAKE_COMMAND} -E env "PYTHONPATH=${CMAKE_CURRENT_SOURCE_DIR}" NABI_MODEL_PATH=
          "${Python3_EXECUTABLE}" -m nabi_model.urdf "${CMAKE_CURRENT_SOURCE_DIR}/model/nabi2.xml"
          "${NABI_URDF}"
  DEPENDS model/nabi2.xml nabi_model/urdf.py nabi_model/model.py nabi_model/names.py
          nabi_model/rotation.py nabi_model/errors.py nabi_model/__init__.py
  COMMENT "URDF from model/nabi2.xml (nabi_model.urdf)"
  VERBATIM)
add_custom_target(nabi2_urdf ALL DEPENDS "${NABI_URDF}")
install(FILES "${NABI_URDF}" DESTINATION share/${PROJECT_NAME}/urdf)
ament_python_install_package(nabi_model)
ament_python_install_package(nabi_ros)

if(BUILD_TESTING)
  find_package(ament_cmake_pytest REQUIRED)
  ament_add_pytest_test(test_nabi_msgs test
    APPEND_ENV PYTHONPATH=${CMAKE_CURRENT_SOURCE_DIR}
    TIMEOUT 600)
endif()

# The underlay of ROS 2 PyPI wheels this package is built against, for install/setup.* to
# bring in (env-hooks/ros_wheels_underlay.sh.in): the prefix holding the std_msgs found above,
# when it has no setup script of its own (a wheel's Python prefix; a full ROS install has one,
# and colcon's setup scripts chain it already: then the hook is left empty).
get_filename_component(NABI_ROS_WHEELS_PREFIX "${std_msgs_DIR}/../../.." ABSOLUTE)
if(EXISTS "${NABI_ROS_WHEELS_PREFIX}/local_setup.sh"
   OR NOT EXISTS "${NABI_ROS_WHEELS_PREFIX}/share/ament_index/resource_index/packages/rclpy")
  set(NABI_ROS_WHEELS_PREFIX "")
endif()
ament_environment_hooks("${CMAKE_CURRENT_SOURCE_DIR}/env-hooks/ros_wheels_underlay.sh.in")

ament_export_dependencies(rosidl_default_runtime)
ament_package()
