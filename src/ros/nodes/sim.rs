//! sim_node's task: the embedded simulator ([`crate::sim::Simulator`]) standing in for the
//! robot, its camera and its Hokuyo. Topics and parameters are listed in the binary's
//! documentation (`src/bin/sim_node.rs`).

use crate::checked::Validate;
use crate::geometry::{Pose2D, Twist};
use crate::ros::backend::Qos;
use crate::ros::convert;
use crate::ros::diagnostics::{Level, StatusBuilder};
use crate::ros::error::RosError;
use crate::ros::handles::{Publisher, Subscription};
use crate::ros::msg::builtin_interfaces::Time;
use crate::ros::msg::diagnostic_msgs::DiagnosticStatus;
use crate::ros::msg::{geometry_msgs, nav_msgs, rosgraph_msgs, sensor_msgs, tf2_msgs};
use crate::ros::nav as navmsg;
use crate::ros::node::Node;
use crate::ros::params::{
    spec, wait, ParamSpec, Range, SettingsError, COUNT, MAX_IMAGE_SIDE, MAX_SECONDS, NON_NEGATIVE,
};
use crate::ros::runner::{Context, NodeFailure, NodeTask};
use crate::sim::Simulator;
use serde::{Deserialize, Serialize};
use std::time::{Duration, Instant};

/// sim_node's parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SimParams {
    /// The world: a built-in name or a map file.
    pub world: String,
    /// Index of the start pose in the world's list.
    pub start: usize,
    /// Seed of the simulator's noise.
    pub seed: u64,
    /// Simulation steps per second (and scans: one per step), Hz.
    pub rate: f64,
    /// Camera frames per second, Hz.
    pub camera_rate: f64,
    /// Camera image width, pixels.
    pub image_width: u32,
    /// Camera image height, pixels.
    pub image_height: u32,
    /// Image encoding: rgb8 or bgr8.
    pub encoding: String,
    /// Simulated seconds per wall second.
    pub sim_speed: f64,
    /// Publish simulated time on /clock.
    pub publish_clock: bool,
    /// Wait for the command answering each scan before the next step.
    pub lockstep: bool,
    /// How long a lockstep step waits for that command, s.
    pub lockstep_timeout: f64,
}

impl Default for SimParams {
    fn default() -> Self {
        SimParams {
            world: "indoor".into(),
            start: 0,
            seed: 1,
            rate: 40.0,
            camera_rate: 10.0,
            image_width: 640,
            image_height: 480,
            encoding: "rgb8".into(),
            sim_speed: 1.0,
            publish_clock: true,
            lockstep: false,
            lockstep_timeout: 0.5,
        }
    }
}

/// The slowest `sim_speed`: a thousandth of real time (slower, the wall time of a step
/// soon leaves what `Instant` holds).
pub const MIN_SIM_SPEED: f64 = 0.001;
/// The fastest `sim_speed`: beyond it the pacing is meaningless (the loop runs flat out).
pub const MAX_SIM_SPEED: f64 = 1000.0;

/// [`SimParams`] that passed [`Validate::validate`]: positive finite rates, a sim speed in
/// [[`MIN_SIM_SPEED`], [`MAX_SIM_SPEED`]], image sides in 1..=[`MAX_IMAGE_SIDE`], a known encoding.
pub struct ValidSimParams {
    params: SimParams,
    /// `lockstep_timeout` as a duration.
    lockstep_wait: Duration,
}

impl std::ops::Deref for ValidSimParams {
    type Target = SimParams;
    fn deref(&self) -> &SimParams {
        &self.params
    }
}

impl Validate for SimParams {
    type Valid = ValidSimParams;
    type Error = SettingsError;

    fn validate(self) -> Result<ValidSimParams, SettingsError> {
        for (name, hz) in [("rate", self.rate), ("camera_rate", self.camera_rate)] {
            if !(hz.is_finite() && hz > 0.0) {
                return Err(SettingsError::new(format!(
                    "{name}: {hz} is not a positive rate in Hz"
                )));
            }
        }
        let sim_speed = self.sim_speed;
        if !(MIN_SIM_SPEED..=MAX_SIM_SPEED).contains(&sim_speed) {
            return Err(SettingsError::new(format!(
                "sim_speed: {sim_speed} is not in {MIN_SIM_SPEED} to {MAX_SIM_SPEED}"
            )));
        }
        for (name, side) in [
            ("image_width", self.image_width),
            ("image_height", self.image_height),
        ] {
            if !(1..=MAX_IMAGE_SIDE).contains(&side) {
                return Err(SettingsError::new(format!(
                    "{name}: {side} is not in 1 to {MAX_IMAGE_SIDE} pixels"
                )));
            }
        }
        let lockstep_wait = wait("lockstep_timeout", self.lockstep_timeout)?;
        if self.encoding != "rgb8" && self.encoding != "bgr8" {
            return Err(SettingsError::new(format!(
                "encoding `{}`: rgb8 or bgr8",
                self.encoding
            )));
        }
        Ok(ValidSimParams {
            params: self,
            lockstep_wait,
        })
    }
}

