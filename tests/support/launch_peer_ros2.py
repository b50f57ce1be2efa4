"""Independent ROS 2 peer for tests/ros_tools/ros2_launch.rs, on PyPI cyclonedds (not RustDDS): it
watches what the nodes started by `ros2 launch` publish and, with `base`, is the robot's base
driver robot.launch.xml leaves out (cmd_vel in, odom out at 50 Hz, integrated). Run it inside
the test's network namespace only.

argv: TIMEOUT [base]
Prints one JSON line per message received: {"event": "action", "t", "episode", "move",
"rule", "p"} (NaN as "nan"), {"event": "image", "t", "width", "height", "encoding", "frame_id", "stamp"},
{"event": "scan", "t", "beams", "frame_id", "stamp"}, {"event": "clock", "t", "stamp"}
(t: wall seconds; stamp: header seconds); first {"event": "ready"}."""
import json
import math
import os
import signal
import sys
import time

from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.internal import InvalidSample
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration


sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from ros2_types import (Time, Header, NavAction, Image, LaserScan, Clock, Twist, Vector3,  # noqa: E402
                        Point, Quaternion, Pose, PoseWithCovariance, TwistWithCovariance, Odometry)


timeout = float(sys.argv[1])
base = sys.argv[2:3] == ['base']
dp = DomainParticipant(0)
# Best effort matches reliable and best-effort writers alike.
qos = Qos(Policy.Reliability.BestEffort, Policy.History.KeepLast(50))
readers = {
    'action': DataReader(dp, Topic(dp, 'rt/radae/action', NavAction), qos=qos),
    'image': DataReader(dp, Topic(dp, 'rt/camera/image_raw', Image), qos=qos),
    'scan': DataReader(dp, Topic(dp, 'rt/scan', LaserScan), qos=qos),
    'clock': DataReader(dp, Topic(dp, 'rt/clock', Clock), qos=qos),
}
if base:
    cmd_r = DataReader(dp, Topic(dp, 'rt/cmd_vel', Twist), qos=qos)
    odom_w = DataWriter(dp, Topic(dp, 'rt/odom', Odometry),
                        qos=Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.History.KeepLast(10)))


def take(reader, n):
    """Samples, without the invalid ones a writer's dispose or unregister leaves (a node's exit)."""
    return [m for m in reader.take(N=n) if not isinstance(m, InvalidSample)]


def finite(x):
    return x if math.isfinite(x) else str(x)


def stamp(h):
    return h.stamp.sec + h.stamp.nanosec * 1e-9


def emit(**kw):
    sys.stdout.write(json.dumps(kw) + '\n')


signal.signal(signal.SIGINT, lambda *_: sys.exit(0))  # the test's cleanup stops it so
emit(event='ready')
sys.stdout.flush()
end = time.time() + timeout
x = y = th = v = w = 0.0
last = time.time()
next_odom = last
while time.time() < end:
    now = time.time()
    for m in take(readers['action'], 50):
        emit(event='action', t=now, episode=m.episode, move=m.move, rule=m.rule,
             p=[finite(float(p)) for p in m.probabilities])
    for m in take(readers['image'], 50):
        emit(event='image', t=now, width=m.width, height=m.height, encoding=m.encoding,
             frame_id=m.header.frame_id, stamp=stamp(m.header))
    for m in take(readers['scan'], 50):
        emit(event='scan', t=now, beams=len(m.ranges), frame_id=m.header.frame_id,
             stamp=stamp(m.header))
    for m in take(readers['clock'], 200):
        emit(event='clock', t=now, stamp=m.clock.sec + m.clock.nanosec * 1e-9)
    if base:
        for c in take(cmd_r, 50):
            v, w = c.linear.x, c.angular.z
        if now >= next_odom:
            dt, last = now - last, now
            x += v * math.cos(th) * dt
            y += v * math.sin(th) * dt
            th += w * dt
            sec = int(now)
            hdr = Header(Time(sec, int((now - sec) * 1e9)), 'odom')
            pose = Pose(Point(x, y, 0.0), Quaternion(0.0, 0.0, math.sin(th / 2), math.cos(th / 2)))
            odom_w.write(Odometry(hdr, 'base_link', PoseWithCovariance(pose, [0.0] * 36),
                                  TwistWithCovariance(Twist(Vector3(v, 0.0, 0.0), Vector3(0.0, 0.0, w)),
                                                      [0.0] * 36)))
            next_odom = now + 0.02
    sys.stdout.flush()
    time.sleep(0.005)
