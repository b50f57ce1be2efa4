"""An external ROS 2 simulator as a user would write one, on the genuine rclpy of ROS 2 Jazzy
(run it with the venv's python: support::ros2_command), for tests/ros2/ext_sim.rs and
tests/ros_tools/clock_mismatch.rs. The ROS 2 twin of ext_sim_ros1.py.

A differential-drive robot (a disc of radius 0.25 m) in a closed square room, stepped in
simulated time (5 ms steps) and paced against the wall clock at SPEED times real time. One
loop publishes /clock (rosgraph_msgs/Clock, 100 Hz of sim time) and /odom
(nav_msgs/Odometry, 50 Hz) stamped with that clock, has a camera thread render and publish a
640x480 rgb8 /camera/image_raw (sensor_msgs/Image, CAMERA_HZ of sim time, a ray-cast view of
the room's walls; a frame due while the last one is still being made is skipped), and makes
/scan
(sensor_msgs/LaserScan, 40 Hz, 1081 beams over 270 degrees from a laser 0.2 m ahead of the
centre, ray-cast against the walls), which a sensor thread publishes LATENCY later, as a
simulator's sensor threads do. Every publisher has a bridge's QoS (ros_gz_bridge's default:
reliable, keep last 10, volatile). It drives the robot with the last /cmd_vel
(geometry_msgs/Twist) received, for ever, as a base without a command timeout would, and
counts contacts: the disc touching a wall (the safety layer must stop the robot before).

CLOCK "wall" leaves /clock out and stamps everything with the wall clock (a driver on real
time), for nodes started on use_sim_time with no clock.

While the file STALL exists no scan is published (the clock, odometry and camera go on): a
stalled laser. The first zero /cmd_vel after the last scan before the stall was published is
reported with its wall and sim delay and the distance driven since that scan.

It also listens to /diagnostics (diagnostic_msgs/DiagnosticArray) and reports every status.

Prints one JSON object per line on stdout:
  {"event": "ready"}                               publishers and subscribers up
  {"event": "matched", "topic": ..., "t": ...}     a first subscriber on /scan or the camera
                                                   (t: the wall clock, time.time())
  {"event": "diag_publisher", "node": ..., "t": ...} a node's /diagnostics publisher first
                                                   discovered (its statuses can reach us)
  {"event": "cmd", ...}                            the first /cmd_vel received
  {"event": "moving", ...}                         forward speed reached 0.25 m/s
  {"event": "contact", ...}                        the robot touched a wall
  {"event": "stall", ...}                          the first scan left out
  {"event": "stall_stopped", ...}                  the first zero /cmd_vel after it
  {"event": "resume", ...}                         scans again; what the stall did
  {"event": "diag", ...}                           one status of a /diagnostics message
  {"event": "state", ...}                          every 0.5 s of wall time
  {"event": "summary", ...}                        at the end
argv: SPEED, STALL (a path), DURATION (wall seconds), LATENCY ("MIN-MAX" in ms of wall time,
uniform, fixed seed; default 0-0), CLOCK ("sim", default, or "wall"), CAMERA_HZ (default 10).
Ends on SIGINT or after DURATION."""
import array
import collections
import json
import math
import os
import random
import signal
import sys
import threading
import time

import numpy as np
import rclpy
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy, DurabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Image, LaserScan

speed, stall_file, duration = float(sys.argv[1]), sys.argv[2], float(sys.argv[3])
LATENCY = sys.argv[4] if len(sys.argv) > 4 else "0-0"
LAT_MIN, LAT_MAX = (float(v) / 1000.0 for v in LATENCY.split("-"))
CLOCK = sys.argv[5] if len(sys.argv) > 5 else "sim"
CAMERA_HZ = float(sys.argv[6]) if len(sys.argv) > 6 else 10.0
DT = 0.005          # physics step, s of sim time
DT_NS = 5000000     # the same in ns: stamps from integers, never rounded back a second
CLOCK_EVERY = 2     # 100 Hz
ODOM_EVERY = 4      # 50 Hz
SCAN_EVERY = 5      # 40 Hz
CAMERA_EVERY = max(1, round(1.0 / (CAMERA_HZ * DT)))
BEAMS = 1081
HALF = 3.0          # the room: walls at x, y = +-HALF, m
RADIUS = 0.25       # the robot's disc, m (safety_node's default robot_radius)
LASER_X = 0.2       # the laser ahead of the centre, m (safety_node's default laser_pose)
W, H = 640, 480     # the camera
FOV = math.radians(60.0)

lock = threading.Lock()
cmd = {"v": 0.0, "w": 0.0, "count": 0, "wall": None}
listeners = []  # callbacks on each /cmd_vel, under lock


out_lock = threading.Lock()


def emit(obj):
    with out_lock:
        sys.stdout.write(json.dumps(obj) + "\n")
        sys.stdout.flush()


def on_cmd(m):
    with lock:
        cmd["v"], cmd["w"] = m.linear.x, m.angular.z
        cmd["count"] += 1
        cmd["wall"] = time.time()
        for f in listeners:
            f(m.linear.x, m.angular.z)


