//! Safety-layer configuration, validated once into [`ValidSafetyConfig`] before anything runs.
//!
//! Units are SI (metres, seconds, radians); frames follow REP 103 (x forward, y left,
//! angles counter-clockwise). Defaults describe the paper's robot (section 5): a 40 Hz
//! Hokuyo mounted at the front, discrete moves of delta = 1 m.

use crate::checked::Validate;
use crate::geometry::Pose2D;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;
use std::fmt;
use std::ops::Deref;

/// Nominal laser scan period of the paper's 40 Hz Hokuyo (section 5), seconds.
pub const PAPER_SCAN_PERIOD: f64 = 1.0 / 40.0;

/// An angular window in the robot's base frame: bearings from `min` counter-clockwise to
/// `max`, radians. `max - min` must lie in (0, 2 pi]; the ends may lie outside (-pi, pi]
/// so that a rear window such as [150 deg, 210 deg] can be written directly.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Sector {
    /// First bearing of the window, radians.
    pub min: f64,
    /// Last bearing of the window, radians.
    pub max: f64,
}

impl Sector {
    /// A window from its two ends, given in degrees (config files are easier to read so).
    pub fn from_degrees(min: f64, max: f64) -> Self {
        Sector {
            min: min.to_radians(),
            max: max.to_radians(),
        }
    }

    /// Whether a base-frame bearing lies in the window (ends included).
    pub fn contains(&self, bearing: f64) -> bool {
        let width = self.max - self.min;
        if width >= 2.0 * PI - 1e-12 {
            return true;
        }
        // Measure counter-clockwise from `min` in [0, 2 pi) so windows may straddle +-pi.
        // Bearings and ends are within a turn or two of each other: a loop beats fmod here
        // (this runs for every beam of every 40 Hz scan).
        let mut off = bearing - self.min;
        if !off.is_finite() {
            return false;
        }
        while off < 0.0 {
            off += 2.0 * PI;
        }
        while off >= 2.0 * PI {
            off -= 2.0 * PI;
        }
        off <= width + 1e-12
    }

    /// The window reflected about the x axis (a left-turn window made a right-turn one).
    pub fn mirrored(&self) -> Self {
        Sector {
            min: -self.max,
            max: -self.min,
        }
    }
}

