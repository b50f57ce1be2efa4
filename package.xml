<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<!-- One manifest for ROS 1 (catkin) and ROS 2 (ament_cmake); colcon and rosdep evaluate the
     conditions against $ROS_VERSION. CMakeLists.txt builds the nodes with cargo (they generate
     their own message code from msg/, see build.rs) and the bindings other nodes and tools use
     from the same msg/: genmsg's (message_generation) on ROS 1, rosidl's on ROS 2. -->
<package format="3">
  <name>radae_nav</name>
  <version>0.1.0</version>
  <description>Self-supervised visual navigation with a growing deep network (RA-DAE): learner,
    simulator, safety and driver nodes for ROS 1 and ROS 2.</description>
  <maintainer email="radae_nav@users.noreply.invalid">radae_nav maintainers</maintainer>
  <license>BSD-3-Clause</license>

  <buildtool_depend condition="$ROS_VERSION == 1">catkin</buildtool_depend>
  <buildtool_depend condition="$ROS_VERSION == 2">ament_cmake</buildtool_depend>
  <buildtool_depend condition="$ROS_VERSION == 2">rosidl_default_generators</buildtool_depend>
  <buildtool_depend>cargo</buildtool_depend>

  <!-- Bindings of msg/ for other nodes and tools. -->
  <build_depend condition="$ROS_VERSION == 1">message_generation</build_depend>
  <exec_depend condition="$ROS_VERSION == 1">message_runtime</exec_depend>
  <exec_depend condition="$ROS_VERSION == 2">rosidl_default_runtime</exec_depend>
  <member_of_group condition="$ROS_VERSION == 2">rosidl_interface_packages</member_of_group>

  <!-- Standard messages the package's messages and nodes use. -->
  <depend>std_msgs</depend>
  <depend>sensor_msgs</depend>
  <depend>geometry_msgs</depend>
  <depend>nav_msgs</depend>
  <depend>diagnostic_msgs</depend>
  <depend>rosgraph_msgs</depend>
  <depend>tf2_msgs</depend>
  <exec_depend condition="$ROS_VERSION == 2">builtin_interfaces</exec_depend>

  <!-- System libraries (camera_node captures through OpenCV). -->
  <build_depend>libopencv-dev</build_depend>
  <build_depend>clang</build_depend>
  <build_depend>libclang-dev</build_depend>
  <exec_depend>libopencv-dev</exec_depend>

  <!-- Peers the tests start. -->
  <test_depend condition="$ROS_VERSION == 1">roslaunch</test_depend>
  <test_depend condition="$ROS_VERSION == 1">rostopic</test_depend>
  <test_depend condition="$ROS_VERSION == 1">rosbag</test_depend>
  <test_depend>socat</test_depend>

  <export>
    <build_type condition="$ROS_VERSION == 1">catkin</build_type>
    <build_type condition="$ROS_VERSION == 2">ament_cmake</build_type>
  </export>
</package>
