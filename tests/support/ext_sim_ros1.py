"""An external simulator as a user would write one, on Debian's rospy (run it with
/usr/bin/python3), for tests/ros1/ext_sim.rs.

A differential-drive robot in an open world, stepped in simulated time (5 ms steps) and paced
against the wall clock at SPEED times real time. One loop publishes /clock
(rosgraph_msgs/Clock, 100 Hz of sim time) and /odom (nav_msgs/Odometry, 50 Hz) stamped with
that clock, and makes /scan (sensor_msgs/LaserScan, 40 Hz, 1081 beams over 270 degrees, no
returns, stamped with its step), which a sensor thread publishes LATENCY later, as Gazebo's
sensor threads do: a laser rendered after its world step reaches the nodes behind that step's
/clock. It drives the robot with the last /cmd_vel (geometry_msgs/Twist) received, for ever,
as a base without a command timeout would.

While the file STALL exists no scan is published (the clock and odometry go on): a stalled
laser. The first zero /cmd_vel after the last scan before the stall was published is
reported with its wall and sim delay and the distance driven since that scan.

Prints one JSON object per line on stdout:
  {"event": "ready"}                               publishers and subscriber up
  {"event": "matched", "topic": "/scan", "t": ...} a first subscriber on /scan (t: the wall
                                                   clock, time.time())
  {"event": "cmd", ...}                            the first /cmd_vel received
  {"event": "moving", ...}                         forward speed reached 0.25 m/s
  {"event": "stall", ...}                          the first scan left out
  {"event": "stall_stopped", ...}                  the first zero /cmd_vel after it
  {"event": "resume", ...}                         scans again; what the stall did
  {"event": "state", ...}                          every 0.5 s of wall time
  {"event": "summary", ...}                        at the end
argv: SPEED, STALL (a path), DURATION (wall seconds), LATENCY ("MIN-MAX" in ms of wall time,
uniform, fixed seed; default 0-0), CLOCK ("sim", default; "wall": no /clock, every stamp from
the wall clock, for tests/ros_tools/clock_mismatch.rs). Ends on SIGINT or after DURATION."""
import collections
import copy
import json
import math
import os
import random
import signal
import sys
import threading
import time

import rospy
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import LaserScan

speed, stall_file, duration = float(sys.argv[1]), sys.argv[2], float(sys.argv[3])
# The laser's latency (wall time), drawn per scan; scans stay in order.
LATENCY = sys.argv[4] if len(sys.argv) > 4 else "0-0"
LAT_MIN, LAT_MAX = (float(v) / 1000.0 for v in LATENCY.split("-"))
CLOCK = sys.argv[5] if len(sys.argv) > 5 else "sim"
DT = 0.005          # physics step, s of sim time
DT_NS = 5000000     # the same in ns: stamps from integers, never rounded back a second
CLOCK_EVERY = 2     # 100 Hz
ODOM_EVERY = 4      # 50 Hz
SCAN_EVERY = 5      # 40 Hz
BEAMS = 1081

lock = threading.Lock()
cmd = {"v": 0.0, "w": 0.0, "count": 0, "wall": None}
listeners = []  # callbacks on each /cmd_vel, under lock


def emit(obj):
    sys.stdout.write(json.dumps(obj) + "\n")
    sys.stdout.flush()


def on_cmd(m):
    with lock:
        cmd["v"], cmd["w"] = m.linear.x, m.angular.z
        cmd["count"] += 1
        cmd["wall"] = time.time()
        for f in listeners:
            f(m.linear.x, m.angular.z)


def to_time(ns):
    return rospy.Time(*divmod(ns, 1000000000))


def stamp_of(step):
    if CLOCK == "wall":
        return to_time(time.time_ns())
    return to_time(step * DT_NS)


rospy.init_node("ext_sim", disable_signals=True)
clock_pub = rospy.Publisher("/clock", Clock, queue_size=10)
odom_pub = rospy.Publisher("/odom", Odometry, queue_size=10)
scan_pub = rospy.Publisher("/scan", LaserScan, queue_size=10)
rospy.Subscriber("/cmd_vel", Twist, on_cmd, queue_size=10)
emit({"event": "ready"})

scan = LaserScan()
scan.header.frame_id = "laser"
scan.angle_min = -0.75 * math.pi
scan.angle_max = 0.75 * math.pi
scan.angle_increment = (scan.angle_max - scan.angle_min) / (BEAMS - 1)
scan.time_increment = 0.0
scan.scan_time = SCAN_EVERY * DT
scan.range_min = 0.1
scan.range_max = 30.0
scan.ranges = [float("inf")] * BEAMS



odom = Odometry()
odom.header.frame_id = "odom"
odom.child_frame_id = "base_link"

x = y = th = 0.0
travelled = 0.0
step = 0
sim = 0.0
scans = 0
max_lag = 0.0
last_scan = None        # (wall, sim, travelled) when the last scan was published
stall = None            # the stall under way
wall0 = time.time()
next_state = wall0
reported_cmd = False
scan_matched = False
v = w = 0.0


