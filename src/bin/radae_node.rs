//! `radae_node`: the learner and decision maker of the navigation loop (Algorithm 1) as a
//! ROS node: [`radae_nav::nav::episode::EpisodeLoop`] fed by topics. safety_node executes
//! the moves it asks for.
//!
//! Subscribes: `camera/image_raw` (sensor_msgs/Image: rgb8, bgr8, rgba8, bgra8, mono8),
//! `radae/move_status` (radae_nav/MoveStatus), `radae/bump` (radae_nav/BumpEvent),
//! `radae/move_labels` (radae_nav/MoveLabels, the laser's verdict on every move; used with
//! `supervision` = laser).
//! Publishes: `radae/move_command` (radae_nav/MoveCommand), `radae/action`
//! (radae_nav/NavAction), `radae/status` (radae_nav/NetworkStatus, latched),
//! `radae/episode` (radae_nav/EpisodeResult), `/diagnostics` (dropped input; ERROR naming
//! `use_sim_time` while frame stamps disagree with the ROS clock).
//!
//! Parameters: `method` (dense, the default, | paper: [`radae_nav::method`]), `model`
//! (radae | sdae | lr), `layers` (1 to 6; 3), `seed`, `checkpoint` (file; empty: none), `checkpoint_period`
//! (episodes), `frame_rate` (Hz of the frames kept; 10), `paused` (true holds the robot),
//! and the fields of [`radae_nav::nav::NavConfig`] over the method's (`batch_size`,
//! `trap_bumps`, `selection.mu1`, `selection.mu2`, `selection_mode` eq5 | greedy,
//! `supervision` bump | laser, `escape`).
//!
//! Set while it runs (`rosparam set` on ROS 1, `ros2 param set` on ROS 2), applied before the
//! next move: `paused`, `selection.mu1` and `selection.mu2` (eq. 5's thresholds; a pair with
//! mu1 above mu2 or outside [0, 1] is refused). The others are read at start.
//!
//! The node is [`radae_nav::ros::nodes::radae::RadaeNode`], run by the shared runner: exit
//! 0 after a clean shutdown, 2 for a bad parameter, 1 for a ROS failure.

use radae_nav::ros::nodes::radae::RadaeNode;
use radae_nav::ros::runner;

fn main() {
    runner::run::<RadaeNode>("radae_node")
}
