//! Beam geometry for the bump test: a scan's beams read per REP 117 into the base frame
//! ([`BaseBeam`]), the footprint swept by each [`Motion`], and the robust nearest return in
//! that path ([`nearest_among`]). The per-scan [`super::detector::BumpDetector`] and the
//! ahead-of-time move labels of [`super::corridor`] both ask these questions, so they live
//! here, below both.

use super::config::{Sector, ValidSafetyConfig};
use crate::sensors::LaserScan;
use serde::{Deserialize, Serialize};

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
    /// The motions the detector checks on every scan, in [`ScanReading::per_motion`](super::detector::ScanReading::per_motion) order.
    pub const CHECKED: [Motion; 4] = [
        Motion::Forward,
        Motion::Backward,
        Motion::RotateLeft,
        Motion::RotateRight,
    ];

    /// The index of this motion in [`Motion::CHECKED`], `None` for `Stationary`.
    pub(crate) fn slot(self) -> Option<usize> {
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

/// Footprint-aware distance of a base-frame point for one motion, or `None` when the point is
/// not in that motion's path. `r` is the inflated radius.
pub(crate) fn path_distance(motion: Motion, x: f64, y: f64, r: f64) -> Option<f64> {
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
/// number of valid beams. Assumes a scan that passed [`validate_scan`](super::detector::validate_scan).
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
pub(crate) fn sector_of(cfg: &ValidSafetyConfig, motion: Motion) -> Option<Sector> {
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
/// number of valid beams. Assumes a scan that passed [`validate_scan`](super::detector::validate_scan).
pub fn nearest_in_path(
    cfg: &ValidSafetyConfig,
    scan: &LaserScan,
    motion: Motion,
) -> (Option<Proximity>, usize) {
    let mut beams = Vec::new();
    let valid = beams_in_base_frame(cfg, scan, &mut beams);
    (nearest_among(cfg, &beams, motion), valid)
}
