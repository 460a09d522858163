# crawler_ros: the one body of every interface package that `crawler-ros build-interfaces`
# builds (the pip path; a ROS install uses the distribution's packages). Each package's
# CMakeLists.txt names its project, its interface files and its dependencies, and calls
# crawler_ros_interface_package(FILES ... DEPENDENCIES ...); build-interfaces passes this
# folder as CRAWLER_ROS_CMAKE.
#
# Only the generators rclpy needs with Fast DDS are kept: the C structs, their Fast DDS
# typesupport, the C typesupport rclpy asks for, and the Python classes (plus the type
# descriptions, and the introspection the C typesupport dispatches to).

macro(crawler_ros_interface_package)
  cmake_parse_arguments(_crawler_ros "" "" "FILES;DEPENDENCIES" ${ARGN})
  find_package(ament_cmake REQUIRED)
  foreach(_crawler_ros_package rosidl_cmake rosidl_generator_c rosidl_typesupport_fastrtps_c
      rosidl_typesupport_c rosidl_generator_py ${_crawler_ros_DEPENDENCIES})
    find_package(${_crawler_ros_package} REQUIRED)
  endforeach()

  # The dependencies' CMake configs find, and so register, the C++ generators too: keep only
  # ours (a generator registers itself with ament_register_extension as "package:file").
  set(_crawler_ros_generators rosidl_generator_type_description rosidl_generator_c
    rosidl_typesupport_fastrtps_c rosidl_typesupport_introspection_c rosidl_typesupport_c
    rosidl_generator_py)
  set(_crawler_ros_kept "")
  foreach(_crawler_ros_extension IN LISTS AMENT_EXTENSIONS_rosidl_generate_idl_interfaces)
    string(REGEX REPLACE ":.*$" "" _crawler_ros_package "${_crawler_ros_extension}")
    if(_crawler_ros_package IN_LIST _crawler_ros_generators)
      list(APPEND _crawler_ros_kept "${_crawler_ros_extension}")
    endif()
  endforeach()
  set(AMENT_EXTENSIONS_rosidl_generate_idl_interfaces "${_crawler_ros_kept}")

  rosidl_generate_interfaces(${PROJECT_NAME} ${_crawler_ros_FILES}
    DEPENDENCIES ${_crawler_ros_DEPENDENCIES})
  ament_export_dependencies(rosidl_default_runtime)
  ament_package()
endmacro()