/// What `ros2 param describe /sim_node NAME` says.
pub const SIM_PARAMS: &[ParamSpec] = &[
    spec(
        "world",
        "The world: a built-in name (indoor, corridor...) or a map file",
        Range::Any,
    ),
    spec(
        "start",
        "Index of the start pose in the world's list",
        COUNT,
    ),
    spec("seed", "Seed of the simulator's noise", COUNT),
    spec(
        "rate",
        "Simulation steps (and scans) per second, Hz; > 0",
        NON_NEGATIVE,
    ),
    spec(
        "camera_rate",
        "Camera frames per second, Hz; > 0",
        NON_NEGATIVE,
    ),
    spec(
        "image_width",
        "Camera image width, pixels; 1 to 8192",
        Range::Int(1, MAX_IMAGE_SIDE as i64),
    ),
    spec(
        "image_height",
        "Camera image height, pixels; 1 to 8192",
        Range::Int(1, MAX_IMAGE_SIDE as i64),
    ),
    spec("encoding", "Image encoding: rgb8 or bgr8", Range::Any),
    spec(
        "sim_speed",
        "Simulated seconds per wall second; 0.001 to 1000",
        Range::Float(MIN_SIM_SPEED, MAX_SIM_SPEED),
    ),
    spec(
        "publish_clock",
        "Publish simulated time on /clock",
        Range::Any,
    ),
    spec(
        "lockstep",
        "Wait for the command answering each scan before the next step",
        Range::Any,
    ),
    spec(
        "lockstep_timeout",
        "How long a lockstep step waits for its command, s; 0 to 1e6",
        Range::Float(0.0, MAX_SECONDS),
    ),
];

/// The node's topics.
struct Io {
    cmds: Subscription<geometry_msgs::Twist>,
    scan: Publisher<sensor_msgs::LaserScan>,
    odom: Publisher<nav_msgs::Odometry>,
    tf: Publisher<tf2_msgs::TFMessage>,
    tf_static: Publisher<tf2_msgs::TFMessage>,
    image: Publisher<sensor_msgs::Image>,
    info: Publisher<sensor_msgs::CameraInfo>,
    clock: Option<Publisher<rosgraph_msgs::Clock>>,
}

impl Io {
    fn new(node: &Node, publish_clock: bool) -> Result<Self, RosError> {
        Ok(Io {
            cmds: node.subscribe("cmd_vel", Qos::default())?,
            scan: node.publisher("scan", Qos::sensor_stream())?,
            odom: node.publisher("odom", Qos::sensor_stream())?,
            // tf2's DynamicBroadcasterQoS: reliable, keep last 100.
            tf: node.publisher("/tf", Qos::default().with_depth(100))?,
            tf_static: node.publisher("/tf_static", Qos::latched())?,
            image: node.publisher("camera/image_raw", Qos::sensor_stream())?,
            info: node.publisher("camera/camera_info", Qos::sensor_stream())?,
            clock: match publish_clock {
                true => Some(node.publisher("/clock", Qos::sensor_stream())?),
                false => None,
            },
        })
    }
}

impl Io {
    /// Messages each reliable publisher dropped because a subscriber had not acknowledged
    /// the earlier ones in time: (topic, status key, count).
    fn dropped(&self) -> [(&'static str, &'static str, u64); 4] {
        [
            (
                "camera/image_raw",
                "image_raw_dropped",
                self.image.dropped(),
            ),
            (
                "camera/camera_info",
                "camera_info_dropped",
                self.info.dropped(),
            ),
            ("scan", "scan_dropped", self.scan.dropped()),
            ("odom", "odom_dropped", self.odom.dropped()),
        ]
    }
}

/// The simulator as a node: [`NodeTask`] for sim_node.
pub struct SimNode {
    s: ValidSimParams,
    io: Io,
    sim: Simulator,
    dt: f64,
    camera_every: u64,
    hfov: f64,
    cmd: Twist,
    cmd_stamp: Option<f64>,
    step: u64,
    wall0: Instant,
    sim0: f64,
}

