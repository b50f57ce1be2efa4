"""An external ROS 2 simulator as a user would write one, on the genuine rclpy of ROS 2 Jazzy
(run it with the venv's python: support::ros2_command), for tests/ros2/ext_sim.rs and
tests/ros_tools/clock_mismatch.rs. The ROS 2 twin of ext_sim_ros1.py; the stepping, the
stalled laser and the latency queue are ext_sim_core.py's.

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
argv: ext_sim_core.py's, then CAMERA_HZ (default 10)."""

import array
import math
import os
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

import ext_sim_core as core
from ext_sim_core import BEAMS, DT, SCAN_EVERY, emit

ARGS = core.Args(sys.argv)
CAMERA_HZ = float(ARGS.extra[0]) if ARGS.extra else 10.0
CAMERA_EVERY = max(1, round(1.0 / (CAMERA_HZ * DT)))
HALF = 3.0          # the room: walls at x, y = +-HALF, m
RADIUS = 0.25       # the robot's disc, m (safety_node's default robot_radius)
LASER_X = 0.2       # the laser ahead of the centre, m (safety_node's default laser_pose)
W, H = 640, 480     # the camera
FOV = math.radians(60.0)


def to_time(ns):
    sec, nsec = divmod(ns, 1000000000)
    return Time(sec=sec, nanosec=nsec)


def on_diag(m):
    for s in m.status:
        emit({"event": "diag", "wall": time.time() - ext.wall0, "t": time.time(),
              "name": s.name,
              "level": int.from_bytes(s.level, "little") if isinstance(s.level, bytes)
              else int(s.level),
              "message": s.message, "values": {kv.key: kv.value for kv in s.values}})


def ray_box(px, py, angles):
    """Distance from (px, py) along each world angle to the room's walls."""
    c, s = np.cos(angles), np.sin(angles)
    with np.errstate(divide="ignore", invalid="ignore"):
        tx = np.where(c > 1e-12, (HALF - px) / c, np.where(c < -1e-12, (-HALF - px) / c, np.inf))
        ty = np.where(s > 1e-12, (HALF - py) / s, np.where(s < -1e-12, (-HALF - py) / s, np.inf))
    hit_x = tx < ty
    return np.minimum(tx, ty), hit_x, c, s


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



class Ros2(core.Hooks):
    def __init__(self, node):
        bridge = QoSProfile(reliability=ReliabilityPolicy.RELIABLE,
                            history=HistoryPolicy.KEEP_LAST, depth=10,
                            durability=DurabilityPolicy.VOLATILE)
        self.clock_pub = (node.create_publisher(Clock, "/clock", bridge)
                          if ARGS.clock == "sim" else None)
        self.odom_pub = node.create_publisher(Odometry, "/odom", bridge)
        self.scan_pub = node.create_publisher(LaserScan, "/scan", bridge)
        self.image_pub = node.create_publisher(Image, "/camera/image_raw", bridge)
        self.odom = Odometry()
        self.odom.header.frame_id = "odom"
        self.odom.child_frame_id = "base_link"
        self.matched = {"/scan": self.scan_pub, "/camera/image_raw": self.image_pub}
        self.contacts = 0
        self.in_contact = False
        self.min_clearance = math.inf
        self.images = self.images_skipped = 0
        self.camera_cv = threading.Condition()
        self.camera_job = None      # the pose and stamp of the next frame to render
        threading.Thread(target=self.camera_thread, daemon=True).start()

    def camera_thread(self):
        # Renders and publishes frames off the physics loop, as a simulator's camera sensor
        # does: a 921,600-byte frame is milliseconds of numpy and DDS work.
        while True:
            with self.camera_cv:
                while self.camera_job is None:
                    self.camera_cv.wait(0.1)
                job, self.camera_job = self.camera_job, None
            self.image_pub.publish(make_image(*job))
            self.images += 1

    def publish_clock(self, ns):
        if self.clock_pub is not None:
            self.clock_pub.publish(Clock(clock=to_time(ns)))

    def publish_odom(self, ns, sim):
        core.fill_odom(self.odom, to_time(ns), sim)
        self.odom_pub.publish(self.odom)

    def after_move(self, sim):
        clearance = HALF - max(abs(sim.x), abs(sim.y)) - RADIUS
        self.min_clearance = min(self.min_clearance, clearance)
        if clearance < 0.0 and not self.in_contact:
            self.contacts += 1
            emit({"event": "contact", "sim": sim.sim, "x": sim.x, "y": sim.y, "th": sim.th,
                  "v": sim.v})
        self.in_contact = clearance < 0.0

    def every_step(self, ns, sim):
        for topic, pub in [(n, p) for n, p in self.matched.items() if p is not None]:
            if pub.get_subscription_count() > 0:
                emit({"event": "matched", "topic": topic, "t": time.time(), "sim": sim.sim})
                self.matched[topic] = None
        if sim.step % CAMERA_EVERY == 0:
            with self.camera_cv:
                if self.camera_job is not None:
                    self.images_skipped += 1  # the camera thread is still on the last frame
                self.camera_job = (sim.x, sim.y, sim.th, to_time(ns))
                self.camera_cv.notify()

    def make_scan(self, ns, sim):
        return make_scan(sim.x, sim.y, sim.th, to_time(ns))

    def publish_scan(self, msg):
        self.scan_pub.publish(msg)

    def extra(self):
        return {"images": self.images, "images_skipped": self.images_skipped,
                "contacts": self.contacts, "min_clearance": self.min_clearance}


def graph_thread(node):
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


rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
node = rclpy.create_node("ext_sim")
ext = core.ExtSim(ARGS, Ros2(node))
bridge = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST,
                    depth=10, durability=DurabilityPolicy.VOLATILE)
node.create_subscription(Twist, "/cmd_vel", lambda m: ext.on_cmd(m.linear.x, m.angular.z),
                         bridge)
node.create_subscription(DiagnosticArray, "/diagnostics", on_diag,
                         QoSProfile(reliability=ReliabilityPolicy.RELIABLE,
                                    history=HistoryPolicy.KEEP_LAST, depth=100))
executor = SingleThreadedExecutor()
executor.add_node(node)
threading.Thread(target=executor.spin, daemon=True).start()
threading.Thread(target=graph_thread, args=(node,), daemon=True).start()
emit({"event": "ready"})
ext.run()
# rclpy's threads are cut short on purpose: nothing is left to flush.
os._exit(0)
