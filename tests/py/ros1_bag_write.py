"""Writes a ROS 1 bag with Debian's rosbag (the real ROS 1 writer) for tests/cli/bag_replay.rs:
`count` radae_nav/NavAction messages on /radae/action (episode i, move i % 3, probabilities
[i/100, 0.5, 1 - i/100], stamp sec i) and a std_msgs/String. argv: out.bag count compression
(none, bz2 or lz4). Needs the genpy classes of radae_nav on PYTHONPATH."""
import sys

import rosbag
import rospy
from radae_nav.msg import NavAction
from std_msgs.msg import String

out, count, compression = sys.argv[1], int(sys.argv[2]), sys.argv[3]
with rosbag.Bag(out, 'w', compression=compression, chunk_threshold=4096) as bag:
    for i in range(count):
        m = NavAction()
        m.header.seq = i
        m.header.stamp = rospy.Time(i, 500)
        m.header.frame_id = 'base_link'
        m.episode = i
        m.move = i % 3
        m.rule = 1
        m.probabilities = [i / 100, 0.5, 1 - i / 100]
        bag.write('/radae/action', m, rospy.Time(1000 + i, 0))
    bag.write('/chatter', String('hi'), rospy.Time(2000, 0))
