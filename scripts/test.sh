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
cargo test --all-targets
cargo test --doc
# Camera capture over OpenCV (feature camera; libopencv-dev from install-test-deps.sh).
cargo clippy --all-targets --features camera -- -D warnings
cargo test --features camera --test camera_opencv
# camera_node itself on ROS 1 (roscore + rospy) and ROS 2 (cyclonedds, in a network namespace);
# robot.launch under Debian's roslaunch (Hokuyo emulator on a pty, camera_node on a video).
cargo test --features camera --test camera_node_ros1 --test camera_node_ros2 --test robot_launch_ros1
# Slow (a cargo build of the package inside two colcon workspaces): run once, reusing target/,
# with the camera feature the tests above built. Its ROS 2 install tree is kept for
# tests/ros2_launch.rs: ROS 2's own `ros2 launch` (vendored outside the repository; the test
# names the folder it needs, $RADAE_ROS2_LAUNCH) runs our launch files over it.
ROS2_INSTALL="$(mktemp -d /tmp/radae-ros2-install.XXXXXX)"
trap 'rm -rf "$ROS2_INSTALL"' EXIT
RADAE_CARGO_FEATURES=camera RADAE_COLCON_ROS2_INSTALL="$ROS2_INSTALL" bash tests/colcon_build.sh
RADAE_ROS2_INSTALL="$ROS2_INSTALL" cargo test --features camera --test ros2_launch
df -h . | tail -1 | awk '{print "test.sh: disk free after the tests: " $4}'
du -sh target 2>/dev/null | awk '{print "test.sh: target/ uses " $1}'
