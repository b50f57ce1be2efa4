//! ROS adapters: the package's messages for ROS 1 and ROS 2, conversions to the core types,
//! and a small middleware-neutral node layer with a rosrust (ROS 1) and a ros2-client (ROS 2)
//! backend, both compiled in and chosen at run time.
//!
//! - [`msg`]: every message type, generated at build time from msg/ and msg_defs/.
//! - [`convert`]: core types ([`crate::sensors`], [`crate::geometry`]) to and from messages.
//! - [`nav`]: the package's own messages from the navigation loop's values.
//! - [`Node`]: publishers, subscriptions, parameters, time and logging on either middleware
//!   (`node.rs`, over the `Middleware` trait of `backend.rs` that `ros1.rs` and `ros2.rs`
//!   implement); [`LiveParams`]: parameters applied while the node runs.
//! - [`runner`]: the one lifecycle every node follows ([`NodeTask`]) and the loop that runs
//!   it; [`diagnostics`]: /diagnostics statuses and the counters of dropped input.
//! - [`params`]: the description of every parameter a node declares.
//! - [`args`]: choosing the middleware and reading ROS 2 `--ros-args`.

pub mod args;
mod backend;
pub mod convert;
pub mod diagnostics;
mod error;
mod handles;
mod live;
pub mod msg;
pub mod nav;
mod node;
pub mod nodes;
pub mod params;
mod ros1;
mod ros2;
mod ros2_params;
pub mod runner;

pub use args::{strip_ros_args, Backend};
pub use backend::{LogLevel, Qos};
pub use diagnostics::{Dropped, Level, StatusBuilder};
pub use error::RosError;
pub use handles::{Publisher, Subscription};
pub use live::LiveParams;
pub use msg::Message;
pub use node::Node;
/// The ROS 2 context (DDS participant) nodes use, for tools that talk DDS directly (the bag
/// recorder): ROS_DOMAIN_ID and ROS_LOCALHOST_ONLY apply.
pub(crate) use ros2::context as ros2_context;
pub use runner::{Context, NodeFailure, NodeTask};
