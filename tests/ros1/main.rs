//! The nodes on ROS 1 against Debian's roscore, rostopic, rosbag, roslaunch, rospy and
//! message_generation: md5 sums, pub/sub, the navigation loop, the drivers' nodes, robot.launch
//! and an external simulator.

#[path = "../support/mod.rs"]
mod support;

mod camera_node;
mod ext_sim;
mod hokuyo_node;
mod md5;
mod nodes;
mod pubsub;
mod robot_launch;
