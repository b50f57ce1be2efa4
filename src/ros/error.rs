//! What can go wrong talking to ROS.

/// What can go wrong talking to ROS.
#[derive(Debug, thiserror::Error)]
pub enum RosError {
    /// Bad command line, environment or configuration.
    #[error("configuration: {0}")]
    Config(String),
    /// A rosrust call failed.
    #[error("ROS 1: {0}")]
    Ros1(String),
    /// A ros2-client call failed.
    #[error("ROS 2: {0}")]
    Ros2(String),
    /// A parameter exists but cannot be read as asked.
    #[error("parameter {name}: {msg}")]
    Param {
        /// The parameter's name as the node asked for it.
        name: String,
        /// What was wrong.
        msg: String,
    },
}

/// Why a node could not run.
#[derive(Debug)]
pub enum NodeFailure {
    /// A parameter has the wrong type or fails validation (exit code 2).
    Config(String),
    /// Advertising, subscribing or publishing failed (exit code 1).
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
