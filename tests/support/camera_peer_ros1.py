"""Independent ROS 1 peer for tests/ros1/camera_node.rs, on Debian's rospy (run it with
/usr/bin/python3).

Subscribes to /camera/image_raw (sensor_msgs/Image), /camera/camera_info
(sensor_msgs/CameraInfo) and /diagnostics (diagnostic_msgs/DiagnosticArray) and prints one
JSON object per line on stdout:
  {"event": "ready"}                   subscribed
  {"event": "connected"}               a publisher is connected on both camera topics
  {"event": "image", ...}              header, size, encoding; the data saved to OUT/NNNN.raw
  {"event": "info", ...}               the whole camera_info
  {"event": "diag", ...}               each status of the array
argv: OUT (a directory), timeout seconds. Ends on SIGINT or after the timeout."""
import json
import os
import sys
import threading
import time

import rospy
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import CameraInfo, Image

out_dir, timeout = sys.argv[1], float(sys.argv[2])
lock = threading.Lock()
count = [0]


def emit(obj):
    with lock:
        sys.stdout.write(json.dumps(obj) + "\n")
        sys.stdout.flush()


def stamp(h):
    return {"secs": h.stamp.secs, "nsecs": h.stamp.nsecs, "frame_id": h.frame_id, "seq": h.seq}


def on_image(m):
    with lock:
        n = count[0]
        count[0] += 1
    path = os.path.join(out_dir, "%04d.raw" % n)
    tmp = path + ".tmp"
    with open(tmp, "wb") as f:
        f.write(m.data)
    os.rename(tmp, path)
    emit({"event": "image", "n": n, "header": stamp(m.header), "width": m.width,
          "height": m.height, "encoding": m.encoding, "is_bigendian": m.is_bigendian,
          "step": m.step, "len": len(m.data), "file": path, "received": time.time()})


def on_info(m):
    emit({"event": "info", "header": stamp(m.header), "width": m.width, "height": m.height,
          "distortion_model": m.distortion_model, "D": list(m.D), "K": list(m.K),
          "R": list(m.R), "P": list(m.P)})


def on_diag(m):
    for s in m.status:
        emit({"event": "diag", "name": s.name, "level": ord(s.level) if isinstance(s.level, bytes)
              else int(s.level), "message": s.message, "hardware_id": s.hardware_id,
              "values": {kv.key: kv.value for kv in s.values}})


rospy.init_node("camera_peer", anonymous=True, disable_signals=False)
images = rospy.Subscriber("/camera/image_raw", Image, on_image, queue_size=None,
                          buff_size=1 << 24, tcp_nodelay=True)
infos = rospy.Subscriber("/camera/camera_info", CameraInfo, on_info, queue_size=None)
diags = rospy.Subscriber("/diagnostics", DiagnosticArray, on_diag, queue_size=None)
emit({"event": "ready"})
end = time.time() + timeout
connected = False
while not rospy.is_shutdown() and time.time() < end:
    if not connected and images.get_num_connections() > 0 and infos.get_num_connections() > 0:
        connected = True
        emit({"event": "connected"})
    time.sleep(0.02)
