//! The middleware-neutral node: what every radae_nav node is written against.
//!
//! ```no_run
//! use radae_nav::ros::{msg::radae_nav::NavAction, msg::sensor_msgs::LaserScan, Node, Qos};
//! # fn main() -> Result<(), radae_nav::ros::RosError> {
//! // ROS 1 or ROS 2 from --ros-version / ROS_VERSION; parameters from the command line,
//! // params files or the ROS 1 parameter server.
//! let node = Node::init("radae_node")?;
//! let rate: f64 = node.param_or("rate", 10.0)?;
//! let scans = node.subscribe::<LaserScan>("scan", Qos::sensor_data())?;
//! let actions = node.publisher::<NavAction>("action", Qos::default())?;
//! while node.ok() {
//!     if let Some(scan) = scans.recv_timeout(std::time::Duration::from_secs_f64(1.0 / rate)) {
//!         node.info(format!("{} beams at {:.3}", scan.ranges.len(), node.now().as_secs()));
//!         actions.publish(NavAction::default())?;
//!     }
//! }
//! # Ok(())
//! # }
//! ```

use super::args::Backend;
use super::backend::{LogLevel, Middleware, Qos};
use super::error::NodeFailure;
use super::error::RosError;
use super::handles::{Publisher, Subscription};
use super::live::{Check, LiveParams};
use super::msg::builtin_interfaces::Time;
use super::msg::Message;
use super::params::{exact_value, leaf_params, ParamSpec};
use super::ros1::Ros1Node;
use super::ros2::Ros2Node;
use crate::checked::Validate;
use serde::de::DeserializeOwned;
use std::panic::Location;
use std::sync::Arc;
use std::time::Duration;

/// A ROS node on the middleware chosen at run time. Cloning gives another handle on the
/// same node (for a thread of its own).
#[derive(Clone)]
pub struct Node {
    inner: Arc<NodeInner>,
}

enum NodeInner {
    Ros1(Ros1Node),
    Ros2(Ros2Node),
}

/// Runs `$e` with `$b` bound to the node's backend, whichever it is: the one place that
/// chooses between them.
macro_rules! on_backend {
    ($node:expr, $b:ident => $e:expr) => {
        match &*$node.inner {
            NodeInner::Ros1($b) => $e,
            NodeInner::Ros2($b) => $e,
        }
    };
}

impl Node {
    /// Starts node `name` with the process's arguments: the backend from `--ros-version` or
    /// ROS_VERSION, ROS 1 remaps and `_params` (read by rosrust), ROS 2 `--ros-args`.
    pub fn init(name: &str) -> Result<Node, RosError> {
        let args: Vec<String> = std::env::args().collect();
        let backend = Backend::detect(&args)?;
        Node::init_with(name, backend, &args)
    }

    /// Starts node `name` on `backend`. `args` is the command line for ROS 2 (`--ros-args`);
    /// rosrust always reads the process's own arguments, so for ROS 1 `args` is unused.
    pub fn init_with(name: &str, backend: Backend, args: &[String]) -> Result<Node, RosError> {
        let inner = match backend {
            Backend::Ros1 => NodeInner::Ros1(Ros1Node::init(name)?),
            Backend::Ros2 => NodeInner::Ros2(Ros2Node::init(name, args)?),
        };
        Ok(Node {
            inner: Arc::new(inner),
        })
    }

    /// Which middleware this node talks.
    pub fn backend(&self) -> Backend {
        match *self.inner {
            NodeInner::Ros1(_) => Backend::Ros1,
            NodeInner::Ros2(_) => Backend::Ros2,
        }
    }

    /// The fully qualified node name (`/ns/name`), after any renaming on the command line.
    pub fn name(&self) -> String {
        on_backend!(self, b => b.name())
    }

    /// Advertises `topic` (relative names resolve in the node's namespace, `~/x` under the
    /// node, remaps apply).
    pub fn publisher<M: Message>(&self, topic: &str, qos: Qos) -> Result<Publisher<M>, RosError> {
        on_backend!(self, b => b.publisher(topic, qos))
    }

    /// Subscribes to `topic`; see [`Subscription`].
    pub fn subscribe<M: Message>(
        &self,
        topic: &str,
        qos: Qos,
    ) -> Result<Subscription<M>, RosError> {
        on_backend!(self, b => b.subscribe(topic, qos))
    }

