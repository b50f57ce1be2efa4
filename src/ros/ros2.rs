//! The ROS 2 backend: ros2-client over RustDDS (no C libraries). A spinner thread runs
//! discovery (ros_discovery_info included) and the /clock subscription behind simulated time;
//! a thread of [`ros2_params`] serves the parameter services in the rmw's mapping; each
//! subscription gets a receive thread feeding its queue.

use super::args::{fully_qualified, parse_ros2_args, Ros2Args};
use super::backend::{LogLevel, Middleware, Qos};
use super::error::RosError;
use super::handles::{Publisher, Queue, RawPublisher, Subscription};
use super::live::{leaves, registry_source, Check, LiveRegistry, LiveSource};
use super::msg::builtin_interfaces::Time;
use super::msg::Message;
use super::params::{ParamSpec, Range};
use super::ros2_params;
use futures::{FutureExt, StreamExt};
use ros2_client::dds::rustdds::DomainParticipantBuilder;
use ros2_client::dds::{Context, ContextOptions, NodeLoggingHandle, RosoutRaw};
use ros2_client::log::LogLevel as Ros2Level;
use ros2_client::parameters::{NumericRange, ParameterDescriptor, ParameterValue};
use ros2_client::qos::{Durability, History, QosProfile, Reliability, WhenFull};
use ros2_client::{MessageTypeName, Name, NodeName, NodeOptions};
use serde_json::Value;
use std::collections::BTreeMap;
use std::net::Ipv4Addr;
use std::panic::Location;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, OnceLock};

/// Set by SIGINT/SIGTERM: one handler per process, as there is one node per executable.
static SHUTDOWN: OnceLock<Arc<AtomicBool>> = OnceLock::new();

fn shutdown_flag() -> Arc<AtomicBool> {
    SHUTDOWN
        .get_or_init(|| {
            let flag = Arc::new(AtomicBool::new(false));
            let f = flag.clone();
            // Fails only if another handler is installed (e.g. by the embedding program);
            // then shutdown() is the way to stop.
            let _ = ctrlc::set_handler(move || f.store(true, Ordering::SeqCst));
            flag
        })
        .clone()
}

fn err(what: &str, e: impl std::fmt::Debug) -> RosError {
    RosError::Ros2(format!("{what}: {e:?}"))
}

/// A ros2-client node with its spinner, parameter services and /clock follower.
pub(crate) struct Ros2Node {
    node: Arc<Mutex<ros2_client::dds::Node>>,
    logger: NodeLoggingHandle,
    fq_name: String,
    namespace: String,
    remaps: Vec<(String, String)>,
    min_level: LogLevel,
    shutdown: Arc<AtomicBool>,
    /// The parameters settable while the node runs, behind the parameter services.
    live: Arc<LiveRegistry>,
    /// The parameters the node declared, with their descriptions.
    declared: Declared,
    /// The names given on the command line and in params files.
    overrides: Vec<String>,
    /// Latest /clock time when `use_sim_time` was set at start, else None (wall clock).
    sim_clock: Option<Arc<Mutex<Time>>>,
    // Keeps the /clock subscription's receive thread alive.
    _clock_sub: Option<Subscription<super::msg::rosgraph_msgs::Clock>>,
    // Kept so the DDS participant outlives every node entity.
    _context: Context,
}

/// A ros2-client publisher plus the node it needs for matching counts.
struct Ros2Publisher<M: Message> {
    publisher: ros2_client::dds::Publisher<M>,
    node: Arc<Mutex<ros2_client::dds::Node>>,
    /// Messages that found the reliable send window full (see [`Qos::drop_when_full`]).
    dropped: AtomicU64,
}

impl<M: Message> RawPublisher<M> for Ros2Publisher<M> {
    fn publish(&self, msg: M, topic: &str) -> Result<(), RosError> {
        match self.publisher.publish(msg) {
            Ok(()) => Ok(()),
            // A subscriber that stopped acknowledging must not stop the node: the message
            // is lost for everyone, as a best-effort one would be, and counted.
            Err(ros2_client::WriteError::WouldBlock { .. }) => {
                self.dropped.fetch_add(1, Ordering::Relaxed);
                Ok(())
            }
            Err(e) => Err(err(&format!("publish on {topic}"), e)),
        }
    }

    fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }

    fn subscriber_count(&self) -> usize {
        let node = self.node.lock().unwrap_or_else(|e| e.into_inner());
        self.publisher.get_subscription_count(&node)
    }
}

/// ROS 2 name resolution: absolute names stay, `~/x` lives under the node (`fq_name`),
/// relative names in `namespace`; the first remap rule whose resolved `from` equals the
/// resolved name replaces it.
pub(crate) fn resolve_topic(
    namespace: &str,
    fq_name: &str,
    remaps: &[(String, String)],
    topic: &str,
) -> String {
    let absolute = |t: &str| -> String {
        if t.starts_with('/') {
            t.to_string()
        } else if let Some(rest) = t.strip_prefix("~/") {
            format!("{fq_name}/{rest}")
        } else if namespace == "/" {
            format!("/{t}")
        } else {
            format!("{namespace}/{t}")
        }
    };
    let resolved = absolute(topic);
    remaps
        .iter()
        .find(|(from, _)| absolute(from) == resolved)
        .map(|(_, to)| absolute(to))
        .unwrap_or(resolved)
}

/// The declared parameters' descriptions, shared with the describe service.
type Declared = Arc<Mutex<BTreeMap<String, ParamSpec>>>;

/// What `ros2 param describe` says of `name` (now `value`): the node's description and
/// range for a declared parameter, read-only unless a live group covers it.
fn descriptor(
    name: &str,
    value: &ParameterValue,
    spec: Option<&ParamSpec>,
    live: bool,
) -> ParameterDescriptor {
    let range = match (spec.map(|s| s.range), value) {
        (Some(Range::Float(from_value, to_value)), ParameterValue::Double(_)) => {
            NumericRange::FloatingPointRange {
                from_value,
                to_value,
                step: 0.0,
            }
        }
        (Some(Range::Int(from_value, to_value)), ParameterValue::Integer(_)) => {
            NumericRange::IntegerRange {
                from_value,
                to_value,
                step: 0,
            }
        }
        _ => NumericRange::NotSpecified,
    };
    let description = match (name, spec) {
        ("use_sim_time", _) => "Follow /clock (simulated time) instead of the wall clock".into(),
        (_, Some(s)) => s.description.to_string(),
        (_, None) => String::new(),
    };
    let additional_constraints = if live {
        "applied while the node runs".to_string()
    } else {
        "read when the node starts: restart the node to change it".to_string()
    };
    ParameterDescriptor {
        name: name.to_string(),
        param_type: value.to_parameter_type(),
        description,
        additional_constraints,
        read_only: !live,
        dynamic_typing: false,
        range,
    }
}

/// A hook run on each received message (the /clock follower).
type OnMessage<M> = Box<dyn Fn(&M) + Send + 'static>;

/// Stops a subscription's receive thread when dropped.
struct Ros2SubscriptionHandle {
    _stop: futures::channel::oneshot::Sender<()>,
}

/// `Value` (from the command line or a params file) as a ROS 2 parameter value. Arrays must be
/// homogeneous; integers in a float array make it a double array, as in rclpy.
fn to_parameter(name: &str, v: &Value) -> Result<ParameterValue, RosError> {
    let bad = || RosError::Param {
        name: name.to_string(),
        msg: format!("{v} is not a ROS 2 parameter value"),
    };
    Ok(match v {
        Value::Bool(b) => ParameterValue::Boolean(*b),
        Value::Number(n) if n.is_i64() => ParameterValue::Integer(n.as_i64().ok_or_else(bad)?),
        Value::Number(n) => ParameterValue::Double(n.as_f64().ok_or_else(bad)?),
        Value::String(s) => ParameterValue::String(s.clone()),
        Value::Array(a) if a.iter().all(Value::is_boolean) => {
            ParameterValue::BooleanArray(a.iter().filter_map(Value::as_bool).collect())
        }
        Value::Array(a) if a.iter().all(Value::is_i64) => {
            ParameterValue::IntegerArray(a.iter().filter_map(Value::as_i64).collect())
        }
        Value::Array(a) if a.iter().all(Value::is_number) => {
            ParameterValue::DoubleArray(a.iter().filter_map(Value::as_f64).collect())
        }
        Value::Array(a) if a.iter().all(Value::is_string) => ParameterValue::StringArray(
            a.iter()
                .filter_map(|s| s.as_str().map(String::from))
                .collect(),
        ),
        _ => return Err(bad()),
    })
}

