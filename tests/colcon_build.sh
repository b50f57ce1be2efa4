#!/usr/bin/env bash
# Builds radae_nav with colcon both ways in a temporary workspace and checks what got
# installed (colcon exits 0 even when no plugin built anything, so the files are the test),
# then uses the message bindings as a user would after `source install/setup.bash`:
#
#   ROS_VERSION=2: ament_cmake over the genuine Jazzy toolchain of the ROS 2 venv
#                  ($RADAE_ROS2_VENV, default /opt/radae_nav/ros2-jazzy: ament_cmake, rosidl,
#                  tests/ros2_venv.sh) -> install/radae_nav/lib/radae_nav/<exe>,
#                  share/radae_nav/{package.xml,msg,launch_configs}, the ament index entry and
#                  rosidl's typesupport of msg/; `ros2 interface show radae_nav/msg/...` prints
#                  the fields and the venv's python imports radae_nav.msg and round-trips
#                  every message through rclpy.serialization (rmw_fastrtps_cpp's CDR).
#   ROS_VERSION=1: catkin via colcon + Debian catkin and message_generation -> after sourcing
#                  install/setup.bash, `rospack find radae_nav`, `rosrun radae_nav radae-nav`
#                  and `rosmsg show radae_nav/...` work, /usr/bin/python3 imports radae_nav.msg
#                  with the md5sums genmsg computes from msg/ (the ones tests/ros1/md5.rs holds
#                  our Rust messages to), and a C++ program built on the installed gencpp
#                  headers serializes and reads back a message with that md5sum.
#
# Then `colcon test` each way runs the library's unit tests (`cargo test --lib`, the ctest
# test in CMakeLists.txt), and `colcon test-result` must report them, with cargo's own
# summary showing tests passed and none failed (colcon test exits 0 even when nothing ran).
#
# Slow (a cargo build of the whole package); scripts/test.sh runs it once. CARGO_TARGET_DIR
# (default: this checkout's target/) is shared by both builds so dependencies build once;
# RADAE_COLCON_PROFILE picks the cargo profile (default dev, to reuse the debug build);
# RADAE_CARGO_FEATURES the cargo features of both builds (scripts/test.sh: camera, which
# tests/ros_tools/ros2_launch.rs needs and the earlier camera tests already built).
#
# RADAE_COLCON_ROS2_INSTALL=DIR copies the ROS 2 install base (DIR/radae_nav/...) to DIR for
# tests/ros_tools/ros2_launch.rs and tests/ros_tools/msgs.rs; with RADAE_COLCON_ROS2_ONLY=1 the script
# stops there. RADAE_COLCON_ROS1_INSTALL=DIR does the same with the ROS 1 install base (its
# setup.bash names the original path: set PYTHONPATH, ROS_PACKAGE_PATH, CMAKE_PREFIX_PATH
# to DIR/radae_nav instead). RADAE_COLCON_NO_TEST=1 skips the `colcon test` runs.
set -euo pipefail
SRC="$(cd "$(dirname "$0")/.." && pwd)"
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$SRC/target}"
PROFILE="${RADAE_COLCON_PROFILE:-dev}"
PROFILE_DIR=$([ "$PROFILE" = dev ] && echo debug || echo "$PROFILE")
FEATURES="${RADAE_CARGO_FEATURES:-}"
WS="$(mktemp -d /tmp/radae-colcon.XXXXXX)"
trap 'rm -rf "$WS"' EXIT

fail() { echo "colcon_build: FAIL: $*" >&2; exit 1; }

# After `colcon test`: the result files (colcon test-result) and cargo's summary lines in
# colcon's log must show tests that ran and passed. $1 label, $2 build base, $3 log base.
check_colcon_test() {
  local label=$1 base=$2 logs=$3 out summary results log passed
  out=$(cd "$WS" && colcon test-result --test-result-base "$base" --verbose 2>&1) \
    || fail "$label: colcon test-result reports failures: $out"
  summary=$(echo "$out" | grep -E '^Summary: ') || fail "$label: no colcon test-result summary: $out"
  results=$(echo "$summary" | sed -E 's/^Summary: ([0-9]+) tests?.*/\1/')
  [ "$results" -ge 1 ] 2>/dev/null || fail "$label: colcon test produced no test result ($summary)"
  log="$logs/latest_test/radae_nav/stdout_stderr.log"
  [ -f "$log" ] || fail "$label: no colcon test log at $log"
  grep -q 'test result: FAILED' "$log" && fail "$label: cargo test failed (see $log)"
  passed=$(grep -ohE 'test result: ok\. [0-9]+ passed' "$log" | awk '{s += $4} END {print s + 0}')
  [ "$passed" -ge 1 ] || fail "$label: cargo ran no test under colcon test"
  echo "$label colcon test: $summary; cargo: $passed passed"
}
command -v colcon >/dev/null || fail "colcon missing: run scripts/install-test-deps.sh"

