# Written by crawler_ros for `crawler-ros build-interfaces` (the pip path; a ROS install uses
# the distribution's rosbag2_interfaces). Only the generators rclpy needs with Fast DDS: the C
# structs, their Fast DDS typesupport, the C typesupport rclpy asks for, and the Python classes.
cmake_minimum_required(VERSION 3.16)
project(rosbag2_interfaces C CXX)

find_package(ament_cmake REQUIRED)
find_package(rosidl_cmake REQUIRED)
find_package(rosidl_generator_c REQUIRED)
find_package(rosidl_typesupport_fastrtps_c REQUIRED)
find_package(rosidl_typesupport_c REQUIRED)
find_package(rosidl_generator_py REQUIRED)
find_package(builtin_interfaces REQUIRED)

# The dependencies' CMake configs find, and so register, the C++ generators too: keep only ours
# (a generator registers itself with ament_register_extension as "package:file").
set(_generators rosidl_generator_type_description rosidl_generator_c
  rosidl_typesupport_fastrtps_c rosidl_typesupport_introspection_c rosidl_typesupport_c
  rosidl_generator_py)
set(_kept "")
foreach(_extension IN LISTS AMENT_EXTENSIONS_rosidl_generate_idl_interfaces)
  string(REGEX REPLACE ":.*$" "" _package "${_extension}")
  if(_package IN_LIST _generators)
    list(APPEND _kept "${_extension}")
  endif()
endforeach()
set(AMENT_EXTENSIONS_rosidl_generate_idl_interfaces "${_kept}")

rosidl_generate_interfaces(${PROJECT_NAME}
  "srv/Pause.srv"
  "srv/Resume.srv"
  "srv/TogglePaused.srv"
  "srv/IsPaused.srv"
  "srv/PlayNext.srv"
  "srv/Burst.srv"
  "srv/Seek.srv"
  "srv/SetRate.srv"
  "srv/GetRate.srv"
  DEPENDENCIES builtin_interfaces
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
