//! Bags: recording ROS 2 topics into rosbag2 bags (MCAP storage), and reading both rosbag2
//! MCAP bags and ROS 1 bags back, for `radae-nav record` and `radae-nav replay`.
//!
//! - [`rosbag2`]: the bag directory writer (DIR/DIR_0.mcap + metadata.yaml) in the form
//!   `ros2 bag record` and PyPI `rosbags` produce.
//! - [`record`]: the DDS recorder: raw CDR pass-through of every discovered ROS topic.
//! - [`ros1bag`]: ROS 1 bags (format 2.0; uncompressed, bz2 and lz4 chunks).
//! - [`reader`]: one message stream over either kind of bag.

pub mod reader;
pub mod record;
pub mod ros1bag;
pub mod rosbag2;

/// What can go wrong with a bag.
#[derive(Debug, thiserror::Error)]
pub enum BagError {
    /// Reading or writing a file failed.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// The MCAP library refused a record.
    #[error("MCAP: {0}")]
    Mcap(String),
    /// The bag is not in a form this reader understands.
    #[error("{0}")]
    Format(String),
    /// DDS (RustDDS / ros2-client) failed.
    #[error("DDS: {0}")]
    Dds(String),
}

impl BagError {
    /// An I/O error on `path`.
    pub fn io(path: &std::path::Path, source: std::io::Error) -> Self {
        BagError::Io {
            path: path.display().to_string(),
            source,
        }
    }
}

impl From<mcap::McapError> for BagError {
    fn from(e: mcap::McapError) -> Self {
        BagError::Mcap(e.to_string())
    }
}

/// The ROS 2 type name (`pkg/msg/Name`) of a DDS type name (`pkg::msg::dds_::Name_`), or
/// None when it is not a ROS type.
///
/// ```
/// use radae_nav::bag::ros2_type_from_dds;
/// assert_eq!(ros2_type_from_dds("sensor_msgs::msg::dds_::Image_").as_deref(), Some("sensor_msgs/msg/Image"));
/// assert_eq!(ros2_type_from_dds("Image"), None);
/// ```
pub fn ros2_type_from_dds(dds: &str) -> Option<String> {
    let parts: Vec<&str> = dds.split("::").collect();
    match parts.as_slice() {
        [pkg, kind, "dds_", name] if name.ends_with('_') && name.len() > 1 => {
            Some(format!("{pkg}/{kind}/{}", &name[..name.len() - 1]))
        }
        _ => None,
    }
}

/// `pkg/Name` (ROS 1 and [`crate::ros::Message::TYPE_NAME`]) from `pkg/msg/Name` (ROS 2), or
/// the name unchanged when it has no `msg` part.
pub fn short_type(ros2: &str) -> String {
    match ros2.split('/').collect::<Vec<_>>().as_slice() {
        [pkg, "msg", name] => format!("{pkg}/{name}"),
        _ => ros2.to_string(),
    }
}

/// `pkg/msg/Name` from `pkg/Name` (or unchanged when already in that form).
pub fn long_type(short: &str) -> String {
    match short.split('/').collect::<Vec<_>>().as_slice() {
        [pkg, name] => format!("{pkg}/msg/{name}"),
        _ => short.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn type_names_convert() {
        assert_eq!(short_type("radae_nav/msg/NavAction"), "radae_nav/NavAction");
        assert_eq!(long_type("radae_nav/NavAction"), "radae_nav/msg/NavAction");
        assert_eq!(long_type("a/msg/B"), "a/msg/B");
        assert_eq!(
            ros2_type_from_dds("rcl_interfaces::msg::dds_::Log_").as_deref(),
            Some("rcl_interfaces/msg/Log")
        );
        assert_eq!(ros2_type_from_dds("DCPSParticipant"), None);
    }
}
