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

/// Why a [`SimConfig`] was refused: the setting and the rule.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("simulator setting {field}: {reason}")]
pub struct SimConfigError {
    /// The offending setting (`robot.radius`, `laser.beams`...).
    pub field: &'static str,
    /// What is wrong with it.
    pub reason: String,
}

impl crate::checked::Validate for SimConfig {
    /// The configuration itself, once checked.
    type Valid = SimConfig;
    type Error = SimConfigError;

    /// Checks the ranges every part of the simulator relies on: positive sizes, limits and
    /// rates, non-negative noise, ordered angle and depth intervals.
    fn validate(self) -> Result<SimConfig, SimConfigError> {
        let bad = |field, reason: String| Err(SimConfigError { field, reason });
        let (r, c, l) = (&self.robot, &self.camera, &self.laser);
        for (field, v) in [
            ("robot.radius", r.radius),
            ("robot.max_linear", r.max_linear),
            ("robot.max_angular", r.max_angular),
            ("robot.max_linear_accel", r.max_linear_accel),
            ("robot.max_angular_accel", r.max_angular_accel),
            ("camera.near", c.near),
            ("camera.rate_hz", c.rate_hz),
            ("laser.rate_hz", l.rate_hz),
            ("laser.range_max", l.range_max),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return bad(field, format!("{v} must be finite and > 0"));
            }
        }
        for (field, v) in [
            ("robot.odom_linear_noise", r.odom_linear_noise),
            ("robot.odom_angular_noise", r.odom_angular_noise),
            ("camera.noise", f64::from(c.noise)),
            ("laser.noise_sigma", l.noise_sigma),
            ("laser.range_min", l.range_min),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(field, format!("{v} must be finite and >= 0"));
            }
        }
        if !(c.hfov_deg > 0.0 && c.hfov_deg < 180.0) {
            return bad(
                "camera.hfov_deg",
                format!("{} must be in (0, 180)", c.hfov_deg),
            );
        }
        if !(0.0..=1.0).contains(&c.horizon) {
            return bad("camera.horizon", format!("{} must be in [0, 1]", c.horizon));
        }
        if c.far.is_nan() || c.far <= c.near {
            return bad(
                "camera.far",
                format!("{} must exceed near ({})", c.far, c.near),
            );
        }
        if l.beams < 2 {
            return bad("laser.beams", format!("{} must be >= 2", l.beams));
        }
        if !(l.angle_min.is_finite() && l.angle_max.is_finite() && l.angle_min < l.angle_max) {
            return bad(
                "laser.angle_min",
                format!(
                    "[{}, {}] must be finite with min < max",
                    l.angle_min, l.angle_max
                ),
            );
        }
        if l.range_min >= l.range_max {
            return bad(
                "laser.range_min",
                format!("{} must be below range_max ({})", l.range_min, l.range_max),
            );
        }
        if l.steps_per_revolution == 0 {
            return bad("laser.steps_per_revolution", "must be >= 1".into());
        }
        Ok(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::checked::Validate;

    #[test]
    fn defaults_pass_and_bad_values_are_named() {
        assert!(SimConfig::default().validate().is_ok());
        let mut c = SimConfig::default();
        c.laser.beams = 1;
        assert_eq!(c.validate().unwrap_err().field, "laser.beams");
        let mut c = SimConfig::default();
        c.camera.far = c.camera.near;
        assert_eq!(c.validate().unwrap_err().field, "camera.far");
    }
}
