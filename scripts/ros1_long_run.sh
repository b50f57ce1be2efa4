#!/usr/bin/env bash
# A long navigation run over ROS 1, beside the same run in process: sim_node + safety_node
# + radae_node started by roslaunch (launch_configs/sim.launch) on a private roscore
# (127.0.0.1, a free port), in simulated time, until N episodes have ended; then
# `radae-nav experiment` with the same world, start, seed and depth. Prints L_NW per window
# of 25 episodes for both, so one can see whether the nodes learn as the experiment does.
#
#   scripts/ros1_long_run.sh [EPISODES=500] [SEED=1] [LAYERS=3] [WORLD=indoor] [SIM_SPEED=10] [METHOD=paper]
#
# (Above about 10x the nodes' topics fall behind sim time and the safety layer's watchdog
# holds the robot.)
#
# Needs Debian's ROS 1 (roscore, roslaunch, rostopic) and a release build (made here).
# Writes into out/ros1_long_run/: episodes.csv (from /radae/episode), roslaunch.log and the
# in-process experiment's files. Stops only the processes it started.
set -euo pipefail
N=${1:-500}
SEED=${2:-1}
LAYERS=${3:-3}
WORLD=${4:-indoor}
SPEED=${5:-10}
METHOD=${6:-paper}
ROOT=$(cd "$(dirname "$0")/.." && pwd)
OUT="$ROOT/out/ros1_long_run"
mkdir -p "$OUT"
cargo build --release --quiet --manifest-path "$ROOT/Cargo.toml" \
    --bin sim_node --bin safety_node --bin radae_node --bin radae-nav

WORK=$(mktemp -d)
PIDS=()
cleanup() {
    for p in "${PIDS[@]}"; do
        kill -INT -- "-$p" 2>/dev/null || true
    done
    sleep 2
    for p in "${PIDS[@]}"; do
        kill -KILL -- "-$p" 2>/dev/null || true
    done
    rm -rf "$WORK"
}
trap cleanup EXIT

# A catkin-like prefix, as an install space would hold the nodes.
PREFIX="$WORK/install"
mkdir -p "$PREFIX/lib/radae_nav" "$PREFIX/share/radae_nav"
touch "$PREFIX/.catkin"
for n in sim_node safety_node radae_node; do
    ln -s "$ROOT/target/release/$n" "$PREFIX/lib/radae_nav/$n"
done
cp "$ROOT/package.xml" "$PREFIX/share/radae_nav/"
ln -s "$ROOT/launch_configs" "$PREFIX/share/radae_nav/launch_configs"
ln -s "$ROOT/msg" "$PREFIX/share/radae_nav/msg"
# Python classes of our messages (what catkin's message_generation installs), for rostopic.
PY="$WORK/py/radae_nav/msg"
mkdir -p "$PY"
/usr/bin/python3 /usr/lib/genpy/genmsg_py.py -p radae_nav "-Iradae_nav:$ROOT/msg" \
    -Istd_msgs:/usr/share/std_msgs/msg -o "$PY" "$ROOT"/msg/*.msg
/usr/bin/python3 /usr/lib/genpy/genmsg_py.py --initpy -p radae_nav -o "$PY"
touch "$WORK/py/radae_nav/__init__.py"
export PYTHONPATH="$WORK/py${PYTHONPATH:+:$PYTHONPATH}"

PORT=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
export ROS_MASTER_URI="http://127.0.0.1:$PORT" ROS_IP=127.0.0.1 ROS_HOSTNAME=127.0.0.1
export ROS_HOME="$WORK/home" ROS_LOG_DIR="$WORK/home/log" PYTHONUNBUFFERED=1
export CMAKE_PREFIX_PATH="$PREFIX" ROS_PACKAGE_PATH="$PREFIX/share" ROS_VERSION=1
export ROS_DISTRO=noetic ROS_ETC_DIR=/etc/ros ROS_ROOT=/usr/share/ros
mkdir -p "$ROS_LOG_DIR"

setsid roscore -p "$PORT" >/dev/null 2>&1 &
PIDS+=($!)
for _ in $(seq 60); do
    rosparam get /run_id >/dev/null 2>&1 && break
    sleep 0.5
done
setsid rostopic echo -p /radae/episode >"$OUT/episodes.csv" 2>/dev/null &
PIDS+=($!)
setsid roslaunch "$ROOT/launch_configs/sim.launch" "world:=$WORLD" "seed:=$SEED" \
    "layers:=$LAYERS" "sim_speed:=$SPEED" "method:=$METHOD" lockstep:=true image_width:=128 image_height:=96 \
    >"$OUT/roslaunch.log" 2>&1 &
PIDS+=($!)

T0=$(date +%s)
while :; do
    done_eps=$(($(wc -l <"$OUT/episodes.csv") - 1))
    [ "$done_eps" -ge "$N" ] && break
    if ! kill -0 "${PIDS[2]}" 2>/dev/null; then
        echo "roslaunch exited; see $OUT/roslaunch.log" >&2
        exit 1
    fi
    printf '\r%d/%d episodes over ROS 1, %d s' "$done_eps" "$N" $(($(date +%s) - T0)) >&2
    sleep 5
done
echo >&2
echo "ROS 1: $N episodes in $(($(date +%s) - T0)) s wall"

"$ROOT/target/release/radae-nav" experiment --world "$WORLD" --models radae --method "$METHOD" \
    --layers "$LAYERS" --seeds "$SEED" --episodes "$N" --quiet --out "$OUT/in_process" >/dev/null

python3 - "$OUT" "$N" <<'EOF'
import csv, json, sys
out, n = sys.argv[1], int(sys.argv[2])
rows = list(csv.DictReader(open(f'{out}/episodes.csv')))[:n]
ros = [r['field.collided'] in ('1', 'True') for r in rows]
run = json.load(open(f'{out}/in_process/results.json'))['runs'][0]
win = lambda b: [100 * sum(b[i:i + 25]) / 25 for i in range(0, len(b) - 24, 25)]
w_ros, w_in = win(ros), run['l_nw_windows']
print('window  L_NW % ROS 1  L_NW % in process')
for i, (a, b) in enumerate(zip(w_ros, w_in)):
    print(f'{25 * i:>6} {a:>12.1f} {b:>18.1f}')
k = len(w_ros) // 2
mean = lambda v: sum(v) / max(len(v), 1)
print(f'first {k} windows: ROS 1 {mean(w_ros[:k]):.1f} %, in process {mean(w_in[:k]):.1f} %')
print(f'last {len(w_ros) - k} windows: ROS 1 {mean(w_ros[k:]):.1f} %, in process {mean(w_in[k:]):.1f} %')
EOF
