"""What an external simulator does apart from ROS, shared by ext_sim_ros1.py (rospy) and
ext_sim_ros2.py (rclpy), which give it their publishers and messages (`Hooks`).

A differential-drive robot stepped in simulated time (5 ms steps) and paced against the wall
clock at SPEED times real time, driven by the last /cmd_vel received, for ever, as a base
without a command timeout would. Scans are made at 40 Hz of sim time, stamped with their
step, and published LATENCY later by a sensor thread, as Gazebo's sensor threads do: a laser
rendered after its world step reaches the nodes behind that step's /clock. While the file
STALL exists no scan is made (the clock and odometry go on): a stalled laser. The first zero
/cmd_vel after the last scan before the stall was published is reported with its wall and
sim delay and the distance driven since that scan.

argv: SPEED, STALL (a path), DURATION (wall seconds), LATENCY ("MIN-MAX" in ms of wall time,
uniform, fixed seed; default 0-0), CLOCK ("sim", default; "wall": no /clock, every stamp from
the wall clock), then what the script itself takes. Ends on SIGINT, SIGTERM or after
DURATION. Events are JSON lines on stdout (each script's docstring lists them)."""
import collections
import json
import math
import os
import random
import signal
import sys
import threading
import time

DT = 0.005          # physics step, s of sim time
DT_NS = 5000000     # the same in ns: stamps from integers, never rounded back a second
CLOCK_EVERY = 2     # 100 Hz
ODOM_EVERY = 4      # 50 Hz
SCAN_EVERY = 5      # 40 Hz
BEAMS = 1081

_out_lock = threading.Lock()


def emit(obj):
    with _out_lock:
        sys.stdout.write(json.dumps(obj) + "\n")
        sys.stdout.flush()


def fill_odom(odom, stamp, sim):
    """Fills a nav_msgs/Odometry (rospy's or rclpy's: the same fields) from `sim`'s pose."""
    odom.header.stamp = stamp
    odom.pose.pose.position.x, odom.pose.pose.position.y = sim.x, sim.y
    odom.pose.pose.orientation.z = math.sin(sim.th / 2.0)
    odom.pose.pose.orientation.w = math.cos(sim.th / 2.0)
    odom.twist.twist.linear.x, odom.twist.twist.angular.z = sim.v, sim.w


class Args:
    """The command line both simulators share; `extra` is the rest."""

    def __init__(self, argv):
        self.speed, self.stall_file, self.duration = float(argv[1]), argv[2], float(argv[3])
        latency = argv[4] if len(argv) > 4 else "0-0"
        self.lat_min, self.lat_max = (float(v) / 1000.0 for v in latency.split("-"))
        self.clock = argv[5] if len(argv) > 5 else "sim"
        self.extra = argv[6:]


class Hooks:
    """What a simulator supplies; `sim` is the running `ExtSim` (its pose, its counters)."""

    def publish_clock(self, ns):
        """/clock at `ns` of sim time (only with CLOCK "sim")."""

    def publish_odom(self, ns, sim):
        """/odom stamped `ns`."""

    def make_scan(self, ns, sim):
        """The scan of this step, stamped `ns`: a message for `publish_scan`."""
        raise NotImplementedError

    def publish_scan(self, msg):
        """Publishes a scan (on the sensor thread, when its latency has passed)."""
        raise NotImplementedError

    def after_move(self, sim):
        """Called after each physics step (e.g. a contact check)."""

    def every_step(self, ns, sim):
        """Called on each step after odometry (e.g. first subscribers, a camera frame)."""

    def extra(self):
        """Fields added to the state and summary events."""
        return {}


