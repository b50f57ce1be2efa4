//! Bags: recording ROS 2 topics into rosbag2 bags (MCAP storage), and reading both rosbag2
//! MCAP bags and ROS 1 bags back, for `radae-nav record` and `radae-nav replay`.
//!
//! - [`rosbag2`]: the bag directory writer (DIR/DIR_0.mcap + metadata.yaml) in the form
//!   `ros2 bag record` and PyPI `rosbags` produce.
//! - [`record`]: the DDS recorder: raw CDR pass-through of every discovered ROS topic.
//! - [`ros1bag`]: ROS 1 bags (format 2.0; uncompressed, bz2 and lz4 chunks).
//! - [`reader`]: one message stream over either kind of bag.
//! - [`error`]: [`BagError`], what can go wrong with a bag.
//! - [`type_names`]: ROS type names in their DDS, ROS 1 and ROS 2 spellings.

pub mod error;
pub mod reader;
pub mod record;
pub mod ros1bag;
pub mod rosbag2;
pub mod type_names;

pub use error::BagError;
pub use type_names::{long_type, ros2_type_from_dds, short_type};
