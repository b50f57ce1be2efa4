//! The ROS 1 backend: rosrust. rosrust keeps one node per process in a global, so this is a
//! thin handle; it resolves names, remaps and `_param:=` arguments itself.

use super::backend::{LogLevel, Middleware, Qos};
use super::error::RosError;
use super::handles::{Publisher, Queue, RawPublisher, Subscription};
use super::live::{get_leaf, leaves, relative, set_leaf, Check, LiveSource};
use super::msg::builtin_interfaces::Time;
use super::msg::Message;
use super::params::ParamSpec;
use serde_json::Value;
use std::panic::Location;
use std::sync::Mutex;

/// The process's rosrust node.
pub(crate) struct Ros1Node {
    use_sim_time: bool,
    /// The private parameters the node wrote (`a/b` for `a.b`).
    declared: Mutex<Vec<String>>,
    /// The private parameters on the server at start (`a/b`): the ones given to this run
    /// (`_name:=`, a launch file's `<param>`), which [`Middleware::close`] leaves.
    given: Vec<String>,
}

/// The process node's private parameters on the server now (`a/b` for `~a/b`).
fn private_params() -> Vec<String> {
    let ns = format!("{}/", rosrust::name());
    rosrust::parameters()
        .unwrap_or_default()
        .iter()
        .filter_map(|n| n.strip_prefix(&ns).map(str::to_string))
        .collect()
}

fn err(what: &str, e: impl std::fmt::Display) -> RosError {
    RosError::Ros1(format!("{what}: {e}"))
}

impl Ros1Node {
    /// Starts the process's rosrust node `name`.
    pub(crate) fn init(name: &str) -> Result<Self, RosError> {
        // rosrust installs the SIGINT handler that turns rosrust::is_ok() false.
        rosrust::try_init_with_options(name, true).map_err(|e| {
            err(
                &format!("cannot start ROS 1 node {name} (is a roscore up at ROS_MASTER_URI?)"),
                e,
            )
        })?;
        let use_sim_time = rosrust::param("/use_sim_time")
            .and_then(|p| p.get::<bool>().ok())
            .unwrap_or(false);
        Ok(Ros1Node {
            use_sim_time,
            declared: Mutex::new(Vec::new()),
            given: private_params(),
        })
    }
}

/// A rosrust publisher.
struct Ros1Publisher<M: Message>(rosrust::Publisher<M::Ros1>);

impl<M: Message> RawPublisher<M> for Ros1Publisher<M> {
    fn publish(&self, msg: M, topic: &str) -> Result<(), RosError> {
        self.0
            .send(msg.into_ros1())
            .map_err(|e| RosError::Ros1(format!("publish on {topic}: {e}")))
    }

    fn subscriber_count(&self) -> usize {
        self.0.subscriber_count()
    }
}

impl Middleware for Ros1Node {
    fn name(&self) -> String {
        rosrust::name()
    }

    fn publisher<M: Message>(&self, topic: &str, qos: Qos) -> Result<Publisher<M>, RosError> {
        let topic = ros1_topic(topic);
        let mut p = rosrust::publish::<M::Ros1>(&topic, qos.depth)
            .map_err(|e| err(&format!("advertise {topic}"), e))?;
        p.set_latching(qos.latched);
        Ok(Publisher::new(topic, Box::new(Ros1Publisher::<M>(p))))
    }

    fn subscribe<M: Message>(&self, topic: &str, qos: Qos) -> Result<Subscription<M>, RosError> {
        let topic = ros1_topic(topic);
        let queue = Queue::new(qos.depth);
        let q = queue.clone();
        let s = rosrust::subscribe::<M::Ros1, _>(&topic, qos.depth, move |m: M::Ros1| {
            q.push(M::from_ros1(m))
        })
        .map_err(|e| err(&format!("subscribe {topic}"), e))?;
        Ok(Subscription::new(topic, queue, Box::new(s)))
    }

    fn param_value(&self, name: &str) -> Result<Option<Value>, RosError> {
        read_param(name)
    }

    /// Writes the value in effect to `~name`, so that `rosparam get` reads it. A value the
    /// parameter server cannot hold (an integer beyond XML-RPC's 32 bits) is logged.
    fn declare(&self, name: &str, value: &Value, _spec: &ParamSpec) -> Result<(), RosError> {
        let key = format!("~{}", name.replace('.', "/"));
        self.declared
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .push(name.replace('.', "/"));
        let p = rosrust::param(&key).ok_or_else(|| RosError::Param {
            name: name.to_string(),
            msg: "not a valid ROS 1 parameter name".into(),
        })?;
        if let Err(e) = p.set(&XmlRpc(value)) {
            log(
                LogLevel::Warn,
                &format!("cannot write parameter {key} = {value}: {e}"),
                Location::caller(),
            );
        }
        Ok(())
    }

    /// The private parameters on the server that the node did not write.
    fn unknown_params(&self) -> Vec<String> {
        let declared = self.declared.lock().unwrap_or_else(|e| e.into_inner());
        let mut unknown: Vec<String> = private_params()
            .iter()
            .filter(|n| !declared.iter().any(|d| d == *n))
            .map(|n| n.replace('/', "."))
            .collect();
        unknown.sort();
        unknown
    }

