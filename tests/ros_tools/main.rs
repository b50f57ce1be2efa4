//! Our messages, parameters, launch files and streams as other ROS tools use them: `ros2`
//! CLI and rclpy over the colcon install tree, `ros2 param`, `ros2 launch`, rostopic and rosmsg,
//! clock checks, bad input and bad parameters.

#[path = "../support/mod.rs"]
mod support;

mod clock_mismatch;
mod launch_configs;
mod msgs;
mod nodes_bad_params;
mod nodes_input;
mod params_cli;
mod ros2_launch;
