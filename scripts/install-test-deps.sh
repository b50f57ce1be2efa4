#!/usr/bin/env bash
# Installs the system and Python packages the test suite uses as real peers.
set -euo pipefail
SUDO=""
[ "$(id -u)" = 0 ] || SUDO="sudo"

DEBS=(socat)
# ROS 1 peers (tests/ros1_*.rs): roscore, rostopic, rosparam, rosmsg, genmsg/genpy, the standard
# message definitions and Python classes; iproute2 for the ROS 2 tests' network namespaces.
DEBS+=(ros-core rosbash rospack-tools catkin python3-genpy iproute2 python3-pip
  ros-std-msgs libstd-msgs-dev ros-sensor-msgs libsensor-msgs-dev python3-sensor-msgs
  ros-geometry-msgs libgeometry-msgs-dev python3-geometry-msgs ros-nav-msgs libnav-msgs-dev
  python3-nav-msgs ros-diagnostic-msgs libdiagnostic-msgs-dev python3-diagnostic-msgs
  ros-rosgraph-msgs libros-rosgraph-msgs-dev python3-rosgraph-msgs ros-tf2-msgs
  libtf2-msgs-dev python3-tf2-msgs)
# OpenCV 4.6 for the camera capture (feature camera); clang/libclang for the opencv crate's bindgen.
DEBS+=(libopencv-dev clang libclang-dev)
# The nodes' end-to-end tests (tests/nodes_*.rs): roslaunch, rosbag record/info, rostopic hz/echo
# and rosparam as named packages (ros-core pulls them in today; named so they stay).
DEBS+=(python3-roslaunch python3-rosbag python3-rostopic python3-rosparam coreutils)
# `rosbag compress --lz4` for the compressed ROS 1 bags of tests/cli/bag_replay.rs (python3-rosbag
# pulls it in today; named so it stays).
DEBS+=(python3-roslz4)
# camera_node's ROS 1 test subscribes with rospy (tests/support/camera_peer_ros1.py);
# tests/ros1/ext_sim.rs's simulator is a rospy node (tests/support/ext_sim_ros1.py).
DEBS+=(python3-rospy)
# The genuine ROS 2 venv (tests/ros2_venv.sh: rclpy wheels, the `ros2` CLI, rosidl generators)
# needs Debian's Python 3.11 with venv and headers, and cmake/g++ for rosidl's typesupport; the
# catkin build of msg/ needs message_generation (genmsg, gencpp, genpy).
DEBS+=(python3-venv python3-dev cmake g++ make ros-message-generation python3-gencpp)
missing=()
for p in "${DEBS[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  $SUDO apt-get update -qq
  $SUDO apt-get install -y -qq --no-install-recommends -o DPkg::Lock::Timeout=600 "${missing[@]}"
fi

# PyPI: an independent SCIP 2.0 client, to check the Hokuyo emulator against (tests/drivers/scip_hokuyolx.rs).
python3 -c 'import importlib.metadata as m; assert m.version("hokuyolx") == "0.9.0"' 2>/dev/null \
  || python3 -m pip install -q hokuyolx==0.9.0
# PyPI peers for the python3 on PATH (the tests run that one; RADAE_TEST_PYTHON overrides):
# rosbags (ROS 2 CDR reference, tests/ros2/cdr.rs) and cyclonedds (independent DDS,
# tests/ros2/pubsub.rs, tests/ros2/nodes.rs, tests/ros_tools/nodes_input.rs, tests/ros2/nodes_params.rs
# (rcl_interfaces parameter services), tests/ros2/hokuyo_node.rs,
# tests/ros2/camera_node.rs).
PY="${RADAE_TEST_PYTHON:-python3}"
if ! "$PY" -c "import rosbags.typesys, cyclonedds" 2>/dev/null; then
  "$PY" -m pip install -q rosbags "cyclonedds==11.0.1" \
    || "$PY" -m pip install -q --break-system-packages rosbags "cyclonedds==11.0.1"
fi
# Bags (tests/cli/bag_record.rs, tests/cli/bag_replay.rs): PyPI mcap + mcap-ros2-support (an
# independent MCAP reader) and rosbags-convert (from rosbags, above).
if ! "$PY" -c "import mcap, mcap_ros2" 2>/dev/null; then
  "$PY" -m pip install -q mcap mcap-ros2-support \
    || "$PY" -m pip install -q --break-system-packages mcap mcap-ros2-support
fi
# colcon (tests/colcon_build.sh): colcon with its ROS plugins (colcon-ros: ament_cmake and
# catkin packages) from PyPI. The ROS 2 build uses ament_cmake and rosidl from the ROS 2 venv
# (below), the ROS 1 build Debian's catkin and message_generation (above).
if ! "$PY" -c 'import colcon_core, colcon_ros, colcon_cmake' 2>/dev/null; then
  "$PY" -m pip install -q colcon-common-extensions \
    || "$PY" -m pip install -q --break-system-packages colcon-common-extensions
fi
# Node.js >= 20 and npm (tests/cli/bag_foxglove.rs installs Foxglove's npm libraries itself, pinned
# in tests/js/package-lock.json, into a temporary folder; @foxglove/rosmsg2-serialization 3.1
# needs Node 20). Debian bookworm's nodejs is 18: use that only if there is none at all.
if ! command -v npm >/dev/null || ! command -v node >/dev/null; then
  $SUDO apt-get install -y -qq --no-install-recommends -o DPkg::Lock::Timeout=600 nodejs npm
fi
node_major=$(node -p 'process.versions.node.split(".")[0]')
[ "$node_major" -ge 20 ] || echo "install-test-deps: WARNING: Node.js $(node --version) is older than 20; tests/cli/bag_foxglove.rs needs 20" >&2
# ROS 2 Jazzy's own rclpy, rcl, rmw_fastrtps_cpp, `ros2` CLI and rosidl, in a venv
# ($RADAE_ROS2_VENV, default /opt/radae_nav/ros2-jazzy): the genuine ROS 2 peer of the tests.
# It needs the vendored ros2-cli folder of the test machine (tests/ros2_venv.sh). Without it
# (exit 3): under CI that is a failure; elsewhere a loud warning, and the tests that need the
# venv then skip, each saying so.
venv_rc=0
bash "$(dirname "$0")/../tests/ros2_venv.sh" || venv_rc=$?
if [ "$venv_rc" -eq 3 ] && [ -z "${CI:-}" ]; then
  echo "install-test-deps: WARNING: ******** NO ROS 2 VENV: the vendored ros2-cli folder is" \
    "missing; every test needing rclpy, the ros2 CLI or rosidl will be SKIPPED ********" >&2
elif [ "$venv_rc" -ne 0 ]; then
  echo "install-test-deps: FAIL: tests/ros2_venv.sh exited $venv_rc" >&2
  exit "$venv_rc"
fi