impl NodeTask for SimNode {
    fn new(node: &Node) -> Result<Self, NodeFailure> {
        let (_, s) = node.settings(SimParams::default(), SIM_PARAMS)?;
        let sim = Simulator::load(&s.world, s.start, s.seed)
            .map_err(|e| NodeFailure::Config(format!("world `{}`: {e}", s.world)))?;
        let io = Io::new(node, s.publish_clock)?;
        Ok(SimNode {
            dt: 1.0 / s.rate,
            camera_every: (s.rate / s.camera_rate).round().max(1.0) as u64,
            hfov: sim.config().camera.hfov_deg.to_radians(),
            s,
            io,
            cmd: Twist::ZERO,
            cmd_stamp: None,
            step: 0,
            wall0: Instant::now(),
            sim0: sim.time(),
            sim,
        })
    }

    fn start(&mut self, cx: &mut Context) -> Result<(), NodeFailure> {
        let stamp0 = Time::from_secs(self.sim.time());
        // The mounts relative to the base, not the laser's pose in the world.
        let laser = Pose2D::new(self.sim.config().laser.mount_x, 0.0, 0.0);
        let camera_mount = Pose2D::new(self.sim.config().camera.mount_x, 0.0, 0.0);
        self.io.tf_static.publish(tf2_msgs::TFMessage {
            transforms: vec![
                convert::transform(stamp0, "base_link", "laser", &laser),
                convert::transform(stamp0, "base_link", "camera", &camera_mount),
            ],
        })?;
        let s = &self.s;
        cx.node.info(format!(
            "sim_node: world `{}` start {} seed {}, {} Hz, camera {}x{} {} at {} Hz, sim speed \
             {}{}",
            s.world,
            s.start,
            s.seed,
            s.rate,
            s.image_width,
            s.image_height,
            s.encoding,
            s.camera_rate,
            s.sim_speed,
            if s.lockstep { ", lockstep" } else { "" }
        ));
        self.wall0 = Instant::now();
        // One step first: a zero stamp means "now" to ROS 1 publishers, not sim time 0.
        self.sim.step(Twist::ZERO, self.dt);
        self.publish(cx)?;
        Ok(())
    }

    fn tick(&mut self, cx: &mut Context) -> Result<(), NodeFailure> {
        // The command answering the last scan (lockstep), or the newest one.
        let mut got = false;
        if self.s.lockstep {
            if let Some(c) = self.io.cmds.recv_timeout(self.s.lockstep_wait) {
                self.cmd = convert::twist_from_msg(&c);
                got = true;
            }
        }
        for c in self.io.cmds.drain() {
            self.cmd = convert::twist_from_msg(&c);
            got = true;
        }
        if got {
            self.cmd_stamp = Some(self.sim.time());
        }
        // A robot base stops when its commands stop (as real drivers do): 0.5 s.
        if self.cmd_stamp.is_none_or(|t| self.sim.time() - t > 0.5) {
            self.cmd = Twist::ZERO;
        }
        self.sim.step(self.cmd, self.dt);
        self.step += 1;
        self.publish(cx)?;
        // Real-time pacing, scaled by sim_speed.
        let ahead = (self.sim.time() - self.sim0) / self.s.sim_speed;
        // Checked: a time beyond what Instant holds is not a reason to panic.
        let due = Duration::try_from_secs_f64(ahead)
            .ok()
            .and_then(|d| self.wall0.checked_add(d));
        let now = Instant::now();
        if let Some(due) = due.filter(|&d| d > now) {
            std::thread::sleep(due - now);
        }
        Ok(())
    }

    /// The simulator's own status, once a wall second (the ground truth goes out once a
    /// simulated second from [`SimNode::publish`]): where the run is, and the messages its
    /// reliable publishers dropped. The runner adds `unknown_parameters` to it, as it does
    /// for every node.
    fn status(&self, cx: &Context) -> Option<DiagnosticStatus> {
        let s = &self.s;
        let mut b = StatusBuilder::new(
            format!("{}: simulator", cx.node.name()),
            Level::Ok,
            format!("step {} at {:.3} s", self.step, self.sim.time()),
        )
        .hardware_id("simulator")
        .with("world", &s.world)
        .with("step", self.step)
        .with("sim_time", format!("{:.3}", self.sim.time()))
        .with("sim_speed", s.sim_speed)
        .with("lockstep", s.lockstep);
        for (_, key, n) in self.io.dropped() {
            b = b.with(key, n);
        }
        Some(b.build())
    }

