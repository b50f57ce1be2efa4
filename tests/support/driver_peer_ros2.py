"""Independent ROS 2 peer for the driver nodes' tests (tests/ros2/hokuyo_node.rs,
tests/ros2/camera_node.rs), on PyPI cyclonedds (not RustDDS). Run it inside the test's
network namespace only.

argv: MODE (scan | camera), OUT (a directory), timeout seconds.
  scan:   subscribes to /scan (sensor_msgs/LaserScan) and /diagnostics
  camera: subscribes to /camera/image_raw (sensor_msgs/Image, data saved to OUT/NNNN.raw),
          /camera/camera_info (sensor_msgs/CameraInfo) and /diagnostics
Prints one JSON object per line on stdout: {"event": "ready"}, then {"event": "matched"}
once every sensor topic's reader has matched a writer, then one line per message
("scan", "image", "info", "diag" per status)."""
import json
import os
import sys
import time

from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.internal import InvalidSample
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration


sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from ros2_types import Time, Header, LaserScan, Image, RegionOfInterest, CameraInfo, KeyValue, DiagnosticStatus, DiagnosticArray  # noqa: E402


mode, out_dir, timeout = sys.argv[1], sys.argv[2], float(sys.argv[3])
dp = DomainParticipant(0)
# The nodes publish sensor data best effort (as ROS 2's sensor-data profile), diagnostics
# reliable; a best-effort reader matches both.
sensor = Qos(Policy.Reliability.BestEffort, Policy.History.KeepLast(50))
reliable = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.History.KeepLast(50))
diag_r = DataReader(dp, Topic(dp, 'rt/diagnostics', DiagnosticArray), qos=reliable)
if mode == 'scan':
    readers = {'scan': DataReader(dp, Topic(dp, 'rt/scan', LaserScan), qos=sensor)}
elif mode == 'camera':
    readers = {
        'image': DataReader(dp, Topic(dp, 'rt/camera/image_raw', Image), qos=sensor),
        'info': DataReader(dp, Topic(dp, 'rt/camera/camera_info', CameraInfo), qos=sensor),
    }
else:
    sys.exit('mode must be scan or camera')


def emit(obj):
    sys.stdout.write(json.dumps(obj) + '\n')
    sys.stdout.flush()


def header(h):
    return {'sec': h.stamp.sec, 'nanosec': h.stamp.nanosec, 'frame_id': h.frame_id}


def nan_safe(xs):
    return [None if x != x else (str(x) if x in (float('inf'), float('-inf')) else x)
            for x in xs]


def take(name, n):
    """Samples of reader `name`; invalid ones (a writer gone: dispose, unregister) skipped."""
    r = diag_r if name == 'diag' else readers.get(name)
    if r is None:
        return []
    return [m for m in r.take(N=n) if not isinstance(m, InvalidSample)]


try:
    emit({'event': 'ready'})
    matched = False
    images = 0
    end = time.time() + timeout
    while time.time() < end:
        if not matched and all(r.get_subscription_matched_status().current_count > 0
                               for r in readers.values()):
            matched = True
            emit({'event': 'matched'})
        busy = False
        for m in take('scan', 50):
            busy = True
            emit({'event': 'scan', 'header': header(m.header), 'received': time.time(),
                  'angle_min': m.angle_min, 'angle_max': m.angle_max,
                  'angle_increment': m.angle_increment, 'time_increment': m.time_increment,
                  'scan_time': m.scan_time, 'range_min': m.range_min, 'range_max': m.range_max,
                  'ranges': nan_safe(m.ranges), 'intensities': nan_safe(m.intensities)})
        for m in take('image', 10):
            busy = True
            path = os.path.join(out_dir, '%04d.raw' % images)
            images += 1
            with open(path + '.tmp', 'wb') as f:
                f.write(bytes(m.data))
            os.rename(path + '.tmp', path)
            emit({'event': 'image', 'header': header(m.header), 'received': time.time(),
                  'width': m.width, 'height': m.height, 'encoding': m.encoding,
                  'is_bigendian': m.is_bigendian, 'step': m.step, 'len': len(m.data),
                  'file': path})
        for m in take('info', 10):
            busy = True
            emit({'event': 'info', 'header': header(m.header), 'width': m.width,
                  'height': m.height, 'distortion_model': m.distortion_model, 'd': list(m.d),
                  'k': list(m.k), 'r': list(m.r), 'p': list(m.p)})
        for a in take('diag', 20):
            busy = True
            for s in a.status:
                emit({'event': 'diag', 'name': s.name, 'level': s.level, 'message': s.message,
                      'hardware_id': s.hardware_id,
                      'values': {kv.key: kv.value for kv in s.values}})
        if not busy:
            time.sleep(0.005)
except KeyboardInterrupt:
    pass  # the test's SIGINT: the end of the run
