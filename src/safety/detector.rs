//! Laser as a bump sensor (paper, section 5: the laser "acts as a bump sensor and does not
//! provide any range information" to the learner; Algorithm 1 "Check collision").
//!
//! Each scan is checked against the robot's footprint swept along each possible motion:
//!
//! - forward / backward: the corridor of half-width `robot_radius + margin` ahead / behind;
//!   a point at (x, y) in the base frame with |y| <= R (R the inflated radius) is reached after
//!   a travel of `x - sqrt(R^2 - y^2)` (forward), `-x - sqrt(R^2 - y^2)` (backward);
//! - in-place rotation: the disc sweeps nothing new, so the distance is the disc's slack
//!   `|p| - R`.
//!
//! So a distance is always "how far the robot may move this way before its clearance to that
//! point falls to `margin`" (negative: already inside the margin). Beams are transformed from
//! the laser frame to the base frame with the configured mounting pose; sector membership uses
//! the base-frame bearing of the point.
//!
//! ## REP 117 reading
//!
//! - NaN: an erroneous measurement; ignored. It neither counts towards nor breaks a run of
//!   consecutive close beams (a dark patch inside an obstacle must not hide it).
//! - +inf: no return within `range_max`: free space along that beam (valid, far).
//! - -inf: an object too close to measure, i.e. nearer than `range_min`. Taken as an obstacle
//!   at `range_min` on that beam: the farthest it can be, yet for a laser mounted inside the
//!   footprint this lies inside the robot and so always counts as a bump.
//! - finite values below `range_min` or above `range_max`: invalid, ignored like NaN.
//!
//! A scan whose angle fields disagree with its length, or with an empty `ranges` array, or
//! with nonsensical limits, or without a single valid beam, is rejected as a [`ScanError`].

use super::config::{Sector, ValidSafetyConfig};
use crate::action::Action;
use crate::sensors::LaserScan;
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// A scan the detector refuses to use. Rejected scans do not refresh the watchdog.
#[derive(Debug, Clone, PartialEq, Error, Serialize, Deserialize)]
pub enum ScanError {
    /// `ranges` is empty.
    #[error("scan has no ranges")]
    Empty,
    /// `angle_min + (n - 1) * angle_increment` is not `angle_max`.
    #[error(
        "scan angle fields imply {implied:.3} beams ((angle_max - angle_min) / angle_increment \
         + 1) but ranges has {len}"
    )]
    AngleMismatch {
        /// Beam count the angle fields imply.
        implied: f64,
        /// Length of `ranges`.
        len: usize,
    },
    /// `angle_increment` is zero, non-finite, or of the wrong sign.
    #[error("scan angle_increment {0} is zero, non-finite or points away from angle_max")]
    BadIncrement(f64),
    /// A non-finite angle or stamp, or range limits that are not 0 <= range_min < range_max.
    #[error("scan header is invalid: {0}")]
    BadHeader(String),
    /// Every beam is NaN or out of [range_min, range_max]: the laser sees nothing usable.
    #[error("scan has no valid beam")]
    NoValidBeams,
}

/// Relative tolerance, in beams, on the beam count implied by the angle fields: generous for
/// float32 round-off, strict enough to catch any off-by-one.
const BEAM_COUNT_TOLERANCE: f64 = 0.25;

/// Checks that a scan's header agrees with its data (see [`ScanError`]).
pub fn validate_scan(scan: &LaserScan) -> Result<(), ScanError> {
    let n = scan.ranges.len();
    if n == 0 {
        return Err(ScanError::Empty);
    }
    for (name, v) in [
        ("stamp", scan.stamp),
        ("angle_min", scan.angle_min),
        ("angle_max", scan.angle_max),
    ] {
        if !v.is_finite() {
            return Err(ScanError::BadHeader(format!("{name} is {v}")));
        }
    }
    if !(scan.range_min.is_finite()
        && scan.range_max.is_finite()
        && scan.range_min >= 0.0
        && scan.range_min < scan.range_max)
    {
        return Err(ScanError::BadHeader(format!(
            "range limits [{}, {}] are not 0 <= range_min < range_max",
            scan.range_min, scan.range_max
        )));
    }
    let span = scan.angle_max - scan.angle_min;
    let inc = scan.angle_increment;
    if n == 1 {
        // One beam: the span must be empty; the increment is then irrelevant.
        if span.abs() > 1e-9 {
            return Err(ScanError::AngleMismatch {
                implied: if inc != 0.0 {
                    span / inc + 1.0
                } else {
                    f64::INFINITY
                },
                len: n,
            });
        }
        return Ok(());
    }
    // Clockwise scans (negative increment) are legal as long as they are consistent.
    if !inc.is_finite() || inc == 0.0 || span * inc < 0.0 {
        return Err(ScanError::BadIncrement(inc));
    }
    let implied = span / inc + 1.0;
    if (implied - n as f64).abs() > BEAM_COUNT_TOLERANCE {
        return Err(ScanError::AngleMismatch { implied, len: n });
    }
    Ok(())
}