    fn live(
        &self,
        prefix: &str,
        value: Value,
        check: Check,
    ) -> Result<Box<dyn LiveSource>, RosError> {
        Ok(Box::new(ServerSource {
            prefix: prefix.to_string(),
            last: value,
            refused: None,
            check,
        }))
    }

    fn now(&self) -> Time {
        super::msg::convert::time_from_ros1(rosrust::now())
    }

    fn use_sim_time(&self) -> bool {
        self.use_sim_time
    }

    /// Logs through rosrust: console plus /rosout (rosgraph_msgs/Log levels 1, 2, 4, 8, 16).
    fn log(&self, level: LogLevel, msg: &str, loc: &Location) {
        log(level, msg, loc)
    }

    fn ok(&self) -> bool {
        rosrust::is_ok()
    }

    fn shutdown(&self) {
        rosrust::shutdown()
    }

    /// Deletes the written-back values that were not given at start: rosrun and roslaunch
    /// do not clear a node's private namespace, so the next start would read them as
    /// overrides. A failure only warns: the node is exiting anyway.
    fn close(&self) {
        let declared = self.declared.lock().unwrap_or_else(|e| e.into_inner());
        for name in declared.iter().filter(|d| !self.given.contains(d)) {
            let key = format!("~{name}");
            let deleted = rosrust::param(&key).map(|p| p.delete());
            if let Some(Err(e)) = deleted {
                log(
                    LogLevel::Warn,
                    &format!("cannot delete parameter {key}: {e}"),
                    Location::caller(),
                );
            }
        }
    }
}

/// A JSON value as XML-RPC holds it: integers as XML-RPC's 32-bit `int` where they fit
/// (rosrust writes a u64 as a string, which `rosparam get` shows quoted).
struct XmlRpc<'a>(&'a Value);

impl serde::Serialize for XmlRpc<'_> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::{SerializeMap, SerializeSeq};
        match self.0 {
            Value::Number(n) => match n.as_i64().and_then(|i| i32::try_from(i).ok()) {
                Some(i) => s.serialize_i32(i),
                None => n.serialize(s),
            },
            Value::Array(a) => {
                let mut seq = s.serialize_seq(Some(a.len()))?;
                for v in a {
                    seq.serialize_element(&XmlRpc(v))?;
                }
                seq.end()
            }
            Value::Object(m) => {
                let mut map = s.serialize_map(Some(m.len()))?;
                for (k, v) in m {
                    map.serialize_entry(k, &XmlRpc(v))?;
                }
                map.end()
            }
            other => other.serialize(s),
        }
    }
}

/// A live group read from the parameter server at each poll (what `rosparam set` changes).
struct ServerSource {
    prefix: String,
    last: Value,
    /// The last value refused, so that it is logged once.
    refused: Option<Value>,
    check: Check,
}

impl LiveSource for ServerSource {
    fn poll(&mut self, caller: &'static Location<'static>) -> Option<Value> {
        let prefix = &self.prefix;
        let read = read_param(prefix).ok().flatten()?;
        let mut candidate = self.last.clone();
        for (name, _) in leaves(prefix, &self.last) {
            let path = relative(prefix, &name).unwrap_or_default();
            if let Some(v) = get_leaf(&read, path) {
                set_leaf(&mut candidate, path, v.clone());
            }
        }
        if candidate == self.last {
            return None;
        }
        if let Err(m) = (self.check)(&candidate) {
            if self.refused.as_ref() != Some(&candidate) {
                log(
                    LogLevel::Error,
                    &format!("parameter ~{prefix} = {candidate} refused: {m}"),
                    caller,
                );
                self.refused = Some(candidate);
            }
            return None;
        }
        self.last = candidate.clone();
        self.refused = None;
        Some(candidate)
    }
}

/// The process node's private parameter `name` (`~name`, dots as slashes), None when unset.
fn read_param(name: &str) -> Result<Option<Value>, RosError> {
    let key = format!("~{}", name.replace('.', "/"));
    let p = rosrust::param(&key).ok_or_else(|| RosError::Param {
        name: name.to_string(),
        msg: "not a valid ROS 1 parameter name".into(),
    })?;
    if !p
        .exists()
        .map_err(|e| err(&format!("parameter {key}"), e))?
    {
        return Ok(None);
    }
    p.get::<Value>()
        .map(Some)
        .map_err(|e| err(&format!("parameter {key}"), e))
}

/// ROS 2's private-name spelling `~/x` is `~x` on ROS 1.
fn ros1_topic(topic: &str) -> String {
    match topic.strip_prefix("~/") {
        Some(rest) => format!("~{rest}"),
        None => topic.to_string(),
    }
}

/// Logs through rosrust: console plus /rosout (rosgraph_msgs/Log levels 1, 2, 4, 8, 16).
fn log(level: LogLevel, msg: &str, loc: &Location) {
    let l = match level {
        LogLevel::Debug => 1,
        LogLevel::Info => 2,
        LogLevel::Warn => 4,
        LogLevel::Error => 8,
        LogLevel::Fatal => 16,
    };
    rosrust::log(l, msg.to_string(), loc.file(), loc.line());
}
