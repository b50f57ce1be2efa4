//! ROS adapters: the package's messages for ROS 1 and ROS 2, conversions to the core types,
//! and a small middleware-neutral node layer with a rosrust (ROS 1) and a ros2-client (ROS 2)
//! backend, both compiled in and chosen at run time.
//!
//! - [`msg`]: every message type, generated at build time from msg/ and msg_defs/.
//! - [`convert`]: core types ([`crate::sensors`], [`crate::geometry`]) to and from messages.
//! - [`nav`]: the package's own messages from the navigation loop's values.
//! - [`Node`]: publishers, subscriptions, parameters, time and logging on either middleware;
//!   [`LiveParams`]: parameters applied while the node runs.
//! - [`args`]: choosing the middleware and reading ROS 2 `--ros-args`.

mod app;
pub mod args;
pub mod convert;
mod live;
pub mod msg;
pub mod nav;
mod node;
mod ros1;
mod ros2;
mod ros2_params;

pub use app::{run_node, NodeFailure};
pub use args::{strip_ros_args, Backend};
pub use live::LiveParams;
pub use msg::Message;
pub use node::{LogLevel, Node, Publisher, Qos, Subscription};
/// The ROS 2 context (DDS participant) nodes use, for tools that talk DDS directly (the bag
/// recorder): ROS_DOMAIN_ID and ROS_LOCALHOST_ONLY apply.
pub(crate) use ros2::context as ros2_context;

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
