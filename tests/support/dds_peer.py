"""Independent ROS 2 peer for tests/ros2/pubsub.rs, on PyPI cyclonedds (not RustDDS).

Publishes /clock (rosgraph_msgs/Clock) and /camera/image_raw (a 640x480 rgb8
sensor_msgs/Image) every 100 ms; subscribes to /robot/radae/action (radae_nav/NavAction) and
/rosout (rcl_interfaces/Log). The node under test switches its action's episode to 42 once it
has received an image and the clock; the peer then prints what it saw as JSON and exits.
argv: timeout seconds."""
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
from ros2_types import Time, Header, NavAction, Image, Clock, Log  # noqa: E402


timeout = float(sys.argv[1])
dp = DomainParticipant(0)
reliable = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.History.KeepLast(10))
image_w = DataWriter(dp, Topic(dp, 'rt/camera/image_raw', Image), qos=reliable)
clock_w = DataWriter(dp, Topic(dp, 'rt/clock', Clock))
action_r = DataReader(dp, Topic(dp, 'rt/robot/radae/action', NavAction))
rosout_r = DataReader(dp, Topic(dp, 'rt/rosout', Log))

W, H = 640, 480
data = bytes((i * 31) % 251 for i in range(W * H * 3))
image = Image(Header(Time(1234, 0), 'camera'), H, W, 'rgb8', 0, W * 3, data)
seen = {'actions': [], 'logs': []}
end = time.time() + timeout
while time.time() < end:
    clock_w.write(Clock(Time(1234, 500)))
    image_w.write(image)
    for a in action_r.take(N=20):
        seen['actions'].append({'episode': a.episode, 'move': a.move, 'rule': a.rule,
                                'probabilities': list(a.probabilities),
                                'frame_id': a.header.frame_id})
    for log in rosout_r.take(N=50):
        seen['logs'].append({'name': log.name, 'msg': log.msg, 'level': log.level})
    done = any(a['episode'] == 42 for a in seen['actions'])
    if done and any('ros2 smoke' in log['msg'] for log in seen['logs']):
        break
    time.sleep(0.1)
seen['actions'] = seen['actions'][-3:]
seen['logs'] = [log for log in seen['logs'] if 'ros2 smoke' in log['msg']][-3:]
print(json.dumps(seen))
