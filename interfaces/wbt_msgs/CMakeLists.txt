cmake_minimum_required(VERSION 3.16)
project(wbt_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/InteractionEvent.msg"
  "msg/Recommendation.msg"
  "msg/OtherBelief.msg"
  "msg/BeliefState.msg"
  "msg/Query.msg"
  DEPENDENCIES builtin_interfaces std_msgs
)

if(BUILD_TESTING)
  # colcon test: the generated Python package and its typesupport libraries, from the build tree
  find_package(ament_cmake_pytest REQUIRED)
  ament_add_pytest_test(test_wbt_msgs test/test_wbt_msgs.py
    APPEND_ENV PYTHONPATH=${CMAKE_CURRENT_BINARY_DIR}/rosidl_generator_py
    APPEND_LIBRARY_DIRS ${CMAKE_CURRENT_BINARY_DIR}
    TIMEOUT 120
  )
endif()

ament_export_dependencies(rosidl_default_runtime)
ament_package()
