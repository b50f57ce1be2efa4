"""Independent ROS 2 peer for tests/ros2/nodes.rs, on PyPI cyclonedds (not RustDDS).

It is the camera radae_node sees: it subscribes to sim_node's frames on /sim/image_raw and
republishes them on /camera/image_raw, which radae_node consumes. It also subscribes to
/radae/action (radae_nav/NavAction) and /radae/status (radae_nav/NetworkStatus). It runs
until argv[2] exists (the test's stop file) or argv[1] seconds pass, then prints what it saw
as JSON."""
import json
import os
import sys
import time

from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration


sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from ros2_types import Time, Header, NavAction, NetworkStatus, Image  # noqa: E402


timeout, stop_file = float(sys.argv[1]), sys.argv[2]
dp = DomainParticipant(0)
best_effort = Qos(Policy.Reliability.BestEffort, Policy.History.KeepLast(5))
reliable = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.History.KeepLast(100))
frames_r = DataReader(dp, Topic(dp, 'rt/sim/image_raw', Image), qos=best_effort)
frames_w = DataWriter(dp, Topic(dp, 'rt/camera/image_raw', Image), qos=best_effort)
action_r = DataReader(dp, Topic(dp, 'rt/radae/action', NavAction), qos=reliable)
status_r = DataReader(dp, Topic(dp, 'rt/radae/status', NetworkStatus), qos=reliable)

seen = {'relayed': 0, 'actions': [], 'statuses': []}
end = time.time() + timeout
while time.time() < end and not os.path.exists(stop_file):
    for f in frames_r.take(N=20):
        frames_w.write(f)
        seen['relayed'] += 1
    for a in action_r.take(N=50):
        seen['actions'].append({'episode': a.episode, 'move': a.move, 'rule': a.rule,
                                'probabilities': [None if p != p else p for p in a.probabilities]})
    for s in status_r.take(N=50):
        seen['statuses'].append({'episode': s.episode, 'model': s.model,
                                 'layer_sizes': list(s.layer_sizes), 'l_gen': s.l_gen,
                                 'last_adaptation': s.last_adaptation})
    time.sleep(0.002)
print(json.dumps(seen))
