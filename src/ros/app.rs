//! The `main` every driver node shares: start the node, run it, report why it stopped.

use super::error::RosError;
use super::node::Node;

/// Why a node could not run.
#[derive(Debug)]
pub enum NodeFailure {
    /// A parameter has the wrong type or fails validation (exit code 2).
    Config(String),
    /// Advertising or subscribing failed (exit code 1).
    Ros(RosError),
}

impl From<RosError> for NodeFailure {
    fn from(e: RosError) -> Self {
        match e {
            RosError::Param { .. } => NodeFailure::Config(e.to_string()),
            other => NodeFailure::Ros(other),
        }
    }
}

/// Starts node `name` on the middleware chosen at run time, runs `run`, logs a failure
/// and exits: 0 when `run` returns, 2 for a bad parameter, 1 for a ROS failure.
pub fn run_node(name: &str, run: impl FnOnce(&Node) -> Result<(), NodeFailure>) -> ! {
    let node = match Node::init(name) {
        Ok(n) => n,
        Err(e) => {
            eprintln!("{name}: {e}");
            std::process::exit(1);
        }
    };
    let code = match run(&node) {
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
    std::process::exit(code);
}