/// Which way the robot is (or would be) moving; selects the swept footprint and the sector.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Motion {
    /// Not moving: nothing is checked.
    Stationary,
    /// Driving straight ahead.
    Forward,
    /// Driving straight backwards (only checked if a rear sector is configured).
    Backward,
    /// Rotating in place counter-clockwise.
    RotateLeft,
    /// Rotating in place clockwise.
    RotateRight,
}

impl Motion {
    /// The motions the detector checks on every scan, in [`ScanReading::per_motion`] order.
    pub const CHECKED: [Motion; 4] = [
        Motion::Forward,
        Motion::Backward,
        Motion::RotateLeft,
        Motion::RotateRight,
    ];

    fn slot(self) -> Option<usize> {
        Motion::CHECKED.iter().position(|m| *m == self)
    }

    /// The motion a velocity command asks for (translation dominates; tiny values are none).
    pub fn of_command(linear: f64, angular: f64) -> Motion {
        const EPS: f64 = 1e-3;
        if linear > EPS {
            Motion::Forward
        } else if linear < -EPS {
            Motion::Backward
        } else if angular > EPS {
            Motion::RotateLeft
        } else if angular < -EPS {
            Motion::RotateRight
        } else {
            Motion::Stationary
        }
    }
}

/// The nearest return in the path of one motion.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Proximity {
    /// Free travel (m) before the clearance to this return falls to the margin; for a
    /// rotation, the disc's clearance beyond the margin. Negative: already inside the margin.
    /// Robust: the largest distance in the closest window of `min_consecutive_beams` beams.
    pub distance: f64,
    /// Base-frame bearing of that return, radians (REP 103).
    pub bearing: f64,
}

/// The detector's view of one motion after a scan.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct MotionReading {
    /// Nearest robust return in this motion's path, if any beam is in it.
    pub nearest: Option<Proximity>,
    /// Whether this motion is blocked (latched with hysteresis).
    pub blocked: bool,
}

/// The result of one accepted scan.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScanReading {
    /// The scan's stamp, s.
    pub stamp: f64,
    /// Beams that carried a usable value (finite in range, +inf or -inf).
    pub valid_beams: usize,
    /// One reading per motion of [`Motion::CHECKED`].
    pub per_motion: [MotionReading; 4],
}

impl ScanReading {
    /// The reading for one motion (`Stationary`: nothing checked, never blocked).
    pub fn motion(&self, motion: Motion) -> MotionReading {
        motion
            .slot()
            .map(|s| self.per_motion[s])
            .unwrap_or_default()
    }

    /// The bump event this scan raises for `action` moving as `motion`, if that is blocked.
    pub fn bump(&self, motion: Motion, action: Action) -> Option<BumpEvent> {
        let r = self.motion(motion);
        match (r.blocked, r.nearest) {
            (true, Some(p)) => Some(BumpEvent {
                stamp: self.stamp,
                distance: p.distance,
                bearing: p.bearing,
                interrupted: action,
                motion,
            }),
            _ => None,
        }
    }
}

/// A bump (our message): the laser saw an imminent collision during a move (Algorithm 1,
/// "Check collision"). The move is stopped at once and labelled a collision.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BumpEvent {
    /// Stamp of the scan that saw it, s.
    pub stamp: f64,
    /// Footprint-aware distance to the obstacle, m (see [`Proximity::distance`]).
    pub distance: f64,
    /// Base-frame bearing of the obstacle, radians.
    pub bearing: f64,
    /// The move it interrupted.
    pub interrupted: Action,
    /// The phase of that move (rotation or drive).
    pub motion: Motion,
}

/// Footprint-aware distance of a base-frame point for one motion, or `None` when the point is
/// not in that motion's path. `r` is the inflated radius.
fn path_distance(motion: Motion, x: f64, y: f64, r: f64) -> Option<f64> {
    match motion {
        Motion::Forward | Motion::Backward => {
            if y.abs() > r {
                return None;
            }
            let half = (r * r - y * y).sqrt();
            let along = if motion == Motion::Forward { x } else { -x };
            // Entirely behind the swept disc: moving this way only increases clearance.
            if along + half < 0.0 {
                return None;
            }
            Some(along - half)
        }
        // Not hypot: this runs per beam per scan, and base-frame coordinates cannot overflow.
        Motion::RotateLeft | Motion::RotateRight => Some((x * x + y * y).sqrt() - r),
        Motion::Stationary => None,
    }
}

/// One beam of a scan, seen from the base frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum BaseBeam {
    /// NaN or out of [range_min, range_max]: ignored (REP 117).
    Invalid,
    /// +inf: no return within range_max (REP 117), free along the beam.
    Free,
    /// A return (or a -inf beam taken at range_min), in the base frame, with its bearing.
    Point {
        /// x in the base frame, m.
        x: f64,
        /// y in the base frame, m.
        y: f64,
        /// Base-frame bearing, rad.
        bearing: f64,
    },
}

