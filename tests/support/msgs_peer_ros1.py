"""A rospy node (Debian's ROS 1) subscribing to our nodes' radae/episode and radae/action with
the genpy classes the catkin build of radae_nav installs (message_generation over msg/): one
JSON line per message on stdout (tests/ros_tools/msgs.rs).

    /usr/bin/python3 msgs_peer_ros1.py SECONDS WANT

Exits when WANT episodes and WANT actions came, or after SECONDS (then 1)."""

import json
import math
import sys
import time

import rospy
import radae_nav.msg
from radae_nav.msg import EpisodeResult, NavAction


def num(x):
    """A JSON-safe float (NaN and inf as null)."""
    x = float(x)
    return x if math.isfinite(x) else None


def say(event, **kw):
    print(json.dumps(dict(event=event, t=time.time(), **kw)), flush=True)


def header(m):
    return dict(stamp=m.header.stamp.to_sec(), frame_id=m.header.frame_id)


def main():
    secs, want = float(sys.argv[1]), int(sys.argv[2])
    rospy.init_node('msgs_peer_ros1', disable_signals=True)
    seen = {'episode': 0, 'action': 0}

    def on_episode(m):
        seen['episode'] += 1
        say('episode', type=m._type, md5=m._md5sum, episode=m.episode, move=m.move,
            collided=bool(m.collided), weighted_bump=num(m.weighted_bump), l_nw=num(m.l_nw),
            l_w=num(m.l_w), train_ms=num(m.train_ms), predict_ms=num(m.predict_ms),
            **header(m))

    def on_action(m):
        seen['action'] += 1
        say('action', type=m._type, md5=m._md5sum, episode=m.episode, move=m.move,
            rule=m.rule, probabilities=[num(p) for p in m.probabilities], **header(m))

    rospy.Subscriber('/radae/episode', EpisodeResult, on_episode, queue_size=100)
    rospy.Subscriber('/radae/action', NavAction, on_action, queue_size=100)
    say('ready', module=radae_nav.msg.__file__)
    end = time.time() + secs
    while time.time() < end and min(seen.values()) < want and not rospy.is_shutdown():
        time.sleep(0.1)
    say('done', **seen)
    rospy.signal_shutdown('done')
    sys.exit(0 if min(seen.values()) >= want else 1)


if __name__ == '__main__':
    main()