fn from_parameter(p: ParameterValue) -> Option<Value> {
    Some(match p {
        ParameterValue::NotSet => return None,
        ParameterValue::Boolean(b) => Value::from(b),
        ParameterValue::Integer(i) => Value::from(i),
        ParameterValue::Double(d) => Value::from(d),
        ParameterValue::String(s) => Value::from(s),
        ParameterValue::ByteArray(a) => Value::from(a),
        ParameterValue::BooleanArray(a) => Value::from(a),
        ParameterValue::IntegerArray(a) => Value::from(a),
        ParameterValue::DoubleArray(a) => Value::from(a),
        ParameterValue::StringArray(a) => Value::from(a),
    })
}

/// The one mapping of our [`Qos`] profiles onto ros2-client's.
fn qos_profile(q: Qos) -> QosProfile {
    let reliability = if q.reliable {
        Reliability::Reliable {
            when_full: if q.drop_when_full {
                WhenFull::Fail
            } else {
                WhenFull::DEFAULT
            },
        }
    } else {
        Reliability::BestEffort
    };
    let durability = if q.latched {
        Durability::TransientLocal
    } else {
        Durability::Volatile
    };
    QosProfile::subscription_default()
        .reliability(reliability)
        .durability(durability)
        .history(History::KeepLast {
            depth: q.depth.max(1),
        })
}

/// The DDS participant: ROS_DOMAIN_ID, and loopback only when ROS_LOCALHOST_ONLY=1 or
/// ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST (both peers must agree, or discovery fails).
pub(crate) fn context() -> Result<Context, RosError> {
    let domain: u16 = match std::env::var("ROS_DOMAIN_ID") {
        Ok(d) if !d.trim().is_empty() => d
            .trim()
            .parse()
            .map_err(|_| RosError::Config(format!("ROS_DOMAIN_ID `{d}` is not a number")))?,
        _ => 0,
    };
    let localhost = std::env::var("ROS_LOCALHOST_ONLY").is_ok_and(|v| v == "1")
        || std::env::var("ROS_AUTOMATIC_DISCOVERY_RANGE").is_ok_and(|v| v == "LOCALHOST");
    if localhost {
        let dp = DomainParticipantBuilder::new(domain)
            .with_only_networks([Ipv4Addr::LOCALHOST])
            .build()
            .map_err(|e| err("DDS participant", e))?;
        Context::from_domain_participant(dp).map_err(|e| err("ROS 2 context", e))
    } else {
        Context::with_options(ContextOptions::new().domain_id(domain))
            .map_err(|e| err("ROS 2 context", e))
    }
}

/// The minimum level `--ros-args --log-level` asks for (info when not given).
fn min_log_level(given: Option<&str>) -> Result<LogLevel, RosError> {
    match given.map(str::to_ascii_lowercase).as_deref() {
        None | Some("info") => Ok(LogLevel::Info),
        Some("debug") => Ok(LogLevel::Debug),
        Some("warn") => Ok(LogLevel::Warn),
        Some("error") => Ok(LogLevel::Error),
        Some("fatal") => Ok(LogLevel::Fatal),
        Some(other) => Err(RosError::Config(format!("unknown log level `{other}`"))),
    }
}