/// Cosines and sines of a scan's beam angles, kept while the scan geometry stays the same
/// (it does for a given laser), so a scan costs no trigonometry beyond one atan2 per beam.
#[derive(Debug, Clone, Default)]
pub struct BeamTable {
    key: (u64, u64, usize),
    cos_sin: Vec<(f64, f64)>,
}

impl BeamTable {
    /// The table for `scan`, rebuilt only if its angle fields or length changed.
    pub fn for_scan(&mut self, scan: &LaserScan) -> &[(f64, f64)] {
        let key = (
            scan.angle_min.to_bits(),
            scan.angle_increment.to_bits(),
            scan.ranges.len(),
        );
        if key != self.key || self.cos_sin.len() != scan.ranges.len() {
            self.key = key;
            self.cos_sin = (0..scan.ranges.len())
                .map(|i| {
                    let (s, c) = scan.bearing(i).sin_cos();
                    (c, s)
                })
                .collect();
        }
        &self.cos_sin
    }
}

/// Reads a scan's beams per REP 117 into the base frame; `out` is cleared first. Returns the
/// number of valid beams. Assumes a scan that passed [`validate_scan`].
pub fn beams_in_base_frame(
    cfg: &ValidSafetyConfig,
    scan: &LaserScan,
    out: &mut Vec<BaseBeam>,
) -> usize {
    beams_with_table(cfg, scan, &mut BeamTable::default(), out)
}

/// [`beams_in_base_frame`] with a reusable [`BeamTable`].
pub fn beams_with_table(
    cfg: &ValidSafetyConfig,
    scan: &LaserScan,
    table: &mut BeamTable,
    out: &mut Vec<BaseBeam>,
) -> usize {
    let trig = table.for_scan(scan);
    out.clear();
    out.reserve(scan.ranges.len());
    let lp = cfg.laser_pose;
    let mut valid = 0;
    for (i, &raw) in scan.ranges.iter().enumerate() {
        let raw = raw as f64;
        let range = if raw.is_nan() {
            None
        } else if raw == f64::NEG_INFINITY {
            Some(scan.range_min)
        } else if raw == f64::INFINITY {
            out.push(BaseBeam::Free);
            valid += 1;
            continue;
        } else if raw < scan.range_min || raw > scan.range_max {
            None
        } else {
            Some(raw)
        };
        let Some(range) = range else {
            out.push(BaseBeam::Invalid);
            continue;
        };
        valid += 1;
        let (ca, sa) = trig[i];
        let (x, y) = lp.transform_point(range * ca, range * sa);
        out.push(BaseBeam::Point {
            x,
            y,
            bearing: y.atan2(x),
        });
    }
    valid
}

/// The sector a motion checks, `None` if it checks nothing.
fn sector_of(cfg: &ValidSafetyConfig, motion: Motion) -> Option<Sector> {
    match motion {
        Motion::Forward => Some(cfg.straight_sector),
        Motion::Backward => cfg.rear_sector,
        Motion::RotateLeft => Some(cfg.turn_sector_for(true)),
        Motion::RotateRight => Some(cfg.turn_sector_for(false)),
        Motion::Stationary => None,
    }
}

/// The robust nearest return among base-frame beams for `motion`: over every window of
/// `min_consecutive_beams` consecutive valid beams, the window's largest path distance (beams
/// out of the path count as +inf); the smallest such value wins. Invalid beams are skipped, so
/// they neither extend nor break a window.
pub fn nearest_among(
    cfg: &ValidSafetyConfig,
    beams: &[BaseBeam],
    motion: Motion,
) -> Option<Proximity> {
    let sector = sector_of(cfg, motion)?;
    let r = cfg.inflated_radius();
    let n_min = cfg.min_consecutive_beams;
    // Ring buffer of the last `n_min` (path distance, bearing) pairs of valid beams (+inf
    // when out of the path): the window's maximum is its robust distance.
    let mut ring = vec![(f64::INFINITY, f64::NAN); n_min];
    let mut filled = 0usize;
    let mut head = 0usize;
    // Entries since the last +inf one: a window holding +inf has +inf as its maximum and
    // cannot win, so its maximum is not computed (most beams are out of a drive's path).
    let mut since_inf = 0usize;
    let mut best: Option<Proximity> = None;
    for beam in beams {
        let entry = match *beam {
            BaseBeam::Invalid => continue,
            BaseBeam::Free => (f64::INFINITY, f64::NAN),
            BaseBeam::Point { x, y, bearing } => {
                // Geometry first: it rejects most beams without the sector test.
                let d = match path_distance(motion, x, y, r) {
                    Some(d) if sector.contains(bearing) => d,
                    _ => f64::INFINITY,
                };
                (d, bearing)
            }
        };
        ring[head] = entry;
        head += 1;
        if head == n_min {
            head = 0;
        }
        filled = (filled + 1).min(n_min);
        since_inf = if entry.0 == f64::INFINITY {
            0
        } else {
            since_inf + 1
        };
        // The window's maximum is at least the new entry's distance (unless NaN), so an
        // entry at or past the best so far cannot make its window win either.
        let beaten = best.is_some_and(|b| entry.0 >= b.distance);
        if filled == n_min && since_inf >= n_min && !beaten {
            let worst = ring
                .iter()
                .copied()
                .fold(
                    (f64::NEG_INFINITY, f64::NAN),
                    |a, b| if b.0 > a.0 { b } else { a },
                );
            if worst.0.is_finite() && best.is_none_or(|b| worst.0 < b.distance) {
                best = Some(Proximity {
                    distance: worst.0,
                    bearing: worst.1,
                });
            }
        }
    }
    best
}