/// Safety-layer parameters as read from a file or the ROS parameter server. Not usable until
/// [`Validate::validate`] turns it into a [`ValidSafetyConfig`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SafetyConfig {
    /// Radius of the robot's circular footprint, m (default 0.25).
    pub robot_radius: f64,
    /// Pose of the laser frame in the base frame (default x = 0.2 m, facing forward).
    pub laser_pose: Pose2D,
    /// Clearance the robot keeps to every obstacle, m (default 0.10). The straight-move
    /// corridor is `2 * (robot_radius + margin)` wide so that passing an obstacle sideways
    /// also keeps this clearance; with `margin = 0` it is exactly the robot's width.
    pub margin: f64,
    /// Stop when the robot could travel at most this far before its clearance falls to
    /// `margin`, m (default 0.10). Must cover the braking distance at top speed plus one scan
    /// period of travel (checked).
    pub stop_distance: f64,
    /// Same as `stop_distance` for in-place rotations, where the footprint sweeps nothing new
    /// and the check is the disc's own clearance beyond `margin`, m (default 0.0: stop a turn
    /// only when something is already inside the margin). May be negative, down to `-margin`.
    pub turn_stop_distance: f64,
    /// Deceleration the base achieves on a zero command, m/s^2 (default 1.0); sizes the
    /// braking distance that `stop_distance` must cover.
    pub brake_deceleration: f64,
    /// Beams considered for straight forward moves, base-frame bearings (default +-90 deg).
    pub straight_sector: Sector,
    /// Beams considered for a left (counter-clockwise) rotation; mirrored for right turns
    /// (default -45 deg .. 135 deg).
    pub turn_sector: Sector,
    /// Beams considered when driving backwards, if the laser sees behind the robot (default
    /// none: the paper's front-mounted Hokuyo does not, so a reverse is supervised only by its
    /// timeout).
    pub rear_sector: Option<Sector>,
    /// Minimum number of consecutive in-path beams within the stop distance for a bump, so a
    /// single noisy return does not trigger (default 3). An obstacle must span this many
    /// beams: at 0.25 deg per beam, 3 beams are 1.3 cm at 0.5 m from the laser.
    pub min_consecutive_beams: usize,
    /// A blocked direction is cleared only once its distance exceeds the threshold by this
    /// much, m (default 0.05), so the state does not chatter.
    pub hysteresis: f64,
    /// Nominal scan period, s (default 1/40, the paper's 40 Hz Hokuyo).
    pub scan_period: f64,
    /// No scan or no odometry for this long gives zero velocity, s (default 3 scan periods,
    /// 0.075): for this long on the ROS clock (data age) and, where the caller passes a wall
    /// clock, for this long of wall time without a new message (see `safety::watchdog`).
    pub watchdog_timeout: f64,
    /// A teleoperation command is obeyed for this long after its stamp, s (default 0.5).
    pub teleop_timeout: f64,
    /// Forward speed limit, m/s (default 0.3).
    pub max_linear_speed: f64,
    /// Turn-rate limit, rad/s (default 1.0).
    pub max_angular_speed: f64,
    /// Linear acceleration limit for commands, m/s^2 (default 0.5).
    pub max_linear_accel: f64,
    /// Angular acceleration limit for commands, rad/s^2 (default 2.0).
    pub max_angular_accel: f64,
    /// Speed when reversing to the last safe pose, m/s (default 0.15).
    pub reverse_speed: f64,
    /// Length of the drive of every move, delta in the paper, m (default 1.0).
    pub move_delta: f64,
    /// In-place rotation of L and R before their drive, rad (default 45 deg,
    /// [`crate::action::TURN_ANGLE`]).
    pub turn_angle: f64,
    /// A move's drive or rotation is complete within this distance of its goal, m (default 0.01).
    pub goal_tolerance: f64,
    /// A move's rotation is complete within this angle of its goal, rad (default 1 deg).
    pub goal_angle_tolerance: f64,
    /// A reverse must end this close to the last safe pose, m (default 0.05).
    pub reverse_position_tolerance: f64,
    /// A reverse must end this close to the last safe heading, rad (default 5 deg).
    pub reverse_heading_tolerance: f64,
    /// A reverse (from the bump to its end) is abandoned after this long, s (default 30).
    pub reverse_timeout: f64,
    /// A move is abandoned (stopped, reported) after this long, s (default 30).
    pub move_timeout: f64,
    /// After a bump, wait at most this long for odometry to show the robot stopped before
    /// reversing, s (default 1.0).
    pub settle_timeout: f64,
    /// Poses are added to the recorded path when the robot has moved or turned this much,
    /// m (default 0.01); the same in radians for turns.
    pub path_spacing: f64,
    /// Width of a near-miss histogram bin, m (default 0.05).
    pub near_miss_bin_width: f64,
    /// Number of near-miss histogram bins (default 20); larger distances go to overflow.
    pub near_miss_bins: usize,
}

impl Default for SafetyConfig {
    fn default() -> Self {
        SafetyConfig {
            robot_radius: 0.25,
            laser_pose: Pose2D::new(0.2, 0.0, 0.0),
            margin: 0.10,
            stop_distance: 0.10,
            turn_stop_distance: 0.0,
            brake_deceleration: 1.0,
            straight_sector: Sector::from_degrees(-90.0, 90.0),
            turn_sector: Sector::from_degrees(-45.0, 135.0),
            rear_sector: None,
            min_consecutive_beams: 3,
            hysteresis: 0.05,
            scan_period: PAPER_SCAN_PERIOD,
            watchdog_timeout: 3.0 * PAPER_SCAN_PERIOD,
            teleop_timeout: 0.5,
            max_linear_speed: 0.3,
            max_angular_speed: 1.0,
            max_linear_accel: 0.5,
            max_angular_accel: 2.0,
            reverse_speed: 0.15,
            move_delta: crate::action::MOVE_DELTA,
            turn_angle: crate::action::TURN_ANGLE,
            goal_tolerance: 0.01,
            goal_angle_tolerance: 1f64.to_radians(),
            reverse_position_tolerance: 0.05,
            reverse_heading_tolerance: 5f64.to_radians(),
            reverse_timeout: 30.0,
            move_timeout: 30.0,
            settle_timeout: 1.0,
            path_spacing: 0.01,
            near_miss_bin_width: 0.05,
            near_miss_bins: 20,
        }
    }
}