class ExtSim:
    def __init__(self, args, hooks):
        self.args, self.hooks = args, hooks
        self.lock = threading.Lock()
        self.cmd = {"v": 0.0, "w": 0.0, "count": 0, "wall": None}
        self.x = self.y = self.th = 0.0
        self.v = self.w = 0.0
        self.travelled = 0.0
        self.step = 0
        self.sim = 0.0
        self.scans = 0
        self.max_lag = 0.0
        self.last_scan = None       # (wall, sim, travelled) when the last scan was published
        self.stall = None           # the stall under way
        self.reported_cmd = False
        self.last_odom_wall = None
        self.max_odom_gap = 0.0     # the longest wall time between two odometry messages, s
        self.rng = random.Random(7)
        self.sensor_queue = collections.deque()
        self.sensor_cv = threading.Condition()
        self.scan_times = collections.deque(maxlen=400)  # wall times of published scans
        self.wall0 = time.time()

    def on_cmd(self, v, w):
        """A /cmd_vel: the base follows it from the next step."""
        with self.lock:
            self.cmd["v"], self.cmd["w"] = v, w
            self.cmd["count"] += 1
            self.cmd["wall"] = time.time()
            self._stall_listener(v, w)

    def _stall_listener(self, lv, lw):
        # Under lock: the first zero command once the last scan before the stall is out (none
        # in flight) is the stop; it is timed from that scan.
        s = self.stall
        if s is None:
            return
        if s["stopped"] is None and lv == 0.0 and lw == 0.0 and not self.sensor_queue:
            s["stopped"] = {"wall": time.time(), "sim": self.sim, "travelled": self.travelled,
                            "last_scan": self.last_scan}
        elif s["stopped"] is not None and (lv != 0.0 or lw != 0.0):
            s["moved_after_stop"] += 1

    def _sensor_thread(self):
        # Publishes each scan when its latency has passed, as a simulator's sensor thread does.
        while True:
            with self.sensor_cv:
                while not self.sensor_queue:
                    self.sensor_cv.wait(0.1)
                due, m = self.sensor_queue[0]
                wait = due - time.time()
                if wait > 0:
                    self.sensor_cv.wait(wait)
                    continue
            self.hooks.publish_scan(m)
            with self.lock:
                self.last_scan = (time.time(), self.sim, self.travelled)
                self.scan_times.append(self.last_scan[0])
                self.sensor_queue.popleft()

    def _stamp_ns(self):
        if self.args.clock == "wall":
            return time.time_ns()
        return self.step * DT_NS

    def _pace(self):
        # Sim time runs SPEED times faster than the wall clock; late steps catch up.
        target = self.wall0 + self.sim / self.args.speed
        now = time.time()
        if target > now + 0.002:
            # Sleeps of 2 ms or more, not one per 0.5 ms step at 10x: fewer wake-ups.
            time.sleep(target - now)
        elif target < now:
            self.max_lag = max(self.max_lag, now - target)

    def _move(self):
        with self.lock:
            if self.cmd["v"] >= 0.25 > self.v:
                emit({"event": "moving", "sim": self.sim})
            self.v, self.w = self.cmd["v"], self.cmd["w"]
        self.x += self.v * math.cos(self.th) * DT
        self.y += self.v * math.sin(self.th) * DT
        self.th += self.w * DT
        self.travelled += abs(self.v) * DT
        self.step += 1
        self.sim = self.step * DT

    def _odom(self, ns):
        self.hooks.publish_odom(ns, self)
        t = time.time()
        if self.last_odom_wall is not None:
            self.max_odom_gap = max(self.max_odom_gap, t - self.last_odom_wall)
        self.last_odom_wall = t

    def _scan(self, ns):
        stalled = os.path.exists(self.args.stall_file)
        started = None
        with self.lock:
            if stalled and self.stall is None:
                self.stall = {"wall": time.time(), "sim": self.sim, "stopped": None,
                              "moved_after_stop": 0}
                started = self.stall
            elif not stalled and self.stall is not None:
                s, self.stall = self.stall, None
                st = s["stopped"]
                emit({"event": "resume", "wall_stall": time.time() - s["wall"],
                      "sim_stall": self.sim - s["sim"], "stopped": st is not None,
                      "travelled_during_stall":
                          self.travelled - st["last_scan"][2] if st else None,
                      "moved_after_stop": s["moved_after_stop"]})
        if stalled:
            if started is not None:
                emit({"event": "stall", "sim": self.sim, "v": self.v, "w": self.w})
            return
        m = self.hooks.make_scan(ns, self)
        due = time.time() + self.rng.uniform(self.args.lat_min, self.args.lat_max)
        with self.sensor_cv:
            # In order: never before the scan ahead of it.
            due = max(due, self.sensor_queue[-1][0]) if self.sensor_queue else due
            self.sensor_queue.append((due, m))
            self.sensor_cv.notify()
        self.scans += 1

    def _report(self):
        with self.lock:
            s = self.stall
            if s is not None and s["stopped"] is not None and not s.get("told"):
                s["told"] = True
                st = s["stopped"]
                ls = st["last_scan"]
                emit({"event": "stall_stopped", "wall_delay": st["wall"] - ls[0],
                      "sim_delay": st["sim"] - ls[1],
                      "travelled": st["travelled"] - ls[2], "last_scan_sim": ls[1],
                      "sim": st["sim"]})
            if not self.reported_cmd and self.cmd["count"] > 0:
                self.reported_cmd = True
                emit({"event": "cmd", "sim": self.sim})

    def _state(self):
        with self.lock:
            recent = list(self.scan_times)
        rate = ((len(recent) - 1) / (recent[-1] - recent[0])
                if len(recent) > 1 and recent[-1] > recent[0] else None)
        emit(dict({"event": "state", "sim": self.sim, "wall": time.time() - self.wall0,
                   "x": self.x, "y": self.y, "th": self.th, "v": self.v, "w": self.w,
                   "travelled": self.travelled, "scans": self.scans, "scan_rate": rate,
                   "max_odom_gap": self.max_odom_gap, "max_lag": self.max_lag},
                  **self.hooks.extra()))

    def run(self):
        """Steps until SIGINT, SIGTERM or DURATION, then emits the summary."""
        threading.Thread(target=self._sensor_thread, daemon=True).start()
        stop = threading.Event()
        signal.signal(signal.SIGINT, lambda *_: stop.set())
        signal.signal(signal.SIGTERM, lambda *_: stop.set())
        next_state = self.wall0
        while not stop.is_set() and time.time() - self.wall0 < self.args.duration:
            self._pace()
            self._move()
            self.hooks.after_move(self)
            ns = self._stamp_ns()
            if self.args.clock == "sim" and self.step % CLOCK_EVERY == 0:
                self.hooks.publish_clock(ns)
            if self.step % ODOM_EVERY == 0:
                self._odom(ns)
            self.hooks.every_step(ns, self)
            if self.step % SCAN_EVERY == 0:
                self._scan(ns)
            self._report()
            if time.time() >= next_state:
                next_state += 0.5
                self._state()
        emit(dict({"event": "summary", "sim": self.sim, "wall": time.time() - self.wall0,
                   "travelled": self.travelled, "scans": self.scans, "cmds": self.cmd["count"],
                   "max_odom_gap": self.max_odom_gap, "max_lag": self.max_lag},
                  **self.hooks.extra()))
