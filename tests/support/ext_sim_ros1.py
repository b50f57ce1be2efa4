"""An external simulator as a user would write one, on Debian's rospy (run it with
/usr/bin/python3), for tests/ros1/ext_sim.rs; the stepping, the stalled laser and the latency
queue are ext_sim_core.py's.

A differential-drive robot in an open world. It publishes /clock (rosgraph_msgs/Clock,
100 Hz of sim time), /odom (nav_msgs/Odometry, 50 Hz) and /scan (sensor_msgs/LaserScan,
40 Hz, 1081 beams over 270 degrees, no returns), and follows /cmd_vel (geometry_msgs/Twist).

Prints one JSON object per line on stdout:
  {"event": "ready"}                               publishers and subscriber up
  {"event": "matched", "topic": "/scan", "t": ...} a first subscriber on /scan (t: the wall
                                                   clock, time.time())
  {"event": "cmd", ...}                            the first /cmd_vel received
  {"event": "moving", ...}                         forward speed reached 0.25 m/s
  {"event": "stall", ...}                          the first scan left out
  {"event": "stall_stopped", ...}                  the first zero /cmd_vel after it
  {"event": "resume", ...}                         scans again; what the stall did
  {"event": "state", ...}                          every 0.5 s of wall time
  {"event": "summary", ...}                        at the end
argv: ext_sim_core.py's (CLOCK "wall" for tests/ros_tools/clock_mismatch.rs)."""

import copy
import math
import os
import sys
import time

import rospy
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import LaserScan

import ext_sim_core as core


def to_time(ns):
    return rospy.Time(*divmod(ns, 1000000000))


class Ros1(core.Hooks):
    def __init__(self):
        self.clock_pub = rospy.Publisher("/clock", Clock, queue_size=10)
        self.odom_pub = rospy.Publisher("/odom", Odometry, queue_size=10)
        self.scan_pub = rospy.Publisher("/scan", LaserScan, queue_size=10)
        self.scan_matched = False
        scan = LaserScan()
        scan.header.frame_id = "laser"
        scan.angle_min = -0.75 * math.pi
        scan.angle_max = 0.75 * math.pi
        scan.angle_increment = (scan.angle_max - scan.angle_min) / (core.BEAMS - 1)
        scan.time_increment = 0.0
        scan.scan_time = core.SCAN_EVERY * core.DT
        scan.range_min = 0.1
        scan.range_max = 30.0
        scan.ranges = [float("inf")] * core.BEAMS
        self.scan = scan
        self.odom = Odometry()
        self.odom.header.frame_id = "odom"
        self.odom.child_frame_id = "base_link"

    def publish_clock(self, ns):
        self.clock_pub.publish(Clock(clock=to_time(ns)))

    def publish_odom(self, ns, sim):
        core.fill_odom(self.odom, to_time(ns), sim)
        self.odom_pub.publish(self.odom)

    def every_step(self, ns, sim):
        if not self.scan_matched and self.scan_pub.get_num_connections() > 0:
            self.scan_matched = True
            core.emit({"event": "matched", "topic": "/scan", "t": time.time(), "sim": sim.sim})

    def make_scan(self, ns, sim):
        m = copy.copy(self.scan)
        m.header = copy.copy(self.scan.header)
        m.header.stamp = to_time(ns)
        return m

    def publish_scan(self, msg):
        self.scan_pub.publish(msg)


rospy.init_node("ext_sim", disable_signals=True)
ext = core.ExtSim(core.Args(sys.argv), Ros1())
rospy.Subscriber("/cmd_vel", Twist, lambda m: ext.on_cmd(m.linear.x, m.angular.z),
                 queue_size=10)
core.emit({"event": "ready"})
ext.run()
# rospy's own shutdown hooks print tracebacks when cut short; nothing is left to flush.
os._exit(0)
