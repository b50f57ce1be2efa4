#!/usr/bin/env bash
# Builds radae_nav with colcon both ways in a temporary workspace and checks what got
# installed (colcon exits 0 even when no plugin built anything, so the files are the test):
#
#   ROS_VERSION=2: ament_cargo via PyPI colcon-cargo-ros2 -> install/radae_nav/lib/radae_nav/<exe>,
#                  share/radae_nav/{package.xml,msg,launch_configs}, the ament index entry.
#   ROS_VERSION=1: catkin via colcon + Debian catkin -> after sourcing install/setup.bash,
#                  `rospack find radae_nav` and `rosrun radae_nav radae-nav` work.
#
# Then `colcon test` each way runs the library's unit tests (`cargo test --lib`: ROS 2 via
# colcon-cargo-ros2's test task, ROS 1 via the ctest test in CMakeLists.txt), and
# `colcon test-result` must report them, with cargo's own summary showing tests passed and
# none failed (colcon test exits 0 even when nothing ran).
#
# Slow (a cargo build of the whole package); scripts/test.sh runs it once. CARGO_TARGET_DIR
# (default: this checkout's target/) is shared by both builds so dependencies build once;
# RADAE_COLCON_PROFILE picks the cargo profile (default dev, to reuse the debug build);
# RADAE_CARGO_FEATURES the cargo features of both builds (scripts/test.sh: camera, which
# tests/ros2_launch.rs needs and the earlier camera tests already built).
#
# RADAE_COLCON_ROS2_INSTALL=DIR copies the ROS 2 install base (DIR/radae_nav/...) to DIR for
# tests/ros2_launch.rs; with RADAE_COLCON_ROS2_ONLY=1 the script stops there.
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

# The sources as they are now (committed or not), without build output: colcon-cargo-ros2
# writes .cargo/config.toml into the package, which must not land in the checkout.
mkdir -p "$WS/src/radae_nav"
(cd "$SRC" && git ls-files -co --exclude-standard -z | xargs -0 cp --parents -t "$WS/src/radae_nav")