def stall_listener(lv, lw):
    # Under lock: the first zero command once the last scan before the stall is out (none in
    # flight) is the stop; it is timed from that scan.
    s = stall
    if s is None:
        return
    if s["stopped"] is None and lv == 0.0 and lw == 0.0 and not sensor_queue:
        s["stopped"] = {"wall": time.time(), "sim": sim, "travelled": travelled,
                        "last_scan": last_scan}
    elif s["stopped"] is not None and (lv != 0.0 or lw != 0.0):
        s["moved_after_stop"] += 1


listeners.append(stall_listener)
rng = random.Random(7)
sensor_queue = collections.deque()
sensor_cv = threading.Condition()


def sensor_thread():
    global last_scan
    # Publishes each scan when its latency has passed, as a simulator's sensor thread does.
    while True:
        with sensor_cv:
            while not sensor_queue:
                sensor_cv.wait(0.1)
            due, m = sensor_queue[0]
            wait = due - time.time()
            if wait > 0:
                sensor_cv.wait(wait)
                continue
        scan_pub.publish(m)
        with lock:
            last_scan = (time.time(), sim, travelled)
            sensor_queue.popleft()


threading.Thread(target=sensor_thread, daemon=True).start()
stop = threading.Event()
signal.signal(signal.SIGINT, lambda *_: stop.set())
while not stop.is_set() and time.time() - wall0 < duration:
    # Pace: sim time runs SPEED times faster than the wall clock; late steps catch up.
    target = wall0 + sim / speed
    now = time.time()
    if target > now + 0.002:
        # Sleeps of 2 ms or more, not one per 0.5 ms step at 10x: fewer wake-ups.
        time.sleep(target - now)
    elif target < now:
        max_lag = max(max_lag, now - target)
    with lock:
        if cmd["v"] >= 0.25 > v:
            emit({"event": "moving", "sim": sim})
        v, w = cmd["v"], cmd["w"]
    x += v * math.cos(th) * DT
    y += v * math.sin(th) * DT
    th += w * DT
    travelled += abs(v) * DT
    step += 1
    sim = step * DT
    stamp = stamp_of(step)
    if CLOCK == "sim" and step % CLOCK_EVERY == 0:
        clock_pub.publish(Clock(clock=stamp))
    if step % ODOM_EVERY == 0:
        odom.header.stamp = stamp
        odom.pose.pose.position.x, odom.pose.pose.position.y = x, y
        odom.pose.pose.orientation.z = math.sin(th / 2.0)
        odom.pose.pose.orientation.w = math.cos(th / 2.0)
        odom.twist.twist.linear.x, odom.twist.twist.angular.z = v, w
        odom_pub.publish(odom)
    if step % SCAN_EVERY == 0:
        if not scan_matched and scan_pub.get_num_connections() > 0:
            scan_matched = True
            emit({"event": "matched", "topic": "/scan", "t": time.time(), "sim": sim})
        stalled = os.path.exists(stall_file)
        started = None
        with lock:
            if stalled and stall is None:
                stall = {"wall": time.time(), "sim": sim, "stopped": None,
                         "moved_after_stop": 0}
                started = stall
            elif not stalled and stall is not None:
                s, stall = stall, None
                st = s["stopped"]
                emit({"event": "resume", "wall_stall": time.time() - s["wall"],
                      "sim_stall": sim - s["sim"], "stopped": st is not None,
                      "travelled_during_stall":
                          travelled - st["last_scan"][2] if st else None,
                      "moved_after_stop": s["moved_after_stop"]})
        if stalled:
            if started is not None:
                emit({"event": "stall", "sim": sim, "v": v, "w": w})
        else:
            m = copy.copy(scan)
            m.header = copy.copy(scan.header)
            m.header.stamp = stamp
            due = time.time() + rng.uniform(LAT_MIN, LAT_MAX)
            with sensor_cv:
                # In order: never before the scan ahead of it.
                due = max(due, sensor_queue[-1][0]) if sensor_queue else due
                sensor_queue.append((due, m))
                sensor_cv.notify()
            scans += 1
    with lock:
        s = stall
        if s is not None and s["stopped"] is not None and not s.get("told"):
            s["told"] = True
            st = s["stopped"]
            ls = st["last_scan"]
            emit({"event": "stall_stopped", "wall_delay": st["wall"] - ls[0],
                  "sim_delay": st["sim"] - ls[1],
                  "travelled": st["travelled"] - ls[2], "last_scan_sim": ls[1],
                  "sim": st["sim"]})
        if not reported_cmd and cmd["count"] > 0:
            reported_cmd = True
            emit({"event": "cmd", "sim": sim})
    if time.time() >= next_state:
        next_state += 0.5
        emit({"event": "state", "sim": sim, "wall": time.time() - wall0, "x": x, "y": y,
              "th": th, "v": v, "w": w, "travelled": travelled, "scans": scans,
              "max_lag": max_lag})
emit({"event": "summary", "sim": sim, "wall": time.time() - wall0, "travelled": travelled,
      "scans": scans, "cmds": cmd["count"], "max_lag": max_lag})
# rospy's own shutdown hooks print tracebacks when cut short; nothing is left to flush.
os._exit(0)
