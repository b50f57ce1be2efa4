"""Independent ROS 2 publisher for tests/cli/bag_record.rs, on PyPI cyclonedds (not RustDDS).

Publishes /radae/action (radae_nav/NavAction, episode i, probabilities [i/100, 0.5, 1 - i/100])
and /camera/image_raw (sensor_msgs/Image 32x24 rgb8, byte k of message i = (i + k) % 256,
stamp sec = i) and /chatter (std_msgs/String `hello i`) with reliable QoS, `count` of each every `period` seconds, once a recorder
has matched both writers (or after `wait` seconds). argv: count period wait [scan].
With `scan` (tests/cli/bag_foxglove.rs) it also publishes /scan (sensor_msgs/LaserScan, stamp sec = i,
181 beams, range k of message i = 0.5 + 0.01 * ((i + k) % 100) except inf at 0 and nan at 1)."""
import signal
import os
import sys
import time

from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.topic import Topic
from cyclonedds.util import duration


sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "support"))
from ros2_types import Time, Header, NavAction, String, Image, LaserScan  # noqa: E402


count, period, wait = int(sys.argv[1]), float(sys.argv[2]), float(sys.argv[3])
with_scan = sys.argv[4:5] == ['scan']
dp = DomainParticipant(0)
reliable = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.History.KeepLast(50))
action_w = DataWriter(dp, Topic(dp, 'rt/radae/action', NavAction), qos=reliable)
image_w = DataWriter(dp, Topic(dp, 'rt/camera/image_raw', Image), qos=reliable)
# Not one of radae_nav's types: recorded as raw CDR, with std_msgs' one-line schema.
chatter_w = DataWriter(dp, Topic(dp, 'rt/chatter', String), qos=reliable)
writers = [action_w, image_w, chatter_w]
if with_scan:
    scan_w = DataWriter(dp, Topic(dp, 'rt/scan', LaserScan), qos=reliable)
    writers.append(scan_w)
end = time.time() + wait
while time.time() < end:
    if all(w.get_matched_subscriptions() for w in writers):
        break
    time.sleep(0.05)
else:
    print('bag_peer: no recorder matched', file=sys.stderr)
time.sleep(0.3)
W, H = 32, 24
signal.signal(signal.SIGINT, lambda *_: sys.exit(0))  # the test stops a long run this way
for i in range(count):
    hdr = Header(Time(i, 500), 'base_link')
    action_w.write(NavAction(hdr, i, i % 3, 1, [i / 100, 0.5, 1 - i / 100]))
    img = bytes((i + k) % 256 for k in range(W * H * 3))
    image_w.write(Image(Header(Time(i, 0), 'camera'), H, W, 'rgb8', 0, W * 3, img))
    chatter_w.write(String(f'hello {i}'))
    if with_scan:
        beams = 181
        ranges = [0.5 + 0.01 * ((i + k) % 100) for k in range(beams)]
        ranges[0], ranges[1] = float('inf'), float('nan')
        scan_w.write(LaserScan(Header(Time(i, 0), 'laser'), -1.0, 1.0, 2.0 / (beams - 1), 0.0, 0.025,
                               0.02, 30.0, ranges, [float(k) for k in range(beams)]))
    time.sleep(period)
time.sleep(1.0)
