cmake_minimum_required(VERSION 3.16)
project(nabi_msgs)

# Interfaces of the NABi-2 graph, plus the robot model (the single MJCF file that MuJoCo and
# pinocchio both load) and the small ROS-free Python package `nabi_model` that finds and loads it.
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
ament_python_install_package(nabi_model)
ament_python_install_package(nabi_ros)

if(BUILD_TESTING)
  find_package(ament_cmake_pytest REQUIRED)
  ament_add_pytest_test(test_nabi_msgs test
    APPEND_ENV PYTHONPATH=${CMAKE_CURRENT_SOURCE_DIR}
    TIMEOUT 600)
endif()

ament_export_dependencies(rosidl_default_runtime)
ament_package()
