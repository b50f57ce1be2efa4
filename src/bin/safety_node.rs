//! `safety_node`: the laser used as a bump sensor, the discrete moves and the reverse to the
//! last safe pose, as a ROS node ([`radae_nav::safety::SafetyLayer`] on topics). The only
//! publisher of cmd_vel.
//!
//! Subscribes: `scan` (sensor_msgs/LaserScan), `odom` (nav_msgs/Odometry),
//! `radae/move_command` (radae_nav/MoveCommand), `cmd_vel_teleop` (geometry_msgs/Twist,
//! optional). Publishes: `cmd_vel` (geometry_msgs/Twist), `radae/bump`
//! (radae_nav/BumpEvent), `radae/move_status` (radae_nav/MoveStatus), `radae/move_labels`
//! (radae_nav/MoveLabels: the laser's verdict on every move, after every scan),
//! `/diagnostics` (ERROR naming `use_sim_time` while scan stamps disagree with the ROS
//! clock: [`radae_nav::safety::clock`]).
//! Parameters: every field of [`radae_nav::safety::SafetyConfig`] by name (e.g.
//! `stop_distance`, `straight_sector.min`), `recovery_angle` (rad), `diagnostics_period` (s).
//!
//! The node is [`radae_nav::ros::nodes::safety::SafetyNode`], run by the shared runner: exit
//! 0 after a clean shutdown, 2 for a bad parameter, 1 for a ROS failure.

use radae_nav::ros::nodes::safety::SafetyNode;
use radae_nav::ros::runner;

fn main() {
    runner::run::<SafetyNode>("safety_node")
}