def on_diag(m):
    for s in m.status:
        emit({"event": "diag", "wall": time.time() - wall0, "t": time.time(), "name": s.name,
              "level": int.from_bytes(s.level, "little") if isinstance(s.level, bytes)
              else int(s.level),
              "message": s.message, "values": {kv.key: kv.value for kv in s.values}})


def to_time(ns):
    sec, nsec = divmod(ns, 1000000000)
    return Time(sec=sec, nanosec=nsec)


def stamp_of(step):
    if CLOCK == "wall":
        return to_time(time.time_ns())
    return to_time(step * DT_NS)


def ray_box(px, py, angles):
    """Distance from (px, py) along each world angle to the room's walls."""
    c, s = np.cos(angles), np.sin(angles)
    with np.errstate(divide="ignore", invalid="ignore"):
        tx = np.where(c > 1e-12, (HALF - px) / c, np.where(c < -1e-12, (-HALF - px) / c, np.inf))
        ty = np.where(s > 1e-12, (HALF - py) / s, np.where(s < -1e-12, (-HALF - py) / s, np.inf))
    hit_x = tx < ty
    return np.minimum(tx, ty), hit_x, c, s


rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
node = rclpy.create_node("ext_sim")
bridge = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST,
                    depth=10, durability=DurabilityPolicy.VOLATILE)
clock_pub = node.create_publisher(Clock, "/clock", bridge) if CLOCK == "sim" else None
odom_pub = node.create_publisher(Odometry, "/odom", bridge)
scan_pub = node.create_publisher(LaserScan, "/scan", bridge)
image_pub = node.create_publisher(Image, "/camera/image_raw", bridge)
node.create_subscription(Twist, "/cmd_vel", on_cmd, bridge)
node.create_subscription(DiagnosticArray, "/diagnostics", on_diag,
                         QoSProfile(reliability=ReliabilityPolicy.RELIABLE,
                                    history=HistoryPolicy.KEEP_LAST, depth=100))


def graph_thread():
    # When each node's /diagnostics publisher is discovered: statuses it sent before are lost
    # (volatile), so a listener can only time a node's status from then.
    known = set()
    while True:
        for info in node.get_publishers_info_by_topic("/diagnostics"):
            name = info.node_namespace.rstrip("/") + "/" + info.node_name
            if name not in known:
                known.add(name)
                emit({"event": "diag_publisher", "node": name, "t": time.time()})
        time.sleep(0.02)


executor = SingleThreadedExecutor()
executor.add_node(node)
threading.Thread(target=executor.spin, daemon=True).start()
threading.Thread(target=graph_thread, daemon=True).start()
wall0 = time.time()
emit({"event": "ready"})

ANGLE_MIN, ANGLE_MAX = -0.75 * math.pi, 0.75 * math.pi
BEAM_ANGLES = np.linspace(ANGLE_MIN, ANGLE_MAX, BEAMS)
# Camera columns: left to right, bearings from +FOV/2 to -FOV/2.
COLUMN_ANGLES = np.arctan(np.linspace(1.0, -1.0, W) * math.tan(FOV / 2.0))
ROWS = np.arange(H, dtype=np.float32)[:, None]
FLOOR = np.array([90, 90, 90], dtype=np.uint8)
CEILING = np.array([200, 220, 240], dtype=np.uint8)
WALL_X = np.array([180, 60, 40], dtype=np.float32)   # the walls at x = +-HALF
WALL_Y = np.array([40, 120, 180], dtype=np.float32)  # the walls at y = +-HALF
# Ceiling above the horizon, floor below: what the walls are drawn over.
BACKGROUND = np.where(ROWS < H / 2.0, CEILING, FLOOR)[:, None, :].repeat(W, axis=1)


def make_scan(x, y, th, stamp):
    lx, ly = x + LASER_X * math.cos(th), y + LASER_X * math.sin(th)
    d, _, _, _ = ray_box(lx, ly, BEAM_ANGLES + th)
    m = LaserScan()
    m.header.frame_id = "laser"
    m.header.stamp = stamp
    m.angle_min, m.angle_max = ANGLE_MIN, ANGLE_MAX
    m.angle_increment = (ANGLE_MAX - ANGLE_MIN) / (BEAMS - 1)
    m.time_increment = 0.0
    m.scan_time = SCAN_EVERY * DT
    m.range_min, m.range_max = 0.1, 30.0
    m.ranges = array.array("f", d.astype(np.float32).tobytes())
    return m


def make_image(x, y, th, stamp):
    rel = COLUMN_ANGLES
    d, hit_x, c, s = ray_box(x, y, rel + th)
    d = np.maximum(d * np.cos(rel), 1e-3)  # perpendicular distance: straight walls
    half = np.minimum(H / 2.0, 0.5 * H / d).astype(np.float32)[None, :]
    wall = (ROWS >= H / 2.0 - half) & (ROWS < H / 2.0 + half)
    shade = np.clip(1.5 / d, 0.3, 1.0)[:, None]
    # Stripes 0.5 m wide along each wall, so that turning and driving move the picture.
    along = np.where(hit_x, y + d / np.cos(rel) * s, x + d / np.cos(rel) * c)
    stripe = (np.floor(along / 0.5) % 2 == 0)[:, None] * 0.3 + 0.7
    col = (np.where(hit_x[:, None], WALL_X, WALL_Y) * shade * stripe).astype(np.uint8)
    img = BACKGROUND.copy()
    np.copyto(img, col[None, :, :], where=wall[:, :, None])
    m = Image()
    m.header.frame_id = "camera"
    m.header.stamp = stamp
    m.height, m.width, m.encoding, m.is_bigendian, m.step = H, W, "rgb8", 0, 3 * W
    data = array.array("B")
    data.frombytes(img.data)
    m.data = data
    return m


