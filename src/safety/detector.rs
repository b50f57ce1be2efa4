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

use super::beams::{beams_with_table, nearest_among, BaseBeam, BeamTable, Motion, Proximity};
use super::config::ValidSafetyConfig;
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
    use crate::safety::beams::{beams_in_base_frame, nearest_in_path, path_distance, sector_of};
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
