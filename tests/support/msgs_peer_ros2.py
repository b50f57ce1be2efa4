"""An rclpy node (ROS 2 Jazzy's own rclpy over rmw_fastrtps_cpp) subscribing to our nodes'
radae/episode and radae/action with the classes the colcon build of radae_nav installs
(rosidl typesupport of msg/): one JSON line per message on stdout (tests/ros_tools/msgs.rs).

    python msgs_peer_ros2.py SECONDS WANT

ROS 2's default QoS (reliable, keep last 10). Exits when WANT episodes and WANT actions came,
or after SECONDS (then 1)."""

import json
import math
import sys
import time

import rclpy
import radae_nav.msg
from radae_nav.msg import EpisodeResult, NavAction


def num(x):
    """A JSON-safe float (NaN and inf as null)."""
    x = float(x)
    return x if math.isfinite(x) else None


def say(event, **kw):
    print(json.dumps(dict(event=event, t=time.time(), **kw)), flush=True)


def header(m):
    return dict(stamp=m.header.stamp.sec + m.header.stamp.nanosec * 1e-9,
                frame_id=m.header.frame_id)


def main():
    secs, want = float(sys.argv[1]), int(sys.argv[2])
    rclpy.init()
    node = rclpy.create_node('msgs_peer_ros2')
    seen = {'episode': 0, 'action': 0}

    def on_episode(m):
        seen['episode'] += 1
        say('episode', type=f'{type(m).__module__}.{type(m).__name__}', episode=m.episode,
            move=m.move, collided=m.collided, weighted_bump=num(m.weighted_bump),
            l_nw=num(m.l_nw), l_w=num(m.l_w), train_ms=num(m.train_ms),
            predict_ms=num(m.predict_ms), **header(m))

    def on_action(m):
        seen['action'] += 1
        say('action', type=f'{type(m).__module__}.{type(m).__name__}', episode=m.episode,
            move=m.move, rule=m.rule, probabilities=[num(p) for p in m.probabilities],
            **header(m))

    node.create_subscription(EpisodeResult, '/radae/episode', on_episode, 10)
    node.create_subscription(NavAction, '/radae/action', on_action, 10)
    say('ready', module=radae_nav.msg.__file__)
    end = time.time() + secs
    while time.time() < end and min(seen.values()) < want:
        rclpy.spin_once(node, timeout_sec=0.2)
    say('done', **seen)
    node.destroy_node()
    rclpy.shutdown()
    sys.exit(0 if min(seen.values()) >= want else 1)


if __name__ == '__main__':
    main()
