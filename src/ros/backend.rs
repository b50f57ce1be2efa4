//! What a middleware must offer a node: the one trait both backends (rosrust in `ros1.rs`,
//! ros2-client in `ros2.rs`) implement, and the settings it takes (QoS, log levels).

use super::error::RosError;
use super::handles::{Publisher, Subscription};
use super::live::{Check, LiveSource};
use super::msg::builtin_interfaces::Time;
use super::msg::Message;
use super::params::ParamSpec;
use serde_json::Value;
use std::panic::Location;

/// Quality of service, reduced to what both middlewares express. Every topic of every node
/// takes one of the profiles below (REP 2003, "Sensor Data and Map QoS Settings"); the
/// README's node table lists which.
///
/// | profile | reliability | durability | history | for |
/// |---|---|---|---|---|
/// | [`Qos::default`] | reliable | volatile | keep last 10 | commands, results, /tf, /diagnostics |
/// | [`Qos::sensor_stream`] | reliable | volatile | keep last 10 | publishers of scan, odom, images, camera_info |
/// | [`Qos::sensor_data`] | best effort | volatile | keep last 5 | our subscriptions to those |
/// | [`Qos::latched`] | reliable | transient local | keep last 1 | /tf_static, radae/status |
///
/// A reliable publisher matches reliable and best-effort subscribers; a best-effort one
/// matches no reliable subscriber (ROS 2's default), hence reliable sensor publishers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Qos {
    /// Messages kept per publisher/subscription (ROS 1 queue_size, ROS 2 keep-last depth).
    pub depth: usize,
    /// ROS 2 reliable (true) or best effort. ROS 1 (TCPROS) is always reliable.
    pub reliable: bool,
    /// Late subscribers get the last message: ROS 1 latching, ROS 2 transient-local.
    pub latched: bool,
    /// ROS 2, reliable publishers: when `depth` messages wait for a subscriber's
    /// acknowledgement, drop the new one at once (a sensor stream: the next reading replaces
    /// it) instead of waiting up to 100 ms for room. Either way a message that finds no room
    /// is dropped and counted ([`super::Publisher::dropped`]), never an error.
    pub drop_when_full: bool,
}

impl Default for Qos {
    /// The ROS 2 default profile: reliable, keep last 10, volatile.
    fn default() -> Self {
        Qos {
            depth: 10,
            reliable: true,
            latched: false,
            drop_when_full: false,
        }
    }
}

impl Qos {
    /// Subscriptions to sensor streams: best effort, keep last 5, volatile (rclcpp's
    /// SensorDataQoS): matches reliable and best-effort publishers alike, and a lost sample
    /// is never waited for.
    pub fn sensor_data() -> Self {
        Qos {
            depth: 5,
            reliable: false,
            latched: false,
            drop_when_full: true,
        }
    }

    /// Publishers of sensor streams (scan, odom, camera images and camera_info): reliable,
    /// keep last 10, volatile, as REP 2003 asks of drivers (SystemDefaultsQoS, reliable on
    /// every DDS), so that subscribers with ROS 2's default QoS and with SensorDataQoS both
    /// match. A subscriber too slow to acknowledge 10 messages loses the newest instead of
    /// stalling the driver.
    pub fn sensor_stream() -> Self {
        Qos {
            depth: 10,
            reliable: true,
            latched: false,
            drop_when_full: true,
        }
    }

    /// Reliable and latched (transient local), depth 1: state that late joiners need
    /// (/tf_static as tf2's StaticBroadcasterQoS, radae/status).
    pub fn latched() -> Self {
        Qos {
            depth: 1,
            reliable: true,
            latched: true,
            drop_when_full: false,
        }
    }

    /// This profile with another depth.
    pub fn with_depth(self, depth: usize) -> Self {
        Qos {
            depth: depth.max(1),
            ..self
        }
    }
}

/// Severity of a log message; each maps to the level of the same name on both middlewares.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum LogLevel {
    /// Debugging detail.
    Debug,
    /// Normal operation.
    Info,
    /// Something unexpected that the node handled.
    Warn,
    /// Something failed; the node keeps running.
    Error,
    /// The node cannot go on.
    Fatal,
}

/// One middleware's node. [`super::Node`] forwards each of its calls to the backend chosen
/// at start; names and semantics are those of the `Node` method of the same name.
pub(crate) trait Middleware: Send + Sync {
    /// The fully qualified node name.
    fn name(&self) -> String;
    /// Advertises `topic`.
    fn publisher<M: Message>(&self, topic: &str, qos: Qos) -> Result<Publisher<M>, RosError>;
    /// Subscribes to `topic`.
    fn subscribe<M: Message>(&self, topic: &str, qos: Qos) -> Result<Subscription<M>, RosError>;
    /// The private parameter `name` as JSON, None when unset.
    fn param_value(&self, name: &str) -> Result<Option<Value>, RosError>;
    /// Publishes parameter `name` with `value`, the value in effect, described by `spec`
    /// (ROS 2: declared with its descriptor; ROS 1: written to `~name`).
    fn declare(&self, name: &str, value: &Value, spec: &ParamSpec) -> Result<(), RosError>;
    /// The parameters given to the node that it neither declared nor made live; on ROS 2
    /// they are dropped from its parameters, as rclcpp drops undeclared overrides.
    fn unknown_params(&self) -> Vec<String>;
    /// Makes the group `prefix` (now `value`, judged by `check`) settable while running.
    fn live(
        &self,
        prefix: &str,
        value: Value,
        check: Check,
    ) -> Result<Box<dyn LiveSource>, RosError>;
    /// The current ROS time (simulated or wall clock).
    fn now(&self) -> Time;
    /// Whether ROS time is simulated.
    fn use_sim_time(&self) -> bool;
    /// Logs to the console and /rosout with the caller's location.
    fn log(&self, level: LogLevel, msg: &str, loc: &Location);
    /// False once shutdown was asked for.
    fn ok(&self) -> bool;
    /// Asks the node to stop.
    fn shutdown(&self);
    /// Undoes what the node left behind on the middleware, best effort, as it exits.
    fn close(&self) {}
}
