#!/usr/bin/env bash
# Runs every test of radae_nav. Installs the Debian and PyPI packages the tests need first
# (idempotent: already-installed packages are skipped quickly).
#   scripts/test.sh            install what is missing, then run all tests
#   SKIP_INSTALL=1 scripts/test.sh   run the tests only
set -euo pipefail
cd "$(dirname "$0")/.."

if [ "${SKIP_INSTALL:-0}" != 1 ]; then
  bash scripts/install-test-deps.sh
fi

# Incremental caches are worth nothing in a one-shot run and took 4 GB of a CI disk.
export CARGO_INCREMENTAL=0
df -h . | tail -1 | awk '{print "test.sh: disk free before the build: " $4}'

cargo fmt --check
cargo clippy --all-targets -- -D warnings
# The layout rules of src/ (file and function sizes, no import cycles, no import from a layer above).
python3 scripts/layout_check.py
# Slow (a cargo build of the package inside two colcon workspaces, ament_cmake + rosidl and
# catkin + message_generation): run once, reusing target/, with the camera feature the camera
# tests below build anyway. Its install trees are kept for the tests that use our message
# bindings as other ROS nodes and tools do (tests/ros_tools/msgs.rs) and for
# tests/ros_tools/ros2_launch.rs: ROS 2's own `ros2 launch` runs our launch files over the ROS 2 tree.
ROS2_INSTALL="$(mktemp -d /tmp/radae-ros2-install.XXXXXX)"
ROS1_INSTALL="$(mktemp -d /tmp/radae-ros1-install.XXXXXX)"
trap 'rm -rf "$ROS2_INSTALL" "$ROS1_INSTALL"' EXIT
RADAE_CARGO_FEATURES=camera RADAE_COLCON_ROS2_INSTALL="$ROS2_INSTALL" \
  RADAE_COLCON_ROS1_INSTALL="$ROS1_INSTALL" bash tests/colcon_build.sh
export RADAE_ROS2_INSTALL="$ROS2_INSTALL" RADAE_ROS1_INSTALL="$ROS1_INSTALL"
cargo test --all-targets
cargo test --doc
# With the camera feature (libopencv-dev from install-test-deps.sh): capture over OpenCV;
# camera_node on ROS 1 (roscore + rospy) and ROS 2 (cyclonedds, in a network namespace);
# robot.launch under Debian's roslaunch (Hokuyo emulator on a pty, camera_node on a video);
# qos_rclpy again with the camera (camera_node's 640x480 30 Hz frames to genuine rclpy
# subscribers); ROS 2's own `ros2 launch` of our launch files over the ROS 2 install tree.
# One at a time: the frame-rate checks measure delivery, which a second test beside them starves.
cargo clippy --all-targets --features camera -- -D warnings
cargo test --features camera --test drivers --test ros1 --test ros2 --test ros_tools -- --test-threads=1 \
  camera_opencv:: camera_node:: robot_launch:: qos_rclpy:: ros2_launch::
df -h . | tail -1 | awk '{print "test.sh: disk free after the tests: " $4}'
du -sh target 2>/dev/null | awk '{print "test.sh: target/ uses " $1}'