    /// The node's private parameter `name`, or None when unset. ROS 1 reads `~name` from the
    /// parameter server (dots in `name` become slashes: `net.lr` is `~net/lr`); ROS 2 reads
    /// the node's parameters (`--ros-args -p`, `--params-file`, and for [`Node::live_params`]
    /// `ros2 param set`).
    /// Integers are accepted where floats are asked for.
    pub fn param<T: DeserializeOwned>(&self, name: &str) -> Result<Option<T>, RosError> {
        let v = on_backend!(self, b => b.param_value(name))?;
        match v {
            None => Ok(None),
            Some(v) => serde_json::from_value(v.clone())
                .map(Some)
                .map_err(|e| RosError::Param {
                    name: name.to_string(),
                    msg: format!("value {v} does not fit: {e}"),
                }),
        }
    }

    /// [`Node::param`] with a default for when it is unset.
    pub fn param_or<T: DeserializeOwned>(&self, name: &str, default: T) -> Result<T, RosError> {
        Ok(self.param(name)?.unwrap_or(default))
    }

    /// `default` with every field overridden by the parameter of the same name, if set:
    /// nested structs are `outer.inner` (ROS 1 `~outer/inner`), so a whole core
    /// configuration can be set per field from YAML, `_name:=` or `-p name:=`. A value that
    /// does not fit its field is an error naming the parameter.
    pub fn params_over<T: serde::Serialize + DeserializeOwned>(
        &self,
        default: T,
    ) -> Result<T, RosError> {
        let base = exact_value(&default)?;
        let mut v = base.clone();
        let mut given = Vec::new();
        self.overlay("", &mut v, &mut given)?;
        serde_json::from_value(v).map_err(|e| {
            // Name the first override that does not fit on its own.
            let culprit = given
                .iter()
                .find_map(|(name, value): &(String, serde_json::Value)| {
                    let mut one = base.clone();
                    super::live::set_leaf(&mut one, name, value.clone());
                    serde_json::from_value::<T>(one)
                        .err()
                        .map(|e| RosError::Param {
                            name: name.clone(),
                            msg: format!("value {value} does not fit: {e}"),
                        })
                });
            culprit.unwrap_or(RosError::Param {
                name: "(struct)".into(),
                msg: e.to_string(),
            })
        })
    }

    fn overlay(
        &self,
        prefix: &str,
        v: &mut serde_json::Value,
        given: &mut Vec<(String, serde_json::Value)>,
    ) -> Result<(), RosError> {
        if let serde_json::Value::Object(map) = v {
            for (k, field) in map.iter_mut() {
                let name = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                if field.is_object() {
                    self.overlay(&name, field, given)?;
                } else if let Some(p) = self.param::<serde_json::Value>(&name)? {
                    // Integers may stand for floats; serde_json converts on the way back.
                    *field = p.clone();
                    given.push((name, p));
                }
            }
        }
        Ok(())
    }

    /// Publishes `settings`, the values in effect, as the node's parameters, each described
    /// by its entry in `specs` (type, description, range; read-only unless a
    /// [`Node::live_params`] group covers it). ROS 2: `ros2 param list/get/describe/dump`
    /// show them; ROS 1: written to the private namespace, so `rosparam get ~name` reads
    /// the value in effect, defaults included. A leaf without an entry is declared with an
    /// empty description (each node's tests check its table is complete).
    pub fn declare<T: serde::Serialize>(
        &self,
        settings: &T,
        specs: &[ParamSpec],
    ) -> Result<(), RosError> {
        let v = exact_value(settings)?;
        for (name, value) in leaf_params(&v) {
            let spec = specs
                .iter()
                .find(|s| s.name == name)
                .copied()
                .unwrap_or(ParamSpec {
                    name: "",
                    description: "",
                    range: super::params::Range::Any,
                });
            on_backend!(self, b => b.declare(&name, &value, &spec))?;
        }
        Ok(())
    }

    /// The node's settings: `default` overridden by the parameters given
    /// ([`Node::params_over`]), checked ([`Validate`]; a refusal is a bad parameter, exit
    /// code 2) and declared with `specs` ([`Node::declare`]). Returns the settings and
    /// their checked form.
    pub fn settings<T>(&self, default: T, specs: &[ParamSpec]) -> Result<(T, T::Valid), NodeFailure>
    where
        T: serde::Serialize + DeserializeOwned + Clone + Validate,
        NodeFailure: From<T::Error>,
    {
        let t = self.params_over(default)?;
        let valid = t.clone().validate()?;
        self.declare(&t, specs)?;
        Ok((t, valid))
    }

