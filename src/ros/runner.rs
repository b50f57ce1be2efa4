//! The one lifecycle every node follows, after copper-rs's tasks: a [`NodeTask`] is made from
//! its parameters ([`NodeTask::new`]), started once, ticked until shutdown and stopped. The
//! runner ([`run`]) owns what every node shares: starting the middleware, the loop, SIGINT,
//! the /diagnostics timer, the counters of dropped input ([`Context::dropped`]) and the exit
//! code (0 after a clean shutdown, 2 for a bad parameter, 1 for a ROS failure).
//!
//! ```no_run
//! use radae_nav::ros::{runner, Context, Node, NodeFailure, NodeTask};
//! use radae_nav::ros::msg::sensor_msgs::LaserScan;
//! struct Echo(radae_nav::ros::Subscription<LaserScan>);
//! impl NodeTask for Echo {
//!     fn new(node: &Node) -> Result<Self, NodeFailure> {
//!         Ok(Echo(node.subscribe("scan", Default::default())?))
//!     }
//!     fn tick(&mut self, cx: &mut Context) -> Result<(), NodeFailure> {
//!         if let Some(m) = self.0.recv_timeout(std::time::Duration::from_millis(100)) {
//!             cx.node.info(format!("{} beams", m.ranges.len()));
//!         }
//!         Ok(())
//!     }
//! }
//! fn main() {
//!     runner::run::<Echo>("echo")
//! }
//! ```

use super::backend::Qos;
use super::diagnostics::{self, Dropped};
pub use super::error::NodeFailure;
use super::error::RosError;
use super::handles::Publisher;
use super::msg::diagnostic_msgs::{DiagnosticArray, DiagnosticStatus, KeyValue};
use super::node::Node;
use std::time::{Duration, Instant};

/// What the runner lends a task while it runs.
pub struct Context {
    /// The node the task runs on.
    pub node: Node,
    /// Input the task dropped, by cause; its status reads them back.
    pub dropped: Dropped,
    diagnostics: Publisher<DiagnosticArray>,
    /// Parameters given to the node that it does not read (named in its status).
    unknown_params: Vec<String>,
}

impl Context {
    /// Publishes `msg` on /diagnostics beside the runner's periodic status (statuses a task
    /// sends on its own clock, such as the simulator's ground truth).
    pub fn publish_diagnostics(&self, msg: DiagnosticArray) -> Result<(), RosError> {
        self.diagnostics.publish(msg)
    }
}

/// One node: its configuration and handles, what it does each pass of the loop, and what it
/// reports. Only [`NodeTask::new`] and [`NodeTask::tick`] are required.
pub trait NodeTask: Sized {
    /// Reads the parameters, advertises and subscribes; nothing moves yet. A parameter that
    /// is unusable is a [`NodeFailure::Config`] naming it.
    fn new(node: &Node) -> Result<Self, NodeFailure>;

    /// Once, before the first tick: initial state to publish, peers to wait for.
    fn start(&mut self, _cx: &mut Context) -> Result<(), NodeFailure> {
        Ok(())
    }

    /// One pass of the loop. It waits for input at most a short while (tens of
    /// milliseconds, or one sensor period) so that shutdown and diagnostics stay prompt.
    fn tick(&mut self, cx: &mut Context) -> Result<(), NodeFailure>;

    /// How often [`NodeTask::status`] is published; one second unless the task says.
    fn diagnostics_period(&self) -> Duration {
        Duration::from_secs(1)
    }

    /// The task's health for /diagnostics, asked once per diagnostics period (the first
    /// time at start); None publishes nothing.
    fn status(&self, _cx: &Context) -> Option<DiagnosticStatus> {
        None
    }

    /// After the loop, also after a failed tick: leave the robot or device safe, save state.
    fn stop(&mut self, _cx: &mut Context) {}
}

/// Starts node `name` on the middleware chosen at run time, runs task `T` on it until
/// shutdown (SIGINT, SIGTERM, `rosnode kill`) and exits: 0 after a clean shutdown, 2 for a
/// bad parameter, 1 for a ROS failure (each logged first).
pub fn run<T: NodeTask>(name: &str) -> ! {
    let node = match Node::init(name) {
        Ok(n) => n,
        Err(e) => {
            eprintln!("{name}: {e}");
            std::process::exit(1);
        }
    };
    let code = match drive::<T>(&node) {
        Ok(()) => 0,
        Err(NodeFailure::Config(m)) => {
            node.error(format!("bad parameter: {m}"));
            2
        }
        Err(NodeFailure::Ros(e)) => {
            node.error(format!("{e}"));
            1
        }
    };
    node.close();
    std::process::exit(code);
}

/// The lifecycle of one task on `node`.
fn drive<T: NodeTask>(node: &Node) -> Result<(), NodeFailure> {
    let mut task = T::new(node)?;
    // A misspelt override would otherwise leave its default in effect without a word.
    let unknown_params = node.unknown_params();
    if !unknown_params.is_empty() {
        node.warn(format!(
            "unknown parameter(s) ignored: {} (`ros2 param list` / `rosparam list` shows \
             the node's own)",
            unknown_params.join(", ")
        ));
    }
    let diagnostics = node.publisher::<DiagnosticArray>("/diagnostics", Qos::default())?;
    let mut cx = Context {
        node: node.clone(),
        dropped: Dropped::default(),
        diagnostics,
        unknown_params,
    };
    let result = task.start(&mut cx).and_then(|()| ticks(&mut task, &mut cx));
    task.stop(&mut cx);
    result
}

/// Ticks `task` until shutdown, publishing its status every diagnostics period.
fn ticks<T: NodeTask>(task: &mut T, cx: &mut Context) -> Result<(), NodeFailure> {
    let period = task.diagnostics_period();
    let mut next = Instant::now();
    while cx.node.ok() {
        task.tick(cx)?;
        let now = Instant::now();
        if now < next {
            continue;
        }
        if let Some(mut status) = task.status(cx) {
            if !cx.unknown_params.is_empty() {
                status.values.push(KeyValue {
                    key: "unknown_parameters".into(),
                    value: cx.unknown_params.join(", "),
                });
            }
            let msg = diagnostics::array(cx.node.now(), vec![status]);
            if let Err(e) = cx.publish_diagnostics(msg) {
                cx.node.warn(format!("{e}"));
            }
        }
        next += period;
        if next < now {
            next = now + period;
        }
    }
    Ok(())
}

/// Logs a publish failure that the node rides out, sparsely: the 1st, 2nd, 4th, 8th...
/// (`count` is the node's running total).
pub fn warn_sparsely(node: &Node, count: &mut u64, e: &RosError) {
    *count += 1;
    if count.is_power_of_two() {
        node.warn(format!("{e} ({count} so far)"));
    }
}
