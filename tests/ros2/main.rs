//! The nodes on ROS 2 against independent DDS peers (PyPI cyclonedds) and the genuine Jazzy
//! rclpy, each in a network namespace of its own: CDR, pub/sub, the navigation loop, run-time
//! parameters in each rmw mapping, the drivers' nodes, an external simulator and QoS.

#[path = "../support/mod.rs"]
mod support;

mod camera_node;
mod cdr;
mod ext_sim;
mod hokuyo_node;
mod nodes;
mod nodes_params;
mod params_rmw;
mod pubsub;
mod qos_rclpy;
