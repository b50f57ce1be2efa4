"""A genuine rclpy peer (ROS 2 Jazzy: rclpy over rcl and rmw_fastrtps_cpp) for the QoS and
image-delivery tests (tests/ros2/qos_rclpy.rs). Prints one JSON object per line.

  count SECONDS TOPIC=PKG/msg/TYPE ...
      Subscribes to every topic twice, with ROS 2's default QoS (reliable, volatile, keep
      last 10) and with SensorDataQoS (best effort, keep last 5); /tf_static and other
      latched topics also with tf2's static QoS (reliable, transient local, keep last 1).
      Prints {"event": "counts", "counts": {"default /scan": n, ...}} every second.
  images SECONDS TOPIC RELIABLE|BEST_EFFORT
      One subscription on a sensor_msgs/Image topic; prints {"event": "frame", "stamp": s,
      "index": i, "bytes": n} per frame (index: the bits drawn by `draw_index`, -1 if none).
  publish SECONDS TOPIC WIDTH HEIGHT RATE
      An rclpy publisher with the default QoS (reliable, keep last 10), as a camera driver or
      a simulator bridge has: WIDTH x HEIGHT rgb8 frames at RATE Hz, frame k stamped k / RATE
      with k drawn in; prints {"event": "published", "n": k} at the end.
"""
import importlib
import json
import sys
import time

import rclpy
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_sensor_data,
)

BITS = 12
BIT_W = 48
BIT_H = 40


def say(**kv):
    print(json.dumps(kv), flush=True)


def msg_class(type_name):
    pkg, _, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


def stamp(msg):
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def draw_index(data, width, k):
    """Bit b of k as a white (1) or black (0) block at the top left; the rest stays grey."""
    for b in range(BITS):
        v = 255 if (k >> b) & 1 else 0
        row = bytes([v]) * (BIT_W * 3)
        for y in range(BIT_H):
            o = (y * width + b * BIT_W) * 3
            data[o : o + BIT_W * 3] = row


def read_index(data, width):
    """The index `draw_index` wrote (any channel order, robust to a lossy codec); -1 when the
    blocks are not black or white."""
    k = 0
    for b in range(BITS):
        o = ((BIT_H // 2) * width + b * BIT_W + BIT_W // 2) * 3
        v = data[o]
        if 60 < v < 195:
            return -1
        if v >= 128:
            k |= 1 << b
    return k


def spin_for(node, seconds, every=None):
    end = time.monotonic() + seconds
    next_report = time.monotonic() + 1.0
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
        if every and time.monotonic() >= next_report:
            next_report += 1.0
            every()


def count(node, seconds, specs):
    counts = {}
    subs = []
    default = QoSProfile(depth=10)
    latched = QoSProfile(
        depth=1,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL,
        history=HistoryPolicy.KEEP_LAST,
    )
    for spec in specs:
        topic, _, type_name = spec.partition("=")
        cls = msg_class(type_name)
        profiles = [("default", default), ("sensor", qos_profile_sensor_data)]
        if topic in ("/tf_static", "/radae/status"):
            profiles.append(("latched", latched))
        for label, qos in profiles:
            key = f"{label} {topic}"
            counts[key] = 0

            def cb(_msg, key=key):
                counts[key] += 1

            subs.append(node.create_subscription(cls, topic, cb, qos))
    say(event="ready")
    spin_for(node, seconds, lambda: say(event="counts", counts=counts))
    say(event="counts", counts=counts, final=True)


def images(node, seconds, topic, reliability):
    from sensor_msgs.msg import Image

    if reliability == "RELIABLE":
        qos = QoSProfile(depth=10)
    else:
        qos = qos_profile_sensor_data

    def cb(msg):
        say(
            event="frame",
            stamp=stamp(msg),
            index=read_index(msg.data, msg.width),
            bytes=len(msg.data),
        )

    node.create_subscription(Image, topic, cb, qos)
    say(event="ready")
    spin_for(node, seconds)
    say(event="done")


def publish(node, seconds, topic, width, height, rate):
    from sensor_msgs.msg import Image

    pub = node.create_publisher(Image, topic, QoSProfile(depth=10))
    msg = Image()
    msg.header.frame_id = "camera"
    msg.width, msg.height, msg.encoding, msg.step = width, height, "rgb8", width * 3
    frame = bytearray([128]) * (width * height * 3)
    say(event="ready")
    k = 0
    t0 = time.monotonic()
    while time.monotonic() - t0 < seconds:
        due = t0 + k / rate
        now = time.monotonic()
        if due > now:
            time.sleep(due - now)
        draw_index(frame, width, k)
        msg.data = frame
        msg.header.stamp.sec = int(k // rate)
        msg.header.stamp.nanosec = int(round((k / rate - int(k // rate)) * 1e9))
        pub.publish(msg)
        k += 1
    say(event="published", n=k)


def main():
    mode, seconds = sys.argv[1], float(sys.argv[2])
    rclpy.init()
    node = rclpy.create_node(f"rclpy_qos_{mode}")
    try:
        if mode == "count":
            count(node, seconds, sys.argv[3:])
        elif mode == "images":
            images(node, seconds, sys.argv[3], sys.argv[4])
        elif mode == "publish":
            w, h, rate = int(sys.argv[4]), int(sys.argv[5]), float(sys.argv[6])
            publish(node, seconds, sys.argv[3], w, h, rate)
        else:
            raise SystemExit(f"unknown mode {mode}")
    finally:
        node.destroy_node()
        rclpy.shutdown()


if __name__ == "__main__":
    main()