    /// The parameters given to the node (command line, params file, ROS 1 private
    /// namespace) that it neither declared nor made live, sorted: a misspelt or unknown
    /// override. The runner asks once the node is made, and warns. ROS 2 drops them from
    /// the node's parameters, as rclcpp does.
    pub fn unknown_params(&self) -> Vec<String> {
        on_backend!(self, b => b.unknown_params())
    }

    /// Makes the parameters of `current` settable while the node runs: the fields of a
    /// struct are `prefix.field` (nested `prefix.outer.inner`; ROS 1 `~prefix/field`), a
    /// plain value is `prefix` itself. The node calls [`LiveParams::poll`] where it uses the
    /// value and applies what it returns. `check` judges a whole new value of the group.
    ///
    /// ROS 2: `ros2 param set` (rcl_interfaces/srv/SetParameters, which ros2-client serves
    /// with list/get/describe) is answered at once: refused with `check`'s reason, or stored
    /// and seen by the next poll. Setting any parameter that is not live is refused (the node
    /// read it at start). The group's parameters are declared, so `ros2 param list/get`
    /// show them. ROS 1: each poll reads the parameter server (`rosparam set`); a value
    /// `check` refuses is logged once and ignored.
    pub fn live_params<T>(
        &self,
        prefix: &str,
        current: T,
        check: impl Fn(&T) -> Result<(), String> + Send + Sync + 'static,
    ) -> Result<LiveParams<T>, RosError>
    where
        T: serde::Serialize + DeserializeOwned + 'static,
    {
        if prefix.is_empty() {
            return Err(RosError::Config(
                "a live parameter group needs a name".into(),
            ));
        }
        let value = exact_value(&current)?;
        let check: Check = Arc::new(move |v: &serde_json::Value| {
            let t: T = serde_json::from_value(v.clone()).map_err(|e| e.to_string())?;
            check(&t)
        });
        let source = on_backend!(self, b => b.live(prefix, value, check))?;
        Ok(LiveParams::new(source))
    }

    /// The current ROS time: simulated time from /clock when `use_sim_time` is set (the
    /// global `/use_sim_time` on ROS 1, the node parameter on ROS 2), else the wall clock.
    /// Simulated time is zero until the first /clock message.
    pub fn now(&self) -> Time {
        on_backend!(self, b => b.now())
    }

    /// Whether ROS time is simulated.
    pub fn use_sim_time(&self) -> bool {
        on_backend!(self, b => b.use_sim_time())
    }

    /// Logs `msg` to the console and to /rosout, with the caller's file and line.
    #[track_caller]
    pub fn log(&self, level: LogLevel, msg: impl AsRef<str>) {
        let loc = Location::caller();
        on_backend!(self, b => b.log(level, msg.as_ref(), loc))
    }

    /// [`Node::log`] at debug level.
    #[track_caller]
    pub fn debug(&self, msg: impl AsRef<str>) {
        self.log(LogLevel::Debug, msg)
    }

    /// [`Node::log`] at info level.
    #[track_caller]
    pub fn info(&self, msg: impl AsRef<str>) {
        self.log(LogLevel::Info, msg)
    }

    /// [`Node::log`] at warn level.
    #[track_caller]
    pub fn warn(&self, msg: impl AsRef<str>) {
        self.log(LogLevel::Warn, msg)
    }

    /// [`Node::log`] at error level.
    #[track_caller]
    pub fn error(&self, msg: impl AsRef<str>) {
        self.log(LogLevel::Error, msg)
    }

    /// False once shutdown was asked for (SIGINT/SIGTERM, rosnode kill, [`Node::shutdown`]).
    pub fn ok(&self) -> bool {
        on_backend!(self, b => b.ok())
    }

    /// Asks the node to stop: [`Node::ok`] turns false.
    pub fn shutdown(&self) {
        on_backend!(self, b => b.shutdown())
    }

    /// Undoes, best effort, what the node left on the middleware; the runner calls it as the
    /// process exits. ROS 1: deletes the values [`Node::declare`] wrote back to `~name`
    /// that were not given at start, so the next start on the same roscore reads its own
    /// defaults (a method preset's, say) instead of this run's values as overrides.
    pub fn close(&self) {
        on_backend!(self, b => b.close())
    }

    /// Blocks until [`Node::ok`] turns false.
    pub fn spin(&self) {
        while self.ok() {
            std::thread::sleep(Duration::from_millis(50));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn assert_send_sync<T: Send + Sync>() {}

    #[test]
    fn nodes_can_move_to_threads() {
        assert_send_sync::<Node>();
    }
}
