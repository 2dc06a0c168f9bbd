cmake_minimum_required(VERSION 3.16)
project(tf2_msgs)

# tf2_msgs/msg/TFMessage for an environment without tf2 (ROS 2 from PyPI wheels), the upstream
# definition under the upstream name, so the same type and type hash (package.xml). Where
# another tf2_msgs is installed (a full ROS 2 install on AMENT_PREFIX_PATH), that one is the
# tf2_msgs: this package then generates and installs nothing, so nothing of it shadows the
# real one. (scripts/nabi does not even build it then: --packages-skip tf2_msgs.)
set(_other_tf2_msgs "")
foreach(_prefix $ENV{AMENT_PREFIX_PATH})
  string(REPLACE ":" ";" _prefixes "${_prefix}")
  foreach(_p ${_prefixes})
    get_filename_component(_p "${_p}" ABSOLUTE)
    get_filename_component(_install "${CMAKE_INSTALL_PREFIX}" ABSOLUTE)
    if(NOT _p STREQUAL _install AND
       EXISTS "${_p}/share/ament_index/resource_index/packages/tf2_msgs")
      set(_other_tf2_msgs "${_p}")
      break()
    endif()
  endforeach()
endforeach()
if(_other_tf2_msgs)
  message(STATUS "tf2_msgs: using the one installed in ${_other_tf2_msgs}; this package installs nothing")
  return()
endif()

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/TFMessage.msg"
  DEPENDENCIES geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
