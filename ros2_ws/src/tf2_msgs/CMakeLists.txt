cmake_minimum_required(VERSION 3.19)
project(tf2_msgs)

# The interfaces of ROS 2 Jazzy's tf2_msgs, generated for C, C++ and Python (the rclpy side is what
# the stack uses). No linter tests: the workspace is linted by ruff.
find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(Python3 REQUIRED COMPONENTS Interpreter Development.Module NumPy)

# The PyPI wheels' exported *__rosidl_generator_py targets name the include directories of the
# Python that built them (/opt/python/cp3XX-cp3XX/...), which do not exist here, and CMake refuses
# to generate against a missing include directory. At the end of this file, once
# rosidl_generate_interfaces has imported every target it links (service_msgs, action_msgs, ...),
# swap such directories for this Python's. Where they exist (a ROS install) nothing changes.
function(tf2_msgs_use_this_python)
  get_directory_property(_imported IMPORTED_TARGETS)
  foreach(_target IN LISTS _imported)
    if(NOT _target MATCHES "__rosidl_generator_py$")
      continue()
    endif()
    get_target_property(_dirs ${_target} INTERFACE_INCLUDE_DIRECTORIES)
    if(NOT _dirs)
      continue()
    endif()
    set(_kept)
    set(_dropped FALSE)
    foreach(_dir IN LISTS _dirs)
      if(EXISTS "${_dir}")
        list(APPEND _kept "${_dir}")
      else()
        set(_dropped TRUE)
      endif()
    endforeach()
    if(_dropped)
      list(APPEND _kept ${Python3_INCLUDE_DIRS} ${Python3_NumPy_INCLUDE_DIRS})
      list(REMOVE_DUPLICATES _kept)
      set_target_properties(${_target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_kept}")
    endif()
  endforeach()
endfunction()
cmake_language(DEFER CALL tf2_msgs_use_this_python)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/TF2Error.msg"
  "msg/TFMessage.msg"
  "srv/FrameGraph.srv"
  "action/LookupTransform.action"
  DEPENDENCIES builtin_interfaces geometry_msgs
)

ament_package()
