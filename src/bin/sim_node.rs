//! `sim_node`: the embedded simulator ([`radae_nav::sim::Simulator`]) as a ROS node, standing
//! in for the robot, its camera and its Hokuyo.
//!
//! Publishes `scan` (sensor_msgs/LaserScan, every step), `odom` (nav_msgs/Odometry),
//! `/tf` (odom -> base_link), `/tf_static` (base_link -> laser, base_link -> camera),
//! `camera/image_raw` and `camera/camera_info` (at `camera_rate`), `/clock` (with
//! `publish_clock`), and `/diagnostics`: the ground truth (contacts, clearance, pose) once a
//! simulated second and the simulator's status (step, sim time, messages dropped, unknown
//! parameters) once a wall second.
//! Subscribes `cmd_vel` (geometry_msgs/Twist).
//!
//! Parameters: `world` (built-in name or JSON file), `start` (0-based start location),
//! `seed`, `rate` (Hz, physics and laser; 40), `camera_rate` (Hz; 10), `image_width`,
//! `image_height` (640x480), `encoding` (rgb8 | bgr8), `sim_speed` (sim seconds per wall
//! second), `publish_clock` (true), `lockstep` (wait for the cmd_vel answering each scan, up
//! to `lockstep_timeout` wall seconds: reproducible runs on a loaded machine).
//!
//! The node is [`radae_nav::ros::nodes::sim::SimNode`], run by the shared runner: exit 0
//! after a clean shutdown, 2 for a bad parameter, 1 for a ROS failure.

use radae_nav::ros::nodes::sim::SimNode;
use radae_nav::ros::runner;

fn main() {
    runner::run::<SimNode>("sim_node")
}
