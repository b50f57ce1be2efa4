"""A rospy listener of /diagnostics (diagnostic_msgs/DiagnosticArray), on Debian's Python
(/usr/bin/python3), for tests/ros_tools/clock_mismatch.rs: prints one JSON object per status received,
{"event": "diag", "wall": s since start, "t": time.time(), "name", "level", "message",
"values": {key: value}}, after {"event": "ready"}. Ends on SIGINT."""
import json
import os
import signal
import sys
import time

import rospy
from diagnostic_msgs.msg import DiagnosticArray

wall0 = time.time()


def emit(obj):
    sys.stdout.write(json.dumps(obj) + "\n")
    sys.stdout.flush()


def on_diag(m):
    for s in m.status:
        level = s.level if isinstance(s.level, int) else ord(s.level)
        emit({"event": "diag", "wall": time.time() - wall0, "t": time.time(), "name": s.name,
              "level": level, "message": s.message,
              "values": {kv.key: kv.value for kv in s.values}})


rospy.init_node("diag_listener", anonymous=True, disable_signals=True)
rospy.Subscriber("/diagnostics", DiagnosticArray, on_diag, queue_size=100)
emit({"event": "ready"})
signal.signal(signal.SIGINT, lambda *_: os._exit(0))
while True:
    time.sleep(0.2)