impl Ros2Node {
    /// Starts node `name` with the ROS 2 arguments in `args`.
    pub(crate) fn init(name: &str, args: &[String]) -> Result<Self, RosError> {
        let Ros2Args {
            params,
            remaps,
            node_name,
            namespace,
            log_level,
            ..
        } = parse_ros2_args(args, name)?;
        let overrides: Vec<String> = params.iter().map(|(k, _)| k.clone()).collect();
        let base = node_name.unwrap_or_else(|| name.to_string());
        let namespace = namespace.unwrap_or_else(|| "/".to_string());
        let namespace = format!("/{}", namespace.trim_matches('/'));
        let min_level = min_log_level(log_level.as_deref())?;

        // The parameters live in ros2-client's parameter store; the services are ours
        // (ros2_params), in the mapping of RMW_IMPLEMENTATION's rmw. The registry refuses sets
        // of anything but the live parameters, which the node polls and applies.
        let mapping = ros2_params::mapping_from_env()?;
        let live = Arc::new(LiveRegistry::default());
        let l2 = live.clone();
        let validate: ros2_params::Validate = {
            let live = live.clone();
            Arc::new(move |name: &str, value: &ParameterValue| {
                live.validate(name, from_parameter(value.clone()))
            })
        };
        let v1 = validate.clone();
        let mut options = NodeOptions::new()
            // ros2-client's spinner would read /clock typed builtin_interfaces/Time, which
            // no ROS 2 /clock publisher (rosgraph_msgs/Clock) matches, through a reader no
            // node owns in ros_discovery_info: `ros2 topic list -t` showed two types on
            // /clock and `_NODE_NAME_UNKNOWN_` readers. We follow /clock ourselves (below).
            // The option is our patch of ros2-client (patches/ros2-client).
            .sim_clock_subscription(false)
            .enable_rosout(true)
            .start_parameter_services(false)
            .allow_undeclared_parameters(true)
            .parameter_validator(Box::new(move |name, value| v1(name, value)))
            .parameter_set_action(Box::new(move |name, value| {
                l2.applied(name, from_parameter(value.clone()));
                Ok(())
            }));
        // Later entries win: files, then -p, as on the command line.
        let mut merged: Vec<(String, Value)> = Vec::new();
        for (k, v) in params {
            merged.retain(|(n, _)| *n != k);
            merged.push((k, v));
        }
        for (k, v) in &merged {
            options = options.declare_parameter(k, to_parameter(k, v)?);
        }
        let context = context()?;
        let node_name =
            NodeName::new(&namespace, &base).map_err(|e| err(&format!("node name {base}"), e))?;
        let mut node = context
            .new_node(node_name, options)
            .map_err(|e| err(&format!("create node {base}"), e))?;
        let spinner = node.spinner().map_err(|e| err("node spinner", e))?;
        let services = ros2_params::ParameterServices::create(&mut node, mapping)?;
        std::thread::Builder::new()
            .name(format!("ros2-spin-{base}"))
            .spawn(move || {
                if let Err(e) = futures::executor::block_on(spinner.spin()) {
                    eprintln!("[ERROR] ROS 2 spinner stopped: {e:?}");
                }
            })
            .map_err(|e| err("spawn spinner", e))?;
        let logger = node.logging_handle();
        let node = Arc::new(Mutex::new(node));
        let declared: Declared = Arc::default();
        let describe: ros2_params::Describe = {
            let (declared, live) = (declared.clone(), live.clone());
            Arc::new(move |name: &str, value: &ParameterValue| {
                let d = declared.lock().unwrap_or_else(|e| e.into_inner());
                descriptor(name, value, d.get(name), live.covers(name))
            })
        };
        // From here on a set from outside is checked: only the node's own declarations
        // (on this thread, LiveRegistry::declaring) pass unchecked.
        live.mark_declared("use_sim_time");
        live.serve();
        services.spawn(node.clone(), context.clone(), validate, describe)?;
        let mut me = Ros2Node {
            node,
            logger,
            fq_name: fully_qualified(&namespace, &base),
            namespace,
            remaps,
            min_level,
            shutdown: shutdown_flag(),
            live,
            declared,
            overrides,
            sim_clock: None,
            _clock_sub: None,
            _context: context,
        };
        if me.use_sim_time() {
            me.follow_sim_clock()?;
        }
        Ok(me)
    }