/// Stateless core: the robust nearest return for `motion` (see [`nearest_among`]), plus the
/// number of valid beams. Assumes a scan that passed [`validate_scan`].
pub fn nearest_in_path(
    cfg: &ValidSafetyConfig,
    scan: &LaserScan,
    motion: Motion,
) -> (Option<Proximity>, usize) {
    let mut beams = Vec::new();
    let valid = beams_in_base_frame(cfg, scan, &mut beams);
    (nearest_among(cfg, &beams, motion), valid)
}

/// Per-scan bump detection with a latch per motion: a motion becomes blocked when its robust
/// distance is at or below its threshold (`stop_distance` for drives, `turn_stop_distance`
/// for rotations) and is cleared only once it exceeds the threshold plus `hysteresis`.
/// All motions are evaluated on every scan, so a motion's state is known before it starts.
#[derive(Debug, Clone)]
pub struct BumpDetector {
    cfg: ValidSafetyConfig,
    blocked: [bool; 4],
    last: Option<ScanReading>,
    /// Reused per scan to avoid an allocation at 40 Hz; the last accepted scan's beams
    /// while `beams_ok`.
    beams: Vec<BaseBeam>,
    beams_ok: bool,
    table: BeamTable,
}

impl BumpDetector {
    /// A detector with every motion clear.
    pub fn new(cfg: ValidSafetyConfig) -> Self {
        BumpDetector {
            cfg,
            blocked: [false; 4],
            last: None,
            beams: Vec::new(),
            beams_ok: false,
            table: BeamTable::default(),
        }
    }

    /// The stop threshold of a motion, m.
    pub fn threshold(&self, motion: Motion) -> f64 {
        match motion {
            Motion::RotateLeft | Motion::RotateRight => self.cfg.turn_stop_distance,
            _ => self.cfg.stop_distance,
        }
    }

    /// Checks one scan. A rejected scan leaves every latch and the last reading unchanged.
    pub fn process(&mut self, scan: &LaserScan) -> Result<ScanReading, ScanError> {
        validate_scan(scan)?;
        let valid_beams = beams_with_table(&self.cfg, scan, &mut self.table, &mut self.beams);
        // A scan without a valid beam overwrote the buffer: no verdict until the next one.
        self.beams_ok = valid_beams > 0;
        if valid_beams == 0 {
            return Err(ScanError::NoValidBeams);
        }
        let mut per_motion = [MotionReading::default(); 4];
        for (slot, motion) in Motion::CHECKED.into_iter().enumerate() {
            let nearest = nearest_among(&self.cfg, &self.beams, motion);
            let t = self.threshold(motion);
            let d = nearest.map_or(f64::INFINITY, |p| p.distance);
            if d <= t {
                self.blocked[slot] = true;
            } else if d > t + self.cfg.hysteresis {
                self.blocked[slot] = false;
            }
            per_motion[slot] = MotionReading {
                nearest,
                blocked: self.blocked[slot],
            };
        }
        let reading = ScanReading {
            stamp: scan.stamp,
            valid_beams,
            per_motion,
        };
        self.last = Some(reading.clone());
        Ok(reading)
    }

    /// Whether a motion is blocked after the last accepted scan (`Stationary` never is).
    pub fn is_blocked(&self, motion: Motion) -> bool {
        motion.slot().is_some_and(|s| self.blocked[s])
    }

    /// The last accepted scan's reading.
    pub fn last_reading(&self) -> Option<&ScanReading> {
        self.last.as_ref()
    }

    /// The laser's verdict on L, S and R from the last accepted scan
    /// ([`super::corridor`]): dense labels for the learner. `None` before a scan, or after
    /// a scan without a valid beam.
    pub fn corridor(&self) -> Option<super::corridor::CorridorLabels> {
        let stamp = self.last.as_ref()?.stamp;
        self.beams_ok
            .then(|| super::corridor::corridor_labels(&self.cfg, &self.beams, stamp))
    }

