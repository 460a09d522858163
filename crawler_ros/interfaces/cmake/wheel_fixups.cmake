# crawler_ros: included after project() (CMAKE_PROJECT_INCLUDE) when build-interfaces builds an
# interface package against the ROS wheels of PyPI; nothing in the venv is edited.
#
# The wheels' exported targets (<pkg>::<pkg>__rosidl_generator_py) name the include directories
# of the machine that built the wheels (its Python and numpy headers), which do not exist here;
# CMake refuses such a target ("includes non-existent path"). At the end of the directory, when
# every imported target exists, those two directories are replaced by this Python's and this
# numpy's, which build-interfaces passes in.
cmake_minimum_required(VERSION 3.21)  # IMPORTED_TARGETS, cmake_language(DEFER)

if(NOT CRAWLER_ROS_PYTHON_INCLUDE OR NOT CRAWLER_ROS_NUMPY_INCLUDE)
  message(FATAL_ERROR "CRAWLER_ROS_PYTHON_INCLUDE and CRAWLER_ROS_NUMPY_INCLUDE must be set")
endif()

function(crawler_ros_fix_wheel_includes)
  get_property(_targets DIRECTORY PROPERTY IMPORTED_TARGETS)
  foreach(_target IN LISTS _targets)
    get_target_property(_dirs ${_target} INTERFACE_INCLUDE_DIRECTORIES)
    if(NOT _dirs)
      continue()
    endif()
    set(_fixed "")
    set(_changed FALSE)
    foreach(_dir IN LISTS _dirs)
      if(NOT _dir MATCHES "^\\$<" AND NOT EXISTS "${_dir}")
        if(_dir MATCHES "/numpy/(_?core/)?include$")
          set(_dir "${CRAWLER_ROS_NUMPY_INCLUDE}")
          set(_changed TRUE)
        elseif(_dir MATCHES "/include/python3\\.[0-9]+[a-z]*$")
          set(_dir "${CRAWLER_ROS_PYTHON_INCLUDE}")
          set(_changed TRUE)
        endif()  # anything else stays, and CMake says what is missing
      endif()
      list(APPEND _fixed "${_dir}")
    endforeach()
    if(_changed)
      list(REMOVE_DUPLICATES _fixed)
      set_target_properties(${_target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_fixed}")
    endif()
  endforeach()
endfunction()

cmake_language(DEFER DIRECTORY "${CMAKE_SOURCE_DIR}" CALL crawler_ros_fix_wheel_includes)