    fn stop(&mut self, cx: &mut Context) {
        // Reliable publishers drop what a subscriber did not acknowledge in time: say so.
        let dropped = self.io.dropped();
        let lost: Vec<String> = dropped
            .iter()
            .filter(|(_, _, n)| *n > 0)
            .map(|(topic, _, n)| format!("{topic} {n}"))
            .collect();
        if !lost.is_empty() {
            cx.node.warn(format!(
                "messages dropped because a reliable subscriber had not acknowledged the \
                 earlier ones: {}",
                lost.join(", ")
            ));
        }
    }
}

impl SimNode {
    /// Publishes the state after a step: clock, odometry, tf, the camera at its rate, the
    /// ground truth once a simulated second, and the scan last.
    fn publish(&mut self, cx: &Context) -> Result<(), RosError> {
        let (sim, io, s) = (&mut self.sim, &self.io, &self.s);
        let now = Time::from_secs(sim.time());
        if let Some(c) = &io.clock {
            c.publish(rosgraph_msgs::Clock { clock: now })?;
        }
        let odom = sim.odometry();
        io.odom
            .publish(convert::odometry_to_msg(&odom, "odom", "base_link"))?;
        io.tf.publish(tf2_msgs::TFMessage {
            transforms: vec![convert::transform(now, "odom", "base_link", &odom.pose)],
        })?;
        if self.step % self.camera_every == 0 {
            let frame = sim.render_rgb(s.image_width as usize, s.image_height as usize);
            let mut msg = convert::image_to_msg(&frame, "camera");
            if s.encoding == "bgr8" {
                for px in msg.data.chunks_exact_mut(3) {
                    px.swap(0, 2);
                }
                msg.encoding = "bgr8".into();
            }
            io.image.publish(msg)?;
            let info =
                convert::camera_info(now, "camera", s.image_width, s.image_height, self.hfov);
            io.info.publish(info)?;
        }
        if self.step % (s.rate as u64).max(1) == 0 {
            let truth = sim.ground_truth();
            let name = cx.node.name();
            cx.publish_diagnostics(navmsg::ground_truth_diagnostics(&name, now, &truth))?;
        }
        // The scan last: a lockstep safety node answers it with the next command.
        io.scan
            .publish(convert::laser_scan_to_msg(&sim.laser_scan(), "laser"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_parameter_is_described_and_defaults_pass() {
        let p = SimParams::default();
        assert_eq!(
            crate::ros::params::undescribed(&p, SIM_PARAMS),
            Vec::<String>::new()
        );
        assert!(p.validate().is_ok());
        let bad = SimParams {
            encoding: "mono8".into(),
            ..SimParams::default()
        };
        assert!(bad.validate().is_err());
    }

    #[test]
    fn unbounded_values_are_refused_naming_the_parameter() {
        let refused = |p: SimParams, name: &str| {
            let Err(e) = p.validate() else {
                panic!("accepted")
            };
            assert!(e.0.starts_with(&format!("{name}: ")), "{e}");
        };
        let d = SimParams::default;
        refused(
            SimParams {
                lockstep_timeout: 1e20,
                ..d()
            },
            "lockstep_timeout",
        );
        refused(
            SimParams {
                lockstep_timeout: -1.0,
                ..d()
            },
            "lockstep_timeout",
        );
        refused(
            SimParams {
                sim_speed: 1e-300,
                ..d()
            },
            "sim_speed",
        );
        refused(
            SimParams {
                sim_speed: 1e4,
                ..d()
            },
            "sim_speed",
        );
        refused(
            SimParams {
                sim_speed: f64::NAN,
                ..d()
            },
            "sim_speed",
        );
        refused(
            SimParams {
                rate: f64::INFINITY,
                ..d()
            },
            "rate",
        );
        refused(
            SimParams {
                camera_rate: f64::INFINITY,
                ..d()
            },
            "camera_rate",
        );
        refused(
            SimParams {
                image_width: u32::MAX,
                ..d()
            },
            "image_width",
        );
        refused(
            SimParams {
                image_height: 0,
                ..d()
            },
            "image_height",
        );
        let zero = SimParams {
            lockstep_timeout: 0.0,
            ..d()
        }
        .validate()
        .ok()
        .unwrap();
        assert!(zero.lockstep_wait.is_zero());
    }
}