echo "== ROS_VERSION=2 (ament_cargo, cargo profile $PROFILE)"
# colcon-cargo-ros2 imports ament_index_python, which comes from Debian (python3-ament-index):
# expose that one module to the PyPI colcon's Python, not all of Debian's dist-packages.
AMENT_PY=/usr/lib/python3/dist-packages/ament_index_python
[ -d "$AMENT_PY" ] || fail "$AMENT_PY missing: run scripts/install-test-deps.sh"
mkdir -p "$WS/pylib" && ln -s "$AMENT_PY" "$WS/pylib/"
cargo_args=()
[ "$PROFILE" = dev ] || cargo_args+=(--profile "$PROFILE")
[ -z "$FEATURES" ] || cargo_args+=(--features "$FEATURES")
[ ${#cargo_args[@]} -eq 0 ] || cargo_args=(--cargo-args "${cargo_args[@]}")
(cd "$WS" && PYTHONPATH="$WS/pylib${PYTHONPATH:+:$PYTHONPATH}" ROS_VERSION=2 colcon build --build-base build2 --install-base install2 \
  --event-handlers console_direct- "${cargo_args[@]}") || fail "colcon build (ROS 2) exited non-zero"
I2="$WS/install2/radae_nav"
[ -x "$I2/lib/radae_nav/radae-nav" ] || fail "ROS 2: lib/radae_nav/radae-nav not installed"
"$I2/lib/radae_nav/radae-nav" --help | grep -q replay || fail "ROS 2: installed radae-nav does not run"
[ -f "$I2/share/radae_nav/package.xml" ] || fail "ROS 2: share/radae_nav/package.xml missing"
ls "$I2/share/radae_nav/msg/"*.msg >/dev/null 2>&1 || fail "ROS 2: share/radae_nav/msg/*.msg missing"
[ -d "$I2/share/radae_nav/launch_configs" ] || fail "ROS 2: share/radae_nav/launch_configs missing"
[ -e "$I2/share/ament_index/resource_index/packages/radae_nav" ] || fail "ROS 2: ament index entry missing"
cmp -s "$SRC/msg/NavAction.msg" "$I2/share/radae_nav/msg/NavAction.msg" || fail "ROS 2: installed msg differs"
case ",$FEATURES," in *,camera,*)
  # colcon-cargo-ros2 installs the binaries from the shared target directory: a cargo run
  # without the feature in between would have put other ones there.
  ! grep -aq "built without the" "$I2/lib/radae_nav/camera_node" \
    || fail "ROS 2: camera_node was installed without the camera feature";;
esac
echo "ROS 2 install: $(cd "$I2" && find lib share -maxdepth 3 | sort | tr '\n' ' ')"
if [ -n "${RADAE_COLCON_ROS2_INSTALL:-}" ]; then
  mkdir -p "$RADAE_COLCON_ROS2_INSTALL"
  cp -a "$WS/install2/." "$RADAE_COLCON_ROS2_INSTALL/"
  echo "ROS 2 install base copied to $RADAE_COLCON_ROS2_INSTALL"
  [ "${RADAE_COLCON_ROS2_ONLY:-0}" = 1 ] && exit 0
fi

echo "== colcon test, ROS_VERSION=2"
# colcon-cargo-ros2 tests with `cargo test --target-dir build2/radae_nav`: that target's profile
# directory is the shared one, so the dependencies built above are reused, not built again.
[ -e "$WS/build2/radae_nav/$PROFILE_DIR" ] \
  || ln -s "$CARGO_TARGET_DIR/$PROFILE_DIR" "$WS/build2/radae_nav/$PROFILE_DIR"
test_args=(--cargo-args --lib)
[ "$PROFILE" = dev ] || test_args+=(--profile "$PROFILE")
[ -z "$FEATURES" ] || test_args+=(--features "$FEATURES")
(cd "$WS" && PYTHONPATH="$WS/pylib${PYTHONPATH:+:$PYTHONPATH}" ROS_VERSION=2 colcon --log-base "$WS/log_test2" \
  test --build-base build2 --install-base install2 --event-handlers console_direct- "${test_args[@]}") \
  || fail "colcon test (ROS 2) exited non-zero"
check_colcon_test "ROS 2" build2 "$WS/log_test2"

echo "== ROS_VERSION=1 (catkin, cargo profile $PROFILE)"
(cd "$WS" && ROS_VERSION=1 colcon build --build-base build1 --install-base install1 \
  --event-handlers console_direct- \
  --cmake-args -DPYTHON_EXECUTABLE=/usr/bin/python3 -DRADAE_CARGO_PROFILE="$PROFILE" \
  -DRADAE_CARGO_FEATURES="$FEATURES") \
  || fail "colcon build (ROS 1) exited non-zero"
I1="$WS/install1/radae_nav"
[ -x "$I1/lib/radae_nav/radae-nav" ] || fail "ROS 1: lib/radae_nav/radae-nav not installed"
[ -f "$I1/share/radae_nav/package.xml" ] || fail "ROS 1: share/radae_nav/package.xml missing"
ls "$I1/share/radae_nav/msg/"*.msg >/dev/null 2>&1 || fail "ROS 1: share/radae_nav/msg/*.msg missing"
[ -d "$I1/share/radae_nav/launch_configs" ] || fail "ROS 1: share/radae_nav/launch_configs missing"
# The ROS tools in a clean environment, as a user's shell after sourcing the workspace.
out=$(env -i HOME="$WS" PATH=/usr/bin:/bin ROS_HOME="$WS/ros_home" bash -c "
  set -e
  source '$WS/install1/setup.bash'
  echo \"find=\$(rospack find radae_nav)\"
  rosrun radae_nav radae-nav --help | head -1
") || fail "ROS 1: sourcing install1/setup.bash, rospack find or rosrun failed: $out"
echo "$out"
echo "$out" | grep -q "find=$I1/share/radae_nav" || fail "ROS 1: rospack find gave the wrong path"
echo "$out" | grep -qi "growing deep network" || fail "ROS 1: rosrun radae_nav radae-nav did not run it"

echo "== colcon test, ROS_VERSION=1"
# ctest runs CMakeLists.txt's radae_nav_cargo_test: `cargo test --lib` by default.
(cd "$WS" && ROS_VERSION=1 colcon --log-base "$WS/log_test1" test --build-base build1 --install-base install1 \
  --event-handlers console_direct-) || fail "colcon test (ROS 1) exited non-zero"
check_colcon_test "ROS 1" build1 "$WS/log_test1"
[ -f "$SRC/.cargo/config.toml" ] && fail "the build wrote into the checkout ($SRC/.cargo/config.toml)"
echo "colcon_build: OK (profile $PROFILE_DIR)"