/// One rejected configuration value.
#[derive(Debug, Clone, PartialEq)]
pub struct SafetyConfigIssue {
    /// The offending field.
    pub field: &'static str,
    /// What is wrong with it.
    pub reason: String,
}

/// Every problem found in a [`SafetyConfig`], reported together so one edit fixes them all.
#[derive(Debug, Clone, PartialEq)]
pub struct SafetyConfigError {
    /// The rejected values, in field order.
    pub issues: Vec<SafetyConfigIssue>,
}

impl fmt::Display for SafetyConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "invalid safety config:")?;
        for i in &self.issues {
            write!(f, " {}: {};", i.field, i.reason)?;
        }
        Ok(())
    }
}

impl std::error::Error for SafetyConfigError {}

/// A [`SafetyConfig`] that passed [`Validate::validate`]. Only obtainable through it, so
/// every component built from one may rely on the checked invariants. Read-only.
/// Serialises as the plain [`SafetyConfig`] (for run logs); deserialise a `SafetyConfig` and
/// validate it to get one back.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(transparent)]
pub struct ValidSafetyConfig(SafetyConfig);

impl Deref for ValidSafetyConfig {
    type Target = SafetyConfig;
    fn deref(&self) -> &SafetyConfig {
        &self.0
    }
}

impl Default for ValidSafetyConfig {
    fn default() -> Self {
        SafetyConfig::default()
            .validate()
            .expect("the default safety config is valid")
    }
}

impl ValidSafetyConfig {
    /// The distance needed to stop from `speed` at `brake_deceleration`, plus one scan
    /// period of travel (the obstacle may appear just after a scan).
    pub fn stopping_allowance(&self, speed: f64) -> f64 {
        speed * speed / (2.0 * self.brake_deceleration) + speed * self.scan_period
    }

    /// The footprint radius inflated by the margin: the swept disc of the bump check.
    pub fn inflated_radius(&self) -> f64 {
        self.robot_radius + self.margin
    }

    /// The sector checked for a rotation in the given direction (`left` = counter-clockwise).
    pub fn turn_sector_for(&self, left: bool) -> Sector {
        if left {
            self.turn_sector
        } else {
            self.turn_sector.mirrored()
        }
    }

    /// The unvalidated parameters.
    pub fn into_inner(self) -> SafetyConfig {
        self.0
    }
}

impl Validate for SafetyConfig {
    type Valid = ValidSafetyConfig;
    type Error = SafetyConfigError;

    /// Checks every value; returns the validated config or all the problems found.
    fn validate(self) -> Result<ValidSafetyConfig, SafetyConfigError> {
        let mut issues = Vec::new();
        let mut bad = |field: &'static str, reason: String| {
            issues.push(SafetyConfigIssue { field, reason });
        };
        check_fields(&self, &mut bad);
        check_combinations(&self, &mut bad);
        if issues.is_empty() {
            Ok(ValidSafetyConfig(self))
        } else {
            Err(SafetyConfigError { issues })
        }
    }
}

