//! `hokuyo_node`: a Hokuyo laser (SCIP 2.0, serial or Ethernet) as a ROS 1 or ROS 2 node, a
//! thin layer over [`radae_nav::scip::Driver`].
//!
//! ```text
//! ROS_VERSION=1 hokuyo_node _ip_address:=192.168.0.10 _laser_frame_id:=laser
//! hokuyo_node --ros-version 2 --ros-args -p serial_port:=/dev/ttyACM0
//! ```
//!
//! Parameters (private `~name` on ROS 1, `-p name:=value` on ROS 2), named and defaulted as
//! urg_node's: `serial_port` (/dev/ttyACM0), `serial_baud` (115200), `ip_address` (empty:
//! serial), `ip_port` (10940), `laser_frame_id` (laser), `angle_min` (-pi, clamped to the
//! device), `angle_max` (pi), `publish_intensity` (false), `skip` (0), `cluster` (1),
//! `calibrate_time` (false), `error_limit` (4). Ours: `scan_timeout` (1.0 s without a valid
//! scan reconnects) and `diagnostics_period` (1.0 s).
//!
//! Topics: `scan` (sensor_msgs/LaserScan in `laser_frame_id`, ranges in metres, stamped with
//! the device time mapped to host wall-clock time, see [`radae_nav::scip::clock`]) and
//! `/diagnostics` (diagnostic_msgs/DiagnosticArray, one status: connection state, scan
//! rate, corrupted / dropped / error counts, device identity from VV and PP).
//!
//! Device errors never end the node: the driver reconnects with backoff and streaming
//! resumes. Only a bad parameter (exit 2) or a ROS failure at start-up (exit 1) ends it.
//! The driver runs on its own thread so diagnostics keep their period even while a
//! reconnection blocks.
//!
//! The node is [`radae_nav::ros::nodes::hokuyo::HokuyoNode`], run by the shared runner.

use radae_nav::ros::nodes::hokuyo::HokuyoNode;
use radae_nav::ros::runner;

fn main() {
    runner::run::<HokuyoNode>("hokuyo_node")
}
