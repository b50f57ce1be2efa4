//! The simulator's parameters besides the world: the robot, the camera and the laser.

use super::{CameraConfig, LaserConfig};

/// Radius of the robot's disc, metres.
pub const ROBOT_RADIUS: f64 = 0.25;

/// Robot parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotConfig {
    /// Disc radius, metres.
    pub radius: f64,
    /// Speed limit, m/s.
    pub max_linear: f64,
    /// Turn-rate limit, rad/s.
    pub max_angular: f64,
    /// Linear acceleration limit, m/s^2.
    pub max_linear_accel: f64,
    /// Angular acceleration limit, rad/s^2.
    pub max_angular_accel: f64,
    /// Odometry noise: std of the relative error of each travelled distance (0 = exact).
    pub odom_linear_noise: f64,
    /// Odometry noise: std of the heading drift per metre travelled and per radian turned,
    /// radians (0 = exact).
    pub odom_angular_noise: f64,
}

impl Default for RobotConfig {
    fn default() -> Self {
        RobotConfig {
            radius: ROBOT_RADIUS,
            max_linear: 0.5,
            max_angular: 1.5,
            max_linear_accel: 1.0,
            max_angular_accel: 4.0,
            odom_linear_noise: 0.0,
            odom_angular_noise: 0.0,
        }
    }
}

/// All simulator parameters besides the world.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SimConfig {
    /// The robot.
    pub robot: RobotConfig,
    /// The camera.
    pub camera: CameraConfig,
    /// The laser.
    pub laser: LaserConfig,
}