    /// ros2-client's own sim time listens to /clock typed builtin_interfaces/Time, which
    /// ROS 2 publishers of rosgraph_msgs/Clock never match (and is off, in `init`): follow
    /// /clock here instead, with rclcpp's ClockQoS (best effort, keep last 1).
    fn follow_sim_clock(&mut self) -> Result<(), RosError> {
        let clock = Arc::new(Mutex::new(Time::default()));
        let c = clock.clone();
        let sub = self.subscribe_with::<super::msg::rosgraph_msgs::Clock>(
            "/clock",
            Qos::sensor_data().with_depth(1),
            Some(Box::new(move |m| {
                *c.lock().unwrap_or_else(|e| e.into_inner()) = m.clock
            })),
        )?;
        self.sim_clock = Some(clock);
        self._clock_sub = Some(sub);
        Ok(())
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, ros2_client::dds::Node> {
        self.node.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// The absolute topic name for `topic`, after remapping.
    pub(crate) fn resolve(&self, topic: &str) -> String {
        resolve_topic(&self.namespace, &self.fq_name, &self.remaps, topic)
    }

    fn topic<M: Message>(
        &self,
        topic: &str,
        qos: &QosProfile,
    ) -> Result<(String, ros2_client::dds::rustdds::Topic), RosError> {
        let resolved = self.resolve(topic);
        let name = Name::parse(&resolved).map_err(|e| err(&format!("topic name {resolved}"), e))?;
        let t = self
            .lock()
            .create_topic(&name, MessageTypeName::new(M::package(), M::name()), qos)
            .map_err(|e| err(&format!("topic {resolved}"), e))?;
        Ok((resolved, t))
    }

    /// Subscribes; `on_msg` sees each message on the receive thread before it is queued.
    fn subscribe_with<M: Message>(
        &self,
        topic: &str,
        qos: Qos,
        on_msg: Option<OnMessage<M>>,
    ) -> Result<Subscription<M>, RosError> {
        let profile = qos_profile(qos);
        let (resolved, t) = self.topic::<M>(topic, &profile)?;
        let sub = self
            .lock()
            .create_subscription::<M>(&t, Some(profile))
            .map_err(|e| err(&format!("subscribe {resolved}"), e))?;
        let queue = Queue::new(qos.depth);
        let q = queue.clone();
        let (stop_tx, stop_rx) = futures::channel::oneshot::channel::<()>();
        std::thread::Builder::new()
            .name(format!("ros2-sub-{resolved}"))
            .spawn(move || {
                futures::executor::block_on(async move {
                    let stream = sub.async_stream();
                    futures::pin_mut!(stream);
                    let mut stop = stop_rx.fuse();
                    loop {
                        futures::select! {
                            m = stream.select_next_some() => match m {
                                Ok((msg, _info)) => {
                                    if let Some(f) = &on_msg {
                                        f(&msg);
                                    }
                                    q.push(msg)
                                }
                                Err(e) => q.error(format!("{e:?}")),
                            },
                            _ = stop => break,
                        }
                    }
                })
            })
            .map_err(|e| err("spawn receive thread", e))?;
        let handle = Ros2SubscriptionHandle { _stop: stop_tx };
        Ok(Subscription::new(resolved, queue, Box::new(handle)))
    }
}

impl Middleware for Ros2Node {
    fn name(&self) -> String {
        self.fq_name.clone()
    }

    fn publisher<M: Message>(&self, topic: &str, qos: Qos) -> Result<Publisher<M>, RosError> {
        let profile = qos_profile(qos);
        let (resolved, t) = self.topic::<M>(topic, &profile)?;
        let publisher = self
            .lock()
            .create_publisher::<M>(&t, Some(profile))
            .map_err(|e| err(&format!("advertise {resolved}"), e))?;
        let raw = Ros2Publisher {
            publisher,
            node: self.node.clone(),
            dropped: AtomicU64::new(0),
        };
        Ok(Publisher::new(resolved, Box::new(raw)))
    }

    fn subscribe<M: Message>(&self, topic: &str, qos: Qos) -> Result<Subscription<M>, RosError> {
        self.subscribe_with(topic, qos, None)
    }

    fn param_value(&self, name: &str) -> Result<Option<Value>, RosError> {
        Ok(self.lock().get_parameter(name).and_then(from_parameter))
    }

    fn declare(&self, name: &str, value: &Value, spec: &ParamSpec) -> Result<(), RosError> {
        let p = to_parameter(name, value)?;
        self.declared
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .insert(name.to_string(), *spec);
        // The value in effect replaces what was given (an integer given for a double is
        // declared as the double the node uses).
        let node = self.lock();
        self.live
            .declaring(name, || node.set_parameter(name, p))
            .map_err(|msg| RosError::Param {
                name: name.to_string(),
                msg,
            })
    }

    fn unknown_params(&self) -> Vec<String> {
        let declared = self.declared.lock().unwrap_or_else(|e| e.into_inner());
        let mut unknown: Vec<String> = self
            .overrides
            .iter()
            .filter(|n| {
                n.as_str() != "use_sim_time" && !declared.contains_key(*n) && !self.live.covers(n)
            })
            .cloned()
            .collect();
        unknown.sort();
        unknown.dedup();
        let node = self.lock();
        for n in &unknown {
            node.undeclare_parameter(n);
        }
        unknown
    }

    fn live(
        &self,
        prefix: &str,
        value: Value,
        check: Check,
    ) -> Result<Box<dyn LiveSource>, RosError> {
        let index = self.live.register(prefix, value.clone(), check);
        for (name, v) in leaves(prefix, &value) {
            let node = self.lock();
            if node.get_parameter(&name).is_none() {
                node.set_parameter(&name, to_parameter(&name, &v)?)
                    .map_err(|m| RosError::Param {
                        name: name.clone(),
                        msg: m,
                    })?;
            }
        }
        Ok(registry_source(self.live.clone(), index))
    }

    fn now(&self) -> Time {
        if let Some(c) = &self.sim_clock {
            return *c.lock().unwrap_or_else(|e| e.into_inner());
        }
        let t = self.lock().time_now();
        let nanos = t.to_nanos();
        Time {
            sec: nanos.div_euclid(1_000_000_000) as i32,
            nanosec: nanos.rem_euclid(1_000_000_000) as u32,
        }
    }

    /// Whether `use_sim_time` is true (checked once at start for the clock source).
    fn use_sim_time(&self) -> bool {
        matches!(
            self.lock().get_parameter("use_sim_time"),
            Some(ParameterValue::Boolean(true))
        )
    }

    /// Console line in rcl's format, then /rosout (rcl_interfaces/Log).
    fn log(&self, level: LogLevel, msg: &str, loc: &Location) {
        if level < self.min_level {
            return;
        }
        let (tag, l) = match level {
            LogLevel::Debug => ("DEBUG", Ros2Level::Debug),
            LogLevel::Info => ("INFO", Ros2Level::Info),
            LogLevel::Warn => ("WARN", Ros2Level::Warn),
            LogLevel::Error => ("ERROR", Ros2Level::Error),
            LogLevel::Fatal => ("FATAL", Ros2Level::Fatal),
        };
        let now = self.now();
        let base = self.fq_name.rsplit('/').next().unwrap_or_default();
        eprintln!("[{tag}] [{}.{:09}] [{base}]: {msg}", now.sec, now.nanosec);
        self.logger.rosout_raw(
            ros2_client::builtin_interfaces::Time::new(now.sec, now.nanosec),
            l,
            base,
            msg,
            loc.file(),
            "",
            loc.line(),
        );
    }

    fn ok(&self) -> bool {
        !self.shutdown.load(Ordering::SeqCst)
    }

    fn shutdown(&self) {
        self.shutdown.store(true, Ordering::SeqCst);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_resolve_like_rcl() {
        let remaps = vec![
            ("scan".to_string(), "base_scan".to_string()),
            ("/odom".to_string(), "~/odom".to_string()),
        ];
        let r = |t| resolve_topic("/robot", "/robot/radae", &remaps, t);
        assert_eq!(r("camera/image_raw"), "/robot/camera/image_raw");
        assert_eq!(r("/clock"), "/clock");
        assert_eq!(r("~/status"), "/robot/radae/status");
        assert_eq!(r("scan"), "/robot/base_scan");
        assert_eq!(r("/robot/scan"), "/robot/base_scan");
        assert_eq!(r("/odom"), "/robot/radae/odom");
        assert_eq!(resolve_topic("/", "/n", &[], "scan"), "/scan");
    }

    #[test]
    fn parameters_map_both_ways() {
        use serde_json::json;
        for v in [
            json!(true),
            json!(3),
            json!(2.5),
            json!("w"),
            json!([1, 2]),
            json!([0.5, 1]),
        ] {
            let p = to_parameter("p", &v).unwrap();
            let back = from_parameter(p).unwrap();
            // Mixed integer/float arrays become double arrays, as in rclpy.
            let want = if v == json!([0.5, 1]) {
                json!([0.5, 1.0])
            } else {
                v
            };
            assert_eq!(back, want);
        }
        assert!(to_parameter("p", &json!({"a": 1})).is_err());
        assert!(to_parameter("p", &json!([1, "x"])).is_err());
    }
}
