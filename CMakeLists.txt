# The colcon / catkin build of radae_nav for both ROS versions, from one file:
#
# - ROS 1 (catkin, chosen by ROS_VERSION=1, or when ROS_VERSION is unset and catkin is found):
#   message_generation turns msg/ into genmsg's bindings (gencpp headers, genpy classes), so
#   rosmsg, live rostopic echo, rospy and roscpp nodes know radae_nav/... types.
# - ROS 2 (ament_cmake, ROS_VERSION=2): rosidl_generate_interfaces turns msg/ into rosidl's
#   typesupport (C, C++, Python, Fast DDS, introspection), so `ros2 interface show`,
#   `ros2 topic echo` and rclpy / rclcpp nodes know radae_nav/msg/... types.
#
# Either way cargo builds the nodes (they generate their own message code from the same msg/,
# see build.rs), and the binaries land in lib/radae_nav/ where rosrun, roslaunch and
# `ros2 launch` look. msg/ is the one source of truth of the messages.
cmake_minimum_required(VERSION 3.10)
project(radae_nav LANGUAGES C)

# colcon never sets ROS_VERSION (a sourced ROS does): without it, a findable catkin means ROS 1.
if(DEFINED ENV{ROS_VERSION})
  set(RADAE_ROS_VERSION "$ENV{ROS_VERSION}")
else()
  find_package(catkin QUIET)
  if(catkin_FOUND)
    set(RADAE_ROS_VERSION 1)
  else()
    set(RADAE_ROS_VERSION 2)
  endif()
endif()

# The messages, in a stable order (a new .msg file needs no edit here).
file(GLOB RADAE_MSG_FILES RELATIVE ${CMAKE_CURRENT_SOURCE_DIR}/msg
  ${CMAKE_CURRENT_SOURCE_DIR}/msg/*.msg)
list(SORT RADAE_MSG_FILES)

if(RADAE_ROS_VERSION STREQUAL "1")
  find_package(catkin REQUIRED COMPONENTS message_generation std_msgs)
  add_message_files(DIRECTORY msg FILES ${RADAE_MSG_FILES})
  generate_messages(DEPENDENCIES std_msgs)
  catkin_package(CATKIN_DEPENDS message_runtime std_msgs)
  set(RADAE_BIN_DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
  set(RADAE_SHARE_DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION})
  set(RADAE_TESTING ${CATKIN_ENABLE_TESTING})
else()
  # rosidl's generated typesupport is C and C++.
  enable_language(CXX)
  find_package(ament_cmake REQUIRED)
  find_package(rosidl_default_generators REQUIRED)
  find_package(std_msgs REQUIRED)
  set(RADAE_MSG_PATHS "")
  foreach(m ${RADAE_MSG_FILES})
    list(APPEND RADAE_MSG_PATHS msg/${m})
  endforeach()
  rosidl_generate_interfaces(${PROJECT_NAME} ${RADAE_MSG_PATHS} DEPENDENCIES std_msgs)
  ament_export_dependencies(rosidl_default_runtime)
  set(RADAE_BIN_DESTINATION lib/${PROJECT_NAME})
  set(RADAE_SHARE_DESTINATION share/${PROJECT_NAME})
  set(RADAE_TESTING ${BUILD_TESTING})
endif()

find_program(CARGO cargo REQUIRED)
# A CARGO_TARGET_DIR in the environment is honoured, so a workspace can share one cargo cache
# with other builds; the profile is a cache variable (release unless told, e.g. the colcon
# test uses dev to reuse its debug dependencies).
if(DEFINED ENV{CARGO_TARGET_DIR})
  set(RADAE_CARGO_TARGET_DIR "$ENV{CARGO_TARGET_DIR}")
else()
  set(RADAE_CARGO_TARGET_DIR "${CMAKE_CURRENT_BINARY_DIR}/cargo")
endif()
set(RADAE_CARGO_PROFILE "release" CACHE STRING "cargo profile of the installed binaries")
if(RADAE_CARGO_PROFILE STREQUAL "dev")
  set(RADAE_PROFILE_DIR debug)
else()
  set(RADAE_PROFILE_DIR ${RADAE_CARGO_PROFILE})
endif()
# Cargo features of the build and of the ctest test (e.g. camera: OpenCV capture); none by
# default, so the package builds without OpenCV.
set(RADAE_CARGO_FEATURES "" CACHE STRING "cargo features of the installed binaries")
set(RADAE_CARGO_FEATURE_ARGS "")
if(RADAE_CARGO_FEATURES)
  set(RADAE_CARGO_FEATURE_ARGS --features ${RADAE_CARGO_FEATURES})
endif()
set(RADAE_BINARIES radae-nav radae_node sim_node safety_node hokuyo_node camera_node
  hokuyo_emulator)

# rosrust's own messages come from CMAKE_PREFIX_PATH/share when it is set (a ROS 2 prefix
# there holds a Header without seq, and rosrust does not compile), and a changed value makes
# cargo rebuild them: cargo runs without it, as a plain `cargo build` does.
set(RADAE_CARGO_ENV --unset=CMAKE_PREFIX_PATH --unset=ROSRUST_MSG_PATH
  CARGO_TARGET_DIR=${RADAE_CARGO_TARGET_DIR})
add_custom_target(radae_nav_cargo ALL
  COMMAND ${CMAKE_COMMAND} -E env ${RADAE_CARGO_ENV}
          ${CARGO} build --profile ${RADAE_CARGO_PROFILE} --bins ${RADAE_CARGO_FEATURE_ARGS}
  WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}
  COMMENT "cargo build --profile ${RADAE_CARGO_PROFILE} (radae_nav)"
  USES_TERMINAL)

# Only the binaries that exist are installed (OPTIONAL).
foreach(bin ${RADAE_BINARIES})
  install(PROGRAMS ${RADAE_CARGO_TARGET_DIR}/${RADAE_PROFILE_DIR}/${bin}
          DESTINATION ${RADAE_BIN_DESTINATION} OPTIONAL)
endforeach()

# `colcon test` (ctest): the Rust tests cargo selects with RADAE_CARGO_TEST_ARGS. The default,
# the library's unit tests, needs nothing but cargo; the suites against real ROS peers
# (roscore, rclpy and cyclonedds in network namespaces, root) run from scripts/test.sh, or
# here with -DRADAE_CARGO_TEST_ARGS="--all-targets".
set(RADAE_CARGO_TEST_ARGS "--lib" CACHE STRING "cargo test arguments of colcon test")
if(RADAE_TESTING)
  separate_arguments(RADAE_CARGO_TEST_ARG_LIST UNIX_COMMAND "${RADAE_CARGO_TEST_ARGS}")
  add_test(NAME radae_nav_cargo_test
    COMMAND ${CMAKE_COMMAND} -E env ${RADAE_CARGO_ENV}
            ${CARGO} test --profile ${RADAE_CARGO_PROFILE} ${RADAE_CARGO_FEATURE_ARGS} ${RADAE_CARGO_TEST_ARG_LIST}
    WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})
endif()

# rosidl_generate_interfaces already installs msg/ (and the .idl files it made) to share.
if(RADAE_ROS_VERSION STREQUAL "1")
  install(DIRECTORY msg DESTINATION ${RADAE_SHARE_DESTINATION})
endif()
install(DIRECTORY launch_configs DESTINATION ${RADAE_SHARE_DESTINATION})
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/launch)
  install(DIRECTORY launch DESTINATION ${RADAE_SHARE_DESTINATION})
endif()

if(NOT RADAE_ROS_VERSION STREQUAL "1")
  ament_package()
endif()