# The checkout itself, as a robot workspace links a package it develops: both builds write
# only to the workspace's build/ and install/, and cargo, run in the package, sees the
# checkout's own path, so it reuses the artifacts of the checkout's target/ (a copy in a
# fresh temporary path made cargo rebuild the whole crate, 5 minutes, on every run).
mkdir -p "$WS/src"
ln -s "$SRC" "$WS/src/radae_nav"
# Elapsed seconds since $1 (date +%s.%N), for the build times this script reports.
since() { awk -v a="$1" -v b="$(date +%s.%N)" 'BEGIN {printf "%.0f", b - a}'; }

VENV="${RADAE_ROS2_VENV:-/opt/radae_nav/ros2-jazzy}"
# Without the venv (tests/ros2_venv.sh needs the test machine's vendored ros2-cli): a failure
# under CI; elsewhere the ROS 2 part is skipped, loudly, and ROS 1 is still built and checked.
ROS2=1
if ! { [ -x "$VENV/bin/ros2" ] && [ -d "$VENV/share/rosidl_default_generators" ]; }; then
  [ -n "${CI:-}" ] && fail "no ROS 2 venv with rosidl at $VENV: run tests/ros2_venv.sh"
  echo "colcon_build: SKIPPED: the ROS 2 build (no ROS 2 venv with rosidl at $VENV;" \
    "tests/ros2_venv.sh installs it from the vendored ros2-cli)" >&2
  ROS2=0
  [ "${RADAE_COLCON_ROS2_ONLY:-0}" = 1 ] && exit 0
fi
COLCON="$(command -v colcon)"
# What a user's shell has after activating the ROS 2 toolchain: the venv's prefix (messages,
# ament index, CMake configs of ament_cmake and rosidl) and programs.
ros2_env() {
  env AMENT_PREFIX_PATH="$VENV" CMAKE_PREFIX_PATH="$VENV" PATH="$VENV/bin:$PATH" ROS_VERSION=2 "$@"
}

if [ "$ROS2" = 1 ]; then  # The ROS 2 part, up to "== ROS_VERSION=1" (not indented).
echo "== ROS_VERSION=2 (ament_cmake + rosidl from $VENV, cargo profile $PROFILE)"
t=$(date +%s.%N)
(cd "$WS" && ros2_env "$COLCON" build --build-base build2 --install-base install2 \
  --event-handlers console_direct- \
  --cmake-args -DPython3_EXECUTABLE="$VENV/bin/python" -DRADAE_CARGO_PROFILE="$PROFILE" \
  -DRADAE_CARGO_FEATURES="$FEATURES") || fail "colcon build (ROS 2) exited non-zero"
echo "colcon_build: ROS 2 build took $(since "$t") s"
I2="$WS/install2/radae_nav"
[ -x "$I2/lib/radae_nav/radae-nav" ] || fail "ROS 2: lib/radae_nav/radae-nav not installed"
"$I2/lib/radae_nav/radae-nav" --help | grep -q replay || fail "ROS 2: installed radae-nav does not run"
for exe in radae_node sim_node safety_node hokuyo_node camera_node hokuyo_emulator; do
  [ -x "$I2/lib/radae_nav/$exe" ] || fail "ROS 2: lib/radae_nav/$exe not installed"
done
[ -f "$I2/share/radae_nav/package.xml" ] || fail "ROS 2: share/radae_nav/package.xml missing"
ls "$I2/share/radae_nav/msg/"*.msg >/dev/null 2>&1 || fail "ROS 2: share/radae_nav/msg/*.msg missing"
[ -d "$I2/share/radae_nav/launch_configs" ] || fail "ROS 2: share/radae_nav/launch_configs missing"
[ -e "$I2/share/ament_index/resource_index/packages/radae_nav" ] || fail "ROS 2: ament index entry missing"
[ -e "$I2/share/ament_index/resource_index/rosidl_interfaces/radae_nav" ] \
  || fail "ROS 2: not registered as an interface package (rosidl_interfaces index entry)"
