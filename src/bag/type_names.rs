//! ROS type names in their three spellings: DDS (`pkg::msg::dds_::Name_`), ROS 2
//! (`pkg/msg/Name`) and ROS 1 (`pkg/Name`).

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