odom = Odometry()
odom.header.frame_id = "odom"
odom.child_frame_id = "base_link"

x = y = th = 0.0
travelled = 0.0
step = 0
sim = 0.0
scans = images = 0
contacts = 0
in_contact = False
min_clearance = math.inf
max_lag = 0.0
last_scan = None        # (wall, sim, travelled) when the last scan was published
stall = None            # the stall under way
next_state = wall0
reported_cmd = False
last_odom_wall = None
max_odom_gap = 0.0      # the longest wall time between two odometry messages, s
v = w = 0.0
matched = {"/scan": scan_pub, "/camera/image_raw": image_pub}  # None once reported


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
scan_times = collections.deque(maxlen=400)  # wall times of published scans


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
            scan_times.append(last_scan[0])
            sensor_queue.popleft()


camera_cv = threading.Condition()
camera_job = [None]     # the pose and stamp of the next frame to render
images_skipped = 0


def camera_thread():
    global images
    # Renders and publishes frames off the physics loop, as a simulator's camera sensor
    # does: a 921,600-byte frame is milliseconds of numpy and DDS work.
    while True:
        with camera_cv:
            while camera_job[0] is None:
                camera_cv.wait(0.1)
            job, camera_job[0] = camera_job[0], None
        image_pub.publish(make_image(*job))
        images += 1


threading.Thread(target=sensor_thread, daemon=True).start()
threading.Thread(target=camera_thread, daemon=True).start()
stop = threading.Event()
signal.signal(signal.SIGINT, lambda *_: stop.set())
signal.signal(signal.SIGTERM, lambda *_: stop.set())
while not stop.is_set() and time.time() - wall0 < duration:
    # Pace: sim time runs SPEED times faster than the wall clock; late steps catch up.
    target = wall0 + sim / speed
    now = time.time()
    if target > now + 0.002:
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
    clearance = HALF - max(abs(x), abs(y)) - RADIUS
    min_clearance = min(min_clearance, clearance)
    if clearance < 0.0 and not in_contact:
        contacts += 1
        emit({"event": "contact", "sim": sim, "x": x, "y": y, "th": th, "v": v})
    in_contact = clearance < 0.0
    stamp = stamp_of(step)
    if clock_pub is not None and step % CLOCK_EVERY == 0:
        clock_pub.publish(Clock(clock=stamp))
    if step % ODOM_EVERY == 0:
        odom.header.stamp = stamp
        odom.pose.pose.position.x, odom.pose.pose.position.y = x, y
        odom.pose.pose.orientation.z = math.sin(th / 2.0)
        odom.pose.pose.orientation.w = math.cos(th / 2.0)
        odom.twist.twist.linear.x, odom.twist.twist.angular.z = v, w
        odom_pub.publish(odom)
        t_odom = time.time()
        if last_odom_wall is not None:
            max_odom_gap = max(max_odom_gap, t_odom - last_odom_wall)
        last_odom_wall = t_odom
    for topic, pub in ((n, p) for n, p in matched.items() if p is not None):
        if pub.get_subscription_count() > 0:
            emit({"event": "matched", "topic": topic, "t": time.time(), "sim": sim})
            matched[topic] = None
    if step % CAMERA_EVERY == 0:
        with camera_cv:
            if camera_job[0] is not None:
                images_skipped += 1  # the camera thread is still on the last frame
            camera_job[0] = (x, y, th, stamp)
            camera_cv.notify()
    if step % SCAN_EVERY == 0:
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
            m = make_scan(x, y, th, stamp)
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
        with lock:
            recent = list(scan_times)
        rate = ((len(recent) - 1) / (recent[-1] - recent[0])
                if len(recent) > 1 and recent[-1] > recent[0] else None)
        emit({"event": "state", "sim": sim, "wall": time.time() - wall0, "x": x, "y": y,
              "th": th, "v": v, "w": w, "travelled": travelled, "scans": scans,
              "images": images, "images_skipped": images_skipped, "scan_rate": rate,
              "max_odom_gap": max_odom_gap, "contacts": contacts,
              "min_clearance": min_clearance, "max_lag": max_lag})
emit({"event": "summary", "sim": sim, "wall": time.time() - wall0, "travelled": travelled,
      "scans": scans, "images": images, "images_skipped": images_skipped,
      "max_odom_gap": max_odom_gap, "cmds": cmd["count"], "contacts": contacts,
      "min_clearance": min_clearance, "max_lag": max_lag})
# rclpy's threads are cut short on purpose: nothing is left to flush.
os._exit(0)