/// The checks of one field each (ranges, finiteness, counts), in field order.
fn check_fields(c: &SafetyConfig, bad: &mut impl FnMut(&'static str, String)) {
    let positive: [(&'static str, f64); 21] = [
        ("robot_radius", c.robot_radius),
        ("stop_distance", c.stop_distance),
        ("brake_deceleration", c.brake_deceleration),
        ("scan_period", c.scan_period),
        ("watchdog_timeout", c.watchdog_timeout),
        ("teleop_timeout", c.teleop_timeout),
        ("max_linear_speed", c.max_linear_speed),
        ("max_angular_speed", c.max_angular_speed),
        ("max_linear_accel", c.max_linear_accel),
        ("max_angular_accel", c.max_angular_accel),
        ("reverse_speed", c.reverse_speed),
        ("move_delta", c.move_delta),
        ("turn_angle", c.turn_angle),
        ("goal_tolerance", c.goal_tolerance),
        ("goal_angle_tolerance", c.goal_angle_tolerance),
        ("reverse_position_tolerance", c.reverse_position_tolerance),
        ("reverse_heading_tolerance", c.reverse_heading_tolerance),
        ("reverse_timeout", c.reverse_timeout),
        ("move_timeout", c.move_timeout),
        ("path_spacing", c.path_spacing),
        ("near_miss_bin_width", c.near_miss_bin_width),
    ];
    for (field, v) in positive {
        if !(v.is_finite() && v > 0.0) {
            bad(field, format!("must be finite and > 0, got {v}"));
        }
    }
    let non_negative = [
        ("margin", c.margin),
        ("hysteresis", c.hysteresis),
        ("settle_timeout", c.settle_timeout),
    ];
    for (field, v) in non_negative {
        if !(v.is_finite() && v >= 0.0) {
            bad(field, format!("must be finite and >= 0, got {v}"));
        }
    }
    let lp = c.laser_pose;
    if !(lp.x.is_finite() && lp.y.is_finite() && lp.theta.is_finite()) {
        bad("laser_pose", format!("must be finite, got {lp:?}"));
    }
    if !(c.turn_stop_distance.is_finite() && c.turn_stop_distance >= -c.margin) {
        bad(
            "turn_stop_distance",
            format!(
                "must be finite and >= -margin ({}), got {}",
                -c.margin, c.turn_stop_distance
            ),
        );
    }
    let mut sector = |field: &'static str, s: &Sector| {
        let w = s.max - s.min;
        if !(s.min.is_finite() && s.max.is_finite() && w > 0.0 && w <= 2.0 * PI + 1e-9) {
            bad(
                field,
                format!(
                    "needs min < max and max - min <= 2 pi (radians), got [{}, {}]",
                    s.min, s.max
                ),
            );
        }
    };
    sector("straight_sector", &c.straight_sector);
    sector("turn_sector", &c.turn_sector);
    if let Some(r) = &c.rear_sector {
        sector("rear_sector", r);
    }
    if c.min_consecutive_beams == 0 {
        bad("min_consecutive_beams", "must be >= 1".into());
    }
    if c.near_miss_bins == 0 {
        bad("near_miss_bins", "must be >= 1".into());
    }
    if c.turn_angle > PI {
        bad("turn_angle", format!("must be <= pi, got {}", c.turn_angle));
    }
    if c.reverse_speed > c.max_linear_speed {
        bad(
            "reverse_speed",
            format!(
                "must not exceed max_linear_speed ({}), got {}",
                c.max_linear_speed, c.reverse_speed
            ),
        );
    }
}

/// The checks that combine fields (stopping in time, reachable tolerances, long enough
/// timeouts), after [`check_fields`].
fn check_combinations(c: &SafetyConfig, bad: &mut impl FnMut(&'static str, String)) {
    // The checks below combine fields; only meaningful when those are themselves sane.
    let sane = |v: f64| v.is_finite() && v > 0.0;
    if sane(c.scan_period) && sane(c.watchdog_timeout) && c.watchdog_timeout <= c.scan_period {
        bad(
            "watchdog_timeout",
            format!(
                "must exceed one scan period ({} s) or it trips between scans, got {}",
                c.scan_period, c.watchdog_timeout
            ),
        );
    }
    if sane(c.goal_tolerance) && c.goal_tolerance >= c.reverse_position_tolerance {
        bad(
            "goal_tolerance",
            "must be below reverse_position_tolerance so a reverse can meet it".into(),
        );
    }
    if sane(c.goal_angle_tolerance) && c.goal_angle_tolerance >= c.reverse_heading_tolerance {
        bad(
            "goal_angle_tolerance",
            "must be below reverse_heading_tolerance so a reverse can meet it".into(),
        );
    }
    if sane(c.brake_deceleration) && sane(c.scan_period) && sane(c.max_linear_speed) {
        let v = c.max_linear_speed;
        let need = v * v / (2.0 * c.brake_deceleration) + v * c.scan_period;
        if c.stop_distance < need {
            bad(
                "stop_distance",
                format!(
                    "{} m cannot stop in time: braking from {v} m/s at {} m/s^2 plus one \
                         scan of travel needs {need:.4} m",
                    c.stop_distance, c.brake_deceleration
                ),
            );
        }
    }
    if sane(c.move_delta)
        && sane(c.reverse_speed)
        && sane(c.max_angular_speed)
        && sane(c.reverse_timeout)
    {
        // The fastest conceivable reverse of a whole move, without accelerating.
        let least = c.move_delta / c.reverse_speed + c.turn_angle / c.max_angular_speed;
        if c.reverse_timeout < least + c.settle_timeout {
            bad(
                "reverse_timeout",
                format!(
                    "{} s is shorter than the {:.2} s a full reverse needs at least",
                    c.reverse_timeout,
                    least + c.settle_timeout
                ),
            );
        }
    }
    if sane(c.move_delta) && sane(c.max_linear_speed) && sane(c.move_timeout) {
        let least = c.move_delta / c.max_linear_speed + c.turn_angle / c.max_angular_speed;
        if c.move_timeout < least {
            bad(
                "move_timeout",
                format!(
                    "{} s is shorter than the {least:.2} s a move needs at least",
                    c.move_timeout
                ),
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_match_the_brief() {
        let c = ValidSafetyConfig::default();
        assert_eq!(c.robot_radius, 0.25);
        assert_eq!(c.laser_pose, Pose2D::new(0.2, 0.0, 0.0));
        assert!((c.watchdog_timeout - 0.075).abs() < 1e-12);
        assert_eq!(c.reverse_position_tolerance, 0.05);
        assert!((c.reverse_heading_tolerance.to_degrees() - 5.0).abs() < 1e-9);
        assert_eq!(c.move_delta, 1.0);
        assert!((c.turn_angle.to_degrees() - 45.0).abs() < 1e-9);
    }

    #[test]
    fn bad_values_are_all_reported() {
        let c = SafetyConfig {
            robot_radius: -1.0,
            watchdog_timeout: 0.01,
            min_consecutive_beams: 0,
            stop_distance: 0.01,
            straight_sector: Sector { min: 1.0, max: 0.5 },
            max_linear_accel: f64::NAN,
            ..SafetyConfig::default()
        };
        let err = c.validate().unwrap_err();
        let fields: Vec<_> = err.issues.iter().map(|i| i.field).collect();
        for f in [
            "robot_radius",
            "watchdog_timeout",
            "min_consecutive_beams",
            "stop_distance",
            "straight_sector",
            "max_linear_accel",
        ] {
            assert!(fields.contains(&f), "{f} not reported in {err}");
        }
        assert!(err.to_string().contains("cannot stop in time"));
    }

    #[test]
    fn sectors_wrap() {
        let rear = Sector::from_degrees(150.0, 210.0);
        assert!(rear.contains(PI));
        assert!(rear.contains(-170f64.to_radians()));
        assert!(!rear.contains(0.0));
        let front = Sector::from_degrees(-90.0, 90.0);
        assert!(front.contains(0.0) && front.contains(PI / 2.0) && !front.contains(2.0));
        let r = Sector::from_degrees(-45.0, 135.0).mirrored();
        assert!(r.contains(-2.0) && !r.contains(1.0));
    }

    #[test]
    fn unknown_fields_are_rejected_when_parsing() {
        let e = serde_json::from_str::<SafetyConfig>(r#"{"robot_radus": 0.3}"#);
        assert!(e.is_err());
        let ok: SafetyConfig = serde_json::from_str(r#"{"robot_radius": 0.3}"#).unwrap();
        assert_eq!(ok.robot_radius, 0.3);
    }
}