cmp -s "$SRC/msg/NavAction.msg" "$I2/share/radae_nav/msg/NavAction.msg" || fail "ROS 2: installed msg differs"
[ -f "$I2/include/radae_nav/radae_nav/msg/episode_result.hpp" ] \
  || fail "ROS 2: rosidl's C++ header radae_nav/msg/episode_result.hpp not installed"
case ",$FEATURES," in *,camera,*)
  # The binaries come from the shared target directory: a cargo run without the feature in
  # between would have put other ones there.
  ! grep -aq "built without the" "$I2/lib/radae_nav/camera_node" \
    || fail "ROS 2: camera_node was installed without the camera feature";;
esac
echo "ROS 2 install: $(cd "$I2" && find lib share -maxdepth 3 -not -path '*/cmake/*' | sort | tr '\n' ' ')"

# Every message of msg/, by name (a new one is checked without editing this script).
MSGS=$(cd "$SRC/msg" && ls -- *.msg | sed 's/\.msg$//' | LC_ALL=C sort | tr '\n' ' ')
# The ROS 2 bindings as a user gets them: the toolchain's environment, then the workspace's
# setup.bash; the real `ros2 interface` and rclpy.
out=$(env -i HOME="$WS" PATH=/usr/bin:/bin ROS_HOME="$WS/ros2_home" ROS_LOG_DIR="$WS/ros2_home/log" \
  AMENT_PREFIX_PATH="$VENV" bash -c "
  set -e
  export PATH=\"$VENV/bin:\$PATH\"
  source '$WS/install2/setup.bash'
  echo '--- package'
  ros2 interface package radae_nav
  echo '--- show'
  ros2 interface show radae_nav/msg/EpisodeResult
  echo '--- rclpy'
  python - $MSGS <<'PY'
import array, importlib, sys
from rclpy.serialization import serialize_message, deserialize_message
from rosidl_runtime_py.set_message import set_message_fields
from rosidl_runtime_py.convert import message_to_ordereddict
import radae_nav.msg
from radae_nav.msg import EpisodeResult, NavAction
assert radae_nav.msg.__file__.startswith('$I2/'), radae_nav.msg.__file__
for name in sys.argv[1:]:
    cls = getattr(radae_nav.msg, name)
    m = cls()
    # Non-default values in every field that takes them, so a field lost or swapped shows.
    fields = {}
    for i, (f, t) in enumerate(cls.get_fields_and_field_types().items()):
        v = None
        if t.startswith('uint') or t.startswith('int'):
            v = i + 1
        elif t == 'boolean':
            v = True
        elif t in ('float', 'double'):
            v = i + 0.5
        elif t == 'string':
            v = 'x%d' % i
        elif t.startswith('float[') or t.startswith('sequence<float'):
            v = [0.25, 0.5, 0.75]
        elif t.startswith('boolean['):
            v = [True, False, True]
        elif t.startswith('sequence<uint32') or t.startswith('sequence<int'):
            v = [3, 1, 4]
        elif t == 'std_msgs/Header':
            v = {'stamp': {'sec': 12, 'nanosec': 345}, 'frame_id': 'base_link'}
        if v is not None:
            fields[f] = v
    set_message_fields(m, fields)
    data = serialize_message(m)
    back = deserialize_message(data, cls)
    assert back == m, (name, back, m)
    d = message_to_ordereddict(back)
    print('roundtrip', 'radae_nav/msg/' + name, len(data), 'bytes', dict(d))
PY
") || fail "ROS 2: sourcing install2/setup.bash, ros2 interface or the rclpy round trip failed: $out"
echo "$out"
for m in $MSGS; do
  echo "$out" | grep -qx "radae_nav/msg/$m" || fail "ROS 2: ros2 interface package radae_nav lacks msg/$m"
  echo "$out" | grep -q "^roundtrip radae_nav/msg/$m " || fail "ROS 2: no rclpy round trip of $m"
done
show=$(echo "$out" | sed -n '/^--- show$/,/^--- rclpy$/p')
# Every field line of EpisodeResult.msg (comments stripped), and the Header expanded.
while read -r line; do
  line="${line%%#*}"; line="$(echo "$line" | sed 's/[[:space:]]*$//')"
  [ -n "$line" ] || continue
  echo "$show" | grep -qxF "$line" || fail "ROS 2: ros2 interface show lacks '$line'"
done < "$SRC/msg/EpisodeResult.msg"
echo "$show" | grep -qE '^[[:space:]]+string frame_id$' || fail "ROS 2: ros2 interface show did not expand std_msgs/Header"
if [ -n "${RADAE_COLCON_ROS2_INSTALL:-}" ]; then
  mkdir -p "$RADAE_COLCON_ROS2_INSTALL"
  cp -a "$WS/install2/." "$RADAE_COLCON_ROS2_INSTALL/"
  echo "ROS 2 install base copied to $RADAE_COLCON_ROS2_INSTALL"
  [ "${RADAE_COLCON_ROS2_ONLY:-0}" = 1 ] && exit 0
fi

if [ "${RADAE_COLCON_NO_TEST:-0}" != 1 ]; then
  echo "== colcon test, ROS_VERSION=2"
  # ctest runs CMakeLists.txt's radae_nav_cargo_test: `cargo test --lib` by default, in the
  # shared target directory.
  (cd "$WS" && ros2_env "$COLCON" --log-base "$WS/log_test2" test --build-base build2 \
    --install-base install2 --event-handlers console_direct-) \
    || fail "colcon test (ROS 2) exited non-zero"
  check_colcon_test "ROS 2" build2 "$WS/log_test2"
fi
fi  # ROS2

echo "== ROS_VERSION=1 (catkin + message_generation, cargo profile $PROFILE)"
t=$(date +%s.%N)
(cd "$WS" && ROS_VERSION=1 "$COLCON" build --build-base build1 --install-base install1 \
  --event-handlers console_direct- \
  --cmake-args -DPYTHON_EXECUTABLE=/usr/bin/python3 -DRADAE_CARGO_PROFILE="$PROFILE" \
  -DRADAE_CARGO_FEATURES="$FEATURES") \
  || fail "colcon build (ROS 1) exited non-zero"
echo "colcon_build: ROS 1 build took $(since "$t") s"
I1="$WS/install1/radae_nav"
[ -x "$I1/lib/radae_nav/radae-nav" ] || fail "ROS 1: lib/radae_nav/radae-nav not installed"
[ -f "$I1/share/radae_nav/package.xml" ] || fail "ROS 1: share/radae_nav/package.xml missing"
ls "$I1/share/radae_nav/msg/"*.msg >/dev/null 2>&1 || fail "ROS 1: share/radae_nav/msg/*.msg missing"
[ -d "$I1/share/radae_nav/launch_configs" ] || fail "ROS 1: share/radae_nav/launch_configs missing"
for m in $MSGS; do
  [ -f "$I1/include/radae_nav/$m.h" ] || fail "ROS 1: gencpp header include/radae_nav/$m.h missing"
  [ -f "$I1/lib/python3/dist-packages/radae_nav/msg/_$m.py" ] || fail "ROS 1: genpy class _$m.py missing"
done
# The reference md5sums: genmsg's own computation over msg/, which tests/ros1/md5.rs holds
# the Rust nodes' messages to.
ref=$(/usr/bin/python3 - "$SRC/msg" $MSGS <<'PY'
import sys, genmsg, genmsg.msg_loader, genmsg.gentools
d, names = sys.argv[1], sys.argv[2:]
search = {'radae_nav': [d], 'std_msgs': ['/usr/share/std_msgs/msg']}
for n in names:
    ctx = genmsg.MsgContext.create_default()
    spec = genmsg.msg_loader.load_msg_by_type(ctx, 'radae_nav/' + n, search)
    genmsg.msg_loader.load_depends(ctx, spec, search)
    print('md5', 'radae_nav/' + n, genmsg.gentools.compute_md5(ctx, spec))
PY
) || fail "genmsg could not compute the md5sums of msg/"
# A roscpp-side user: a C++ program on the installed gencpp headers (and Debian's
# roscpp_serialization) prints the md5sum and round-trips an EpisodeResult.
cat > "$WS/gencpp_check.cpp" <<'CPP'
#include <radae_nav/EpisodeResult.h>
#include <ros/serialization.h>
#include <iostream>
int main() {
  radae_nav::EpisodeResult m;
  m.header.frame_id = "base_link";
  m.episode = 42;
  m.move = radae_nav::EpisodeResult::MOVE_RIGHT;
  m.collided = true;
  m.l_w = 12.5f;
  namespace ser = ros::serialization;
  uint32_t n = ser::serializationLength(m);
  boost::shared_array<uint8_t> buf(new uint8_t[n]);
  ser::OStream out(buf.get(), n);
  ser::serialize(out, m);
  radae_nav::EpisodeResult back;
  ser::IStream in(buf.get(), n);
  ser::deserialize(in, back);
  if (back.episode != 42 || back.move != 2 || !back.collided || back.l_w != 12.5f ||
      back.header.frame_id != "base_link")
    return 1;
  std::cout << "md5 radae_nav/EpisodeResult "
            << ros::message_traits::MD5Sum<radae_nav::EpisodeResult>::value() << std::endl;
  std::cout << "gencpp roundtrip " << n << " bytes" << std::endl;
  return 0;
}
CPP
g++ -std=c++17 -I"$I1/include" "$WS/gencpp_check.cpp" -o "$WS/gencpp_check" \
  -lroscpp_serialization -lrostime -lcpp_common \
  || fail "ROS 1: a C++ program on the installed gencpp headers does not build"
cpp=$("$WS/gencpp_check") || fail "ROS 1: the gencpp round trip failed"
echo "$cpp"
# The ROS tools in a clean environment, as a user's shell after sourcing the workspace.
out=$(env -i HOME="$WS" PATH=/usr/bin:/bin ROS_HOME="$WS/ros_home" bash -c "
  set -e
  source '$WS/install1/setup.bash'
  echo \"find=\$(rospack find radae_nav)\"
  rosrun radae_nav radae-nav --help | head -1
  echo '--- rosmsg'
  rosmsg show radae_nav/EpisodeResult
  echo '--- rospy'
  /usr/bin/python3 - $MSGS <<'PY'
import sys
import radae_nav.msg
from radae_nav.msg import EpisodeResult
assert radae_nav.msg.__file__.startswith('$I1/'), radae_nav.msg.__file__
for n in sys.argv[1:]:
    print('md5', 'radae_nav/' + n, getattr(radae_nav.msg, n)._md5sum)
PY
") || fail "ROS 1: sourcing install1/setup.bash, rospack find, rosrun, rosmsg or the import failed: $out"
echo "$out"
echo "$out" | grep -q "find=$I1/share/radae_nav" || fail "ROS 1: rospack find gave the wrong path"
echo "$out" | grep -qi "growing deep network" || fail "ROS 1: rosrun radae_nav radae-nav did not run it"
rosmsg=$(echo "$out" | sed -n '/^--- rosmsg$/,/^--- rospy$/p')
for f in 'uint32 episode' 'bool collided' 'float32 predict_ms' '  uint32 seq' '  string frame_id'; do
  echo "$rosmsg" | grep -qxF "$f" || fail "ROS 1: rosmsg show radae_nav/EpisodeResult lacks '$f'"
done
for m in $MSGS; do
  want=$(echo "$ref" | grep "^md5 radae_nav/$m ") || fail "genmsg gave no md5 for $m"
  echo "$out" | grep -qxF "$want" || fail "ROS 1: genpy's $m md5 differs from genmsg's ($want)"
done
echo "$cpp" | grep -qxF "$(echo "$ref" | grep '^md5 radae_nav/EpisodeResult ')" \
  || fail "ROS 1: gencpp's EpisodeResult md5 differs from genmsg's"
if [ -n "${RADAE_COLCON_ROS1_INSTALL:-}" ]; then
  mkdir -p "$RADAE_COLCON_ROS1_INSTALL"
  cp -a "$WS/install1/." "$RADAE_COLCON_ROS1_INSTALL/"
  echo "ROS 1 install base copied to $RADAE_COLCON_ROS1_INSTALL"
fi

if [ "${RADAE_COLCON_NO_TEST:-0}" != 1 ]; then
  echo "== colcon test, ROS_VERSION=1"
  # ctest runs CMakeLists.txt's radae_nav_cargo_test: `cargo test --lib` by default.
  (cd "$WS" && ROS_VERSION=1 "$COLCON" --log-base "$WS/log_test1" test --build-base build1 \
    --install-base install1 --event-handlers console_direct-) || fail "colcon test (ROS 1) exited non-zero"
  check_colcon_test "ROS 1" build1 "$WS/log_test1"
fi
[ -f "$SRC/.cargo/config.toml" ] && fail "the build wrote into the checkout ($SRC/.cargo/config.toml)"
if [ "$ROS2" = 1 ]; then
  echo "colcon_build: OK (profile $PROFILE_DIR)"
else
  echo "colcon_build: OK for ROS 1 only, ROS 2 SKIPPED (profile $PROFILE_DIR)"
fi