    /// The configuration in use.
    pub fn config(&self) -> &ValidSafetyConfig {
        &self.cfg
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::checked::Validate;
    use crate::geometry::Pose2D;
    use crate::safety::config::SafetyConfig;
    use std::f64::consts::PI;

    /// A Hokuyo-like scan: 270 deg at 0.25 deg (1081 beams), all +inf (nothing seen).
    fn open_scan() -> LaserScan {
        let n = 1081;
        let angle_min = -135f64.to_radians();
        let inc = 0.25f64.to_radians();
        LaserScan {
            stamp: 1.0,
            angle_min,
            angle_max: angle_min + (n - 1) as f64 * inc,
            angle_increment: inc,
            time_increment: 0.0,
            scan_time: 0.025,
            range_min: 0.02,
            range_max: 30.0,
            ranges: vec![f32::INFINITY; n],
            intensities: vec![],
        }
    }

    /// Puts a flat patch of `width` beams at `range` around laser bearing `deg`.
    fn patch(scan: &mut LaserScan, deg: f64, range: f32, width: usize) {
        let c = ((deg.to_radians() - scan.angle_min) / scan.angle_increment).round() as i64;
        let lo = c - (width as i64) / 2;
        for i in lo..lo + width as i64 {
            if i >= 0 && (i as usize) < scan.ranges.len() {
                scan.ranges[i as usize] = range;
            }
        }
    }

    fn det() -> BumpDetector {
        BumpDetector::new(ValidSafetyConfig::default())
    }

    /// Laser range at laser bearing 0 for which the forward distance is `d` (default mount).
    fn ahead_range(d: f64) -> f32 {
        let c = ValidSafetyConfig::default();
        (d + c.inflated_radius() - c.laser_pose.x) as f32
    }

    #[test]
    fn obstacle_straight_ahead_distance_is_footprint_aware() {
        let mut s = open_scan();
        patch(&mut s, 0.0, 1.15, 9);
        let (p, _) = nearest_in_path(&ValidSafetyConfig::default(), &s, Motion::Forward);
        let p = p.unwrap();
        // Laser at x = 0.2: the point is at x = 1.35; the inflated disc (0.35) reaches it
        // after 1.0 m.
        assert!((p.distance - 1.0).abs() < 1e-4, "{p:?}");
        assert!(p.bearing.abs() < 0.01);
    }

    #[test]
    fn stop_distance_boundary() {
        let cfg = ValidSafetyConfig::default();
        for (d, expect) in [
            (cfg.stop_distance - 0.01, true),
            (cfg.stop_distance - 1e-4, true),
            (cfg.stop_distance + 1e-3, false),
            (cfg.stop_distance + 0.02, false),
            (0.0, true),
            (-0.05, true),
        ] {
            let mut s = open_scan();
            patch(&mut s, 0.0, ahead_range(d), 9);
            let r = det().process(&s).unwrap();
            assert_eq!(r.motion(Motion::Forward).blocked, expect, "d = {d}");
        }
    }

    #[test]
    fn every_bearing_in_and_out_of_the_corridor() {
        // A small post 0.05 m from the robot's inflated edge, put at every base bearing the
        // laser can see, 1 deg apart. It must block Forward exactly when it is in the
        // straight sector and inside the corridor, computed independently here.
        let cfg = ValidSafetyConfig::default();
        let r_inf = cfg.inflated_radius();
        for deg in -180..180 {
            let b = (deg as f64).to_radians();
            // Base-frame point at distance (r_inf + 0.05) from the centre.
            let rho = r_inf + 0.05;
            let (px, py) = (rho * b.cos(), rho * b.sin());
            let (lx, ly) = (px - cfg.laser_pose.x, py - cfg.laser_pose.y);
            let lb = ly.atan2(lx);
            let mut s = open_scan();
            if lb < s.angle_min || lb > s.angle_max {
                continue; // outside the laser's field of view
            }
            patch(&mut s, lb.to_degrees(), lx.hypot(ly) as f32, 5);
            let r = det().process(&s).unwrap();
            let in_corridor = py.abs() <= r_inf && px >= 0.0;
            let d_expected = px - (r_inf * r_inf - py * py).max(0.0).sqrt();
            let expect = in_corridor && d_expected <= cfg.stop_distance;
            let got = r.motion(Motion::Forward);
            // Skip the few bearings whose patch straddles the corridor edge.
            let edge =
                (py.abs() - r_inf).abs() < 0.02 || (d_expected - cfg.stop_distance).abs() < 0.02;
            if !edge {
                assert_eq!(got.blocked, expect, "bearing {deg} deg: {got:?}");
            }
            // Rotation: the post is 0.05 m beyond the margin everywhere, so no turn blocks.
            assert!(!r.motion(Motion::RotateLeft).blocked, "{deg}");
            assert!(!r.motion(Motion::RotateRight).blocked, "{deg}");
        }
    }

    #[test]
    fn turn_sectors_and_disc_clearance() {
        let cfg = ValidSafetyConfig::default();
        // Something 0.03 m inside the margin at base bearing +60 deg (left-front).
        let b = 60f64.to_radians();
        let rho = cfg.inflated_radius() - 0.03;
        let (lx, ly) = (rho * b.cos() - cfg.laser_pose.x, rho * b.sin());
        let mut s = open_scan();
        patch(&mut s, ly.atan2(lx).to_degrees(), lx.hypot(ly) as f32, 5);
        let r = det().process(&s).unwrap();
        assert!(r.motion(Motion::RotateLeft).blocked);
        // The right-turn sector is [-135, 45] deg: +60 deg is outside it.
        assert!(!r.motion(Motion::RotateRight).blocked);
        let d = r.motion(Motion::RotateLeft).nearest.unwrap().distance;
        assert!((d + 0.03).abs() < 1e-3, "{d}");
    }

    #[test]
    fn single_and_double_beam_spikes_are_ignored() {
        let mut d = det();
        let close = ahead_range(0.05);
        for width in [1, 2] {
            let mut s = open_scan();
            patch(&mut s, 0.0, close, width);
            let r = d.process(&s).unwrap();
            assert!(!r.motion(Motion::Forward).blocked, "width {width}");
        }
        let mut s = open_scan();
        patch(&mut s, 0.0, close, 3);
        assert!(d.process(&s).unwrap().motion(Motion::Forward).blocked);
    }

    #[test]
    fn nan_is_transparent_but_out_of_range_is_ignored() {
        // Three close beams separated by NaNs still form a run of three.
        let mut s = open_scan();
        let c = 540;
        let c3 = ahead_range(0.05);
        for (k, v) in [c3, f32::NAN, c3, f32::NAN, c3].into_iter().enumerate() {
            s.ranges[c + k] = v;
        }
        assert!(det().process(&s).unwrap().motion(Motion::Forward).blocked);
        // Below range_min and above range_max are invalid: never a bump.
        let mut s = open_scan();
        patch(&mut s, 0.0, 0.01, 20);
        patch(&mut s, 10.0, 31.0, 20);
        let r = det().process(&s).unwrap();
        assert!(!r.motion(Motion::Forward).blocked);
        assert_eq!(r.valid_beams, 1081 - 40);
    }

    #[test]
    fn infinities_follow_rep_117() {
        // +inf everywhere: nothing in the path.
        let r = det().process(&open_scan()).unwrap();
        assert!(r
            .per_motion
            .iter()
            .all(|m| !m.blocked && m.nearest.is_none()));
        // -inf: too close to measure, an obstacle at range_min: inside the robot, a bump.
        let mut s = open_scan();
        patch(&mut s, 0.0, f32::NEG_INFINITY, 3);
        let r = det().process(&s).unwrap();
        assert!(r.motion(Motion::Forward).blocked);
        assert!(r.motion(Motion::RotateLeft).blocked);
        let d = r.motion(Motion::Forward).nearest.unwrap().distance;
        assert!(d < 0.0);
    }

    #[test]
    fn bad_scans_are_rejected() {
        let mut d = det();
        let mut s = open_scan();
        s.ranges.clear();
        assert_eq!(d.process(&s), Err(ScanError::Empty));
        let mut s = open_scan();
        s.ranges.pop();
        assert!(matches!(
            d.process(&s),
            Err(ScanError::AngleMismatch { len: 1080, .. })
        ));
        let mut s = open_scan();
        s.angle_max += s.angle_increment;
        assert!(matches!(
            d.process(&s),
            Err(ScanError::AngleMismatch { .. })
        ));
        let mut s = open_scan();
        s.angle_increment = 0.0;
        assert!(matches!(d.process(&s), Err(ScanError::BadIncrement(_))));
        let mut s = open_scan();
        s.angle_increment = -s.angle_increment;
        assert!(matches!(d.process(&s), Err(ScanError::BadIncrement(_))));
        let mut s = open_scan();
        s.range_max = 0.0;
        assert!(matches!(d.process(&s), Err(ScanError::BadHeader(_))));
        let mut s = open_scan();
        s.stamp = f64::NAN;
        assert!(matches!(d.process(&s), Err(ScanError::BadHeader(_))));
        let mut s = open_scan();
        s.ranges.iter_mut().for_each(|r| *r = f32::NAN);
        assert_eq!(d.process(&s), Err(ScanError::NoValidBeams));
        assert!(d.last_reading().is_none());
    }

    #[test]
    fn a_rejected_scan_leaves_the_latches_alone() {
        let mut d = det();
        let mut s = open_scan();
        patch(&mut s, 0.0, ahead_range(0.0), 9);
        assert!(d.process(&s).unwrap().motion(Motion::Forward).blocked);
        let mut blind = open_scan();
        blind.ranges.iter_mut().for_each(|r| *r = f32::NAN);
        assert_eq!(d.process(&blind), Err(ScanError::NoValidBeams));
        assert!(d.is_blocked(Motion::Forward));
        assert_eq!(d.last_reading().unwrap().stamp, s.stamp);
    }

    #[test]
    fn every_bearing_in_and_out_of_the_turn_sectors() {
        // A post inside the margin (0.02 m from the robot) at every base bearing the laser
        // sees: a turn blocks exactly when the bearing is in its sector.
        let cfg = ValidSafetyConfig::default();
        let left = cfg.turn_sector_for(true);
        let right = cfg.turn_sector_for(false);
        for deg in -180..180 {
            let b = (deg as f64).to_radians();
            let rho = cfg.robot_radius + 0.02;
            let (lx, ly) = (rho * b.cos() - cfg.laser_pose.x, rho * b.sin());
            let lb = ly.atan2(lx);
            let mut s = open_scan();
            if lb < s.angle_min + 0.01 || lb > s.angle_max - 0.01 {
                continue;
            }
            patch(&mut s, lb.to_degrees(), lx.hypot(ly) as f32, 3);
            let r = det().process(&s).unwrap();
            // Skip bearings within a degree of a sector edge (the patch spans 0.5 deg).
            let near_edge = [left.min, left.max, right.min, right.max]
                .iter()
                .any(|e| (crate::geometry::normalize_angle(b - e)).abs() < 1f64.to_radians());
            if near_edge {
                continue;
            }
            assert_eq!(
                r.motion(Motion::RotateLeft).blocked,
                left.contains(b),
                "{deg}"
            );
            assert_eq!(
                r.motion(Motion::RotateRight).blocked,
                right.contains(b),
                "{deg}"
            );
        }
    }

    mod props {
        use super::*;
        use proptest::prelude::*;

        fn beam() -> impl Strategy<Value = f32> {
            prop_oneof![
                4 => 0.0f32..8.0,
                1 => Just(f32::NAN),
                1 => Just(f32::INFINITY),
                1 => Just(f32::NEG_INFINITY),
                1 => 30.0f32..40.0,
            ]
        }

        /// Per-beam path distance computed directly, for comparison.
        fn raw_min(cfg: &ValidSafetyConfig, s: &LaserScan, m: Motion) -> Option<f64> {
            let mut beams = Vec::new();
            beams_in_base_frame(cfg, s, &mut beams);
            let sector = sector_of(cfg, m)?;
            beams
                .iter()
                .filter_map(|b| match *b {
                    BaseBeam::Point { x, y, bearing } if sector.contains(bearing) => {
                        path_distance(m, x, y, cfg.inflated_radius())
                    }
                    _ => None,
                })
                .reduce(f64::min)
        }

        /// [`nearest_among`] as first written (every window's maximum computed), to which
        /// the pruned one must agree bit for bit, bearing included.
        fn unpruned(cfg: &ValidSafetyConfig, beams: &[BaseBeam], m: Motion) -> Option<(u64, u64)> {
            let (sector, r, n) = (
                sector_of(cfg, m)?,
                cfg.inflated_radius(),
                cfg.min_consecutive_beams,
            );
            let mut win: Vec<(f64, f64)> = vec![(f64::INFINITY, f64::NAN); n];
            let (mut seen, mut best) = (0usize, None::<(f64, f64)>);
            for b in beams {
                let e = match *b {
                    BaseBeam::Invalid => continue,
                    BaseBeam::Free => (f64::INFINITY, f64::NAN),
                    BaseBeam::Point { x, y, bearing } => match path_distance(m, x, y, r) {
                        Some(d) if sector.contains(bearing) => (d, bearing),
                        _ => (f64::INFINITY, bearing),
                    },
                };
                win[seen % n] = e;
                seen += 1;
                let w = win.iter().fold((f64::NEG_INFINITY, f64::NAN), |a, b| {
                    if b.0 > a.0 {
                        *b
                    } else {
                        a
                    }
                });
                if seen >= n && w.0.is_finite() && best.is_none_or(|b| w.0 < b.0) {
                    best = Some(w);
                }
            }
            best.map(|(d, b)| (d.to_bits(), b.to_bits()))
        }

        proptest! {
            #[test]
            fn pruned_nearest_equals_unpruned(
                ranges in proptest::collection::vec(beam(), 1..300), n_min in 1usize..6
            ) {
                let n = ranges.len();
                let inc = if n > 1 { 270f64.to_radians() / (n - 1) as f64 } else { 0.01 };
                let s = LaserScan {
                    angle_min: -135f64.to_radians(),
                    angle_max: -135f64.to_radians() + (n - 1) as f64 * inc,
                    angle_increment: inc,
                    range_min: 0.02,
                    range_max: 30.0,
                    ranges,
                    ..LaserScan::default()
                };
                let cfg = SafetyConfig { min_consecutive_beams: n_min, ..SafetyConfig::default() }
                    .validate()
                    .unwrap();
                let mut beams = Vec::new();
                beams_in_base_frame(&cfg, &s, &mut beams);
                for m in Motion::CHECKED {
                    let got = nearest_among(&cfg, &beams, m)
                        .map(|p| (p.distance.to_bits(), p.bearing.to_bits()));
                    prop_assert_eq!(got, unpruned(&cfg, &beams, m));
                }
            }

            #[test]
            fn robust_distance_is_never_below_the_raw_minimum(
                ranges in proptest::collection::vec(beam(), 1..200)
            ) {
                let n = ranges.len();
                let inc = if n > 1 { 270f64.to_radians() / (n - 1) as f64 } else { 0.01 };
                let s = LaserScan {
                    angle_min: -135f64.to_radians(),
                    angle_max: -135f64.to_radians() + (n - 1) as f64 * inc,
                    angle_increment: inc,
                    range_min: 0.02,
                    range_max: 30.0,
                    ranges,
                    ..LaserScan::default()
                };
                let cfg = ValidSafetyConfig::default();
                let one = SafetyConfig { min_consecutive_beams: 1, ..SafetyConfig::default() }
                    .validate()
                    .unwrap();
                for m in Motion::CHECKED {
                    let (robust, _) = nearest_in_path(&cfg, &s, m);
                    let (single, _) = nearest_in_path(&one, &s, m);
                    let raw = raw_min(&cfg, &s, m);
                    // With one beam the robust distance is the plain minimum.
                    prop_assert_eq!(single.map(|p| p.distance), raw);
                    if let Some(p) = robust {
                        prop_assert!(p.distance >= raw.unwrap());
                    }
                }
            }
        }
    }

    #[test]
    fn clockwise_scans_are_accepted() {
        // One detector for both scans: its cached beam table must follow the geometry.
        let mut d = det();
        assert!(d.process(&open_scan()).is_ok());
        let mut s = open_scan();
        std::mem::swap(&mut s.angle_min, &mut s.angle_max);
        s.angle_increment = -s.angle_increment;
        // At laser bearing +30 deg, 0.25 m: base point (0.417, 0.125), bearing +16.7 deg.
        patch(&mut s, 30.0, 0.25, 5);
        let r = d.process(&s).unwrap();
        assert!(r.motion(Motion::Forward).blocked);
        let b = r
            .motion(Motion::Forward)
            .nearest
            .unwrap()
            .bearing
            .to_degrees();
        assert!((b - 16.7).abs() < 1.0, "{b}");
    }

    #[test]
    fn hysteresis_latches_until_clearly_clear() {
        let cfg = ValidSafetyConfig::default();
        let mut d = det();
        let at = |dist: f64| {
            let mut s = open_scan();
            patch(&mut s, 0.0, ahead_range(dist), 9);
            s
        };
        assert!(
            d.process(&at(cfg.stop_distance - 0.01))
                .unwrap()
                .motion(Motion::Forward)
                .blocked
        );
        // Just beyond the stop distance but inside the hysteresis band: still blocked.
        let mid = cfg.stop_distance + cfg.hysteresis / 2.0;
        assert!(d.process(&at(mid)).unwrap().motion(Motion::Forward).blocked);
        let far = cfg.stop_distance + cfg.hysteresis + 0.01;
        assert!(!d.process(&at(far)).unwrap().motion(Motion::Forward).blocked);
        // Coming back into the band from clear does not block.
        assert!(!d.process(&at(mid)).unwrap().motion(Motion::Forward).blocked);
    }

    #[test]
    fn rear_sector_checks_backward_motion() {
        // A laser mounted backwards at the rear, and a rear sector.
        let cfg = SafetyConfig {
            laser_pose: Pose2D::new(-0.2, 0.0, PI),
            rear_sector: Some(crate::safety::config::Sector::from_degrees(90.0, 270.0)),
            ..SafetyConfig::default()
        }
        .validate()
        .unwrap();
        let mut d = BumpDetector::new(cfg.clone());
        let mut s = open_scan();
        patch(&mut s, 0.0, (0.05 + cfg.inflated_radius() - 0.2) as f32, 7);
        let r = d.process(&s).unwrap();
        assert!(r.motion(Motion::Backward).blocked);
        assert!(!r.motion(Motion::Forward).blocked);
        let p = r.motion(Motion::Backward).nearest.unwrap();
        assert!((p.distance - 0.05).abs() < 1e-4, "{p:?}");
        assert!((p.bearing.abs() - PI).abs() < 0.01);
        // Without a rear sector nothing behind is ever checked.
        let r = det().process(&s).unwrap();
        assert!(r.motion(Motion::Backward).nearest.is_none());
    }

    #[test]
    fn bump_event_carries_the_move() {
        let mut s = open_scan();
        patch(&mut s, 0.0, ahead_range(0.02), 9);
        s.stamp = 12.5;
        let r = det().process(&s).unwrap();
        let e = r.bump(Motion::Forward, Action::Straight).unwrap();
        assert_eq!(e.stamp, 12.5);
        assert_eq!(e.interrupted, Action::Straight);
        assert!((e.distance - 0.02).abs() < 1e-4);
        assert!(r.bump(Motion::Stationary, Action::Straight).is_none());
    }
}
