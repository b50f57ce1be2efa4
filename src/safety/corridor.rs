//! Dense self-supervision from the laser: at a decision pose, would each move (L, S, R)
//! complete without the safety layer declaring a bump? The answer labels all three heads at
//! every decision, not just the head of the move taken (README, "Dense self-supervision").
//!
//! It is the bump test of [`super::detector`] applied ahead of time: for move k, the beams
//! are turned into the frame the robot would have after the move's in-place rotation, and
//! the robust forward distance ([`nearest_among`], the detector's own) must exceed the drive
//! (`move_delta`) plus `stop_distance`, the point where the detector would stop the drive.
//! L and R must also be able to rotate: the in-place rotation's disc clearance must exceed
//! `turn_stop_distance`, as the detector checks during the turn. Nothing else is learnt from
//! the laser: it stays a bump sensor, now asked about three moves instead of one.

use super::beams::{nearest_among, BaseBeam, Motion};
use super::config::ValidSafetyConfig;
use crate::action::{Action, NUM_ACTIONS};
use crate::learn::Labels;
use serde::{Deserialize, Serialize};

/// The laser's verdict on every move from one scan.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CorridorLabels {
    /// Stamp of the scan, s.
    pub stamp: f64,
    /// Per move (L, S, R): the move would complete without a bump.
    pub free: [bool; NUM_ACTIONS],
    /// Per move: the robust free travel along the move's heading after its rotation, m
    /// (+inf: nothing in the corridor). Free needs more than `move_delta + stop_distance`.
    pub clearance: [f64; NUM_ACTIONS],
}

impl CorridorLabels {
    /// As the learner's labels: every move labelled.
    pub fn labels(&self) -> Labels {
        Labels(self.free.map(Some))
    }
}

/// The beams as seen after turning in place by `phi` (rad, counter-clockwise).
fn rotated(beams: &[BaseBeam], phi: f64) -> Vec<BaseBeam> {
    let (s, c) = phi.sin_cos();
    beams
        .iter()
        .map(|b| match *b {
            BaseBeam::Point { x, y, bearing } => BaseBeam::Point {
                x: x * c + y * s,
                y: -x * s + y * c,
                bearing: bearing - phi,
            },
            other => other,
        })
        .collect()
}

/// The verdict on every move from the base-frame beams of one scan (stamp `stamp`).
///
/// ```
/// use radae_nav::safety::corridor::corridor_labels;
/// use radae_nav::safety::beams::BaseBeam;
/// use radae_nav::checked::Validate;
/// use radae_nav::safety::SafetyConfig;
/// let cfg = SafetyConfig::default().validate().unwrap();
/// // A wall 0.8 m ahead across the whole front: along the diagonals it is 1.13 m away,
/// // still short of the 1 m drive plus the stop distance and the footprint: a trap.
/// let beams: Vec<BaseBeam> = (-100..=100)
///     .map(|i| {
///         let y = i as f64 * 0.05;
///         BaseBeam::Point { x: 0.8, y, bearing: y.atan2(0.8) }
///     })
///     .collect();
/// let v = corridor_labels(&cfg, &beams, 0.0);
/// assert_eq!(v.free, [false, false, false]);
/// ```
pub fn corridor_labels(cfg: &ValidSafetyConfig, beams: &[BaseBeam], stamp: f64) -> CorridorLabels {
    let need = cfg.move_delta + cfg.stop_distance;
    let mut free = [false; NUM_ACTIONS];
    let mut clearance = [f64::INFINITY; NUM_ACTIONS];
    for a in Action::ALL {
        let phi = a.rotation(cfg.turn_angle);
        let turned;
        let view = if phi == 0.0 {
            beams
        } else {
            turned = rotated(beams, phi);
            &turned
        };
        let d = nearest_among(cfg, view, Motion::Forward).map_or(f64::INFINITY, |p| p.distance);
        let turn_ok = match a {
            Action::Straight => true,
            _ => {
                let m = if phi > 0.0 {
                    Motion::RotateLeft
                } else {
                    Motion::RotateRight
                };
                nearest_among(cfg, beams, m).map_or(f64::INFINITY, |p| p.distance)
                    > cfg.turn_stop_distance
            }
        };
        clearance[a.index()] = d;
        free[a.index()] = turn_ok && d > need;
    }
    CorridorLabels {
        stamp,
        free,
        clearance,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::checked::Validate;
    use crate::safety::SafetyConfig;

    fn cfg() -> ValidSafetyConfig {
        SafetyConfig::default().validate().unwrap()
    }

    /// Points every 1 cm along the segment from (x0, y0) to (x1, y1) in the base frame.
    fn wall(x0: f64, y0: f64, x1: f64, y1: f64) -> Vec<BaseBeam> {
        let n = (((x1 - x0).hypot(y1 - y0)) / 0.01).ceil() as usize;
        (0..=n)
            .map(|i| {
                let t = i as f64 / n as f64;
                let (x, y) = (x0 + t * (x1 - x0), y0 + t * (y1 - y0));
                BaseBeam::Point {
                    x,
                    y,
                    bearing: y.atan2(x),
                }
            })
            .collect()
    }

    #[test]
    fn open_space_frees_every_move() {
        let c = cfg();
        let beams = vec![BaseBeam::Free; 50];
        let v = corridor_labels(&c, &beams, 1.5);
        assert_eq!(v.free, [true; 3]);
        assert_eq!(v.stamp, 1.5);
        assert!(v.clearance.iter().all(|d| d.is_infinite()));
        assert_eq!(v.labels(), Labels([Some(true); 3]));
    }

    #[test]
    fn a_wall_ahead_blocks_straight_only_when_within_the_move() {
        let c = cfg();
        let r = c.inflated_radius();
        let need = c.move_delta + c.stop_distance;
        // A short wall straight ahead (|y| <= 0.3): S's corridor, not the diagonals'.
        // Its forward distance is x - sqrt(R^2 - y^2) at y = 0: x - R.
        for (x, free) in [(need + r - 0.02, false), (need + r + 0.02, true)] {
            let v = corridor_labels(&c, &wall(x, -0.3, x, 0.3), 0.0);
            assert_eq!(v.free[1], free, "wall at {x}: S");
            // The robust distance is the worst of 3 neighbouring beams, 1 cm apart: within 1 mm.
            assert!((v.clearance[1] - (x - r)).abs() < 1e-3);
            assert_eq!((v.free[0], v.free[2]), (true, true), "wall at {x}: L, R");
        }
    }

    #[test]
    fn a_wall_on_one_side_blocks_that_diagonal() {
        let c = cfg();
        // A wall along the left diagonal, 0.9 m out at 45 deg, spanning the corridor.
        let (s, co) = std::f64::consts::FRAC_PI_4.sin_cos();
        let (cx, cy) = (0.9 * co, 0.9 * s);
        let left = wall(cx + 0.3 * s, cy - 0.3 * co, cx - 0.3 * s, cy + 0.3 * co);
        let v = corridor_labels(&c, &left, 0.0);
        assert_eq!(v.free, [false, true, true]);
        // Mirrored to the right.
        let right: Vec<BaseBeam> = left
            .iter()
            .map(|b| match *b {
                BaseBeam::Point { x, y, bearing } => BaseBeam::Point {
                    x,
                    y: -y,
                    bearing: -bearing,
                },
                o => o,
            })
            .collect();
        assert_eq!(corridor_labels(&c, &right, 0.0).free, [true, true, false]);
    }

    #[test]
    fn the_corridor_edge_is_the_inflated_radius() {
        let c = cfg();
        let r = c.inflated_radius();
        // A long wall parallel to the heading: inside the corridor's half-width it blocks
        // S, just outside it does not.
        for (y, free) in [(r - 0.02, false), (r + 0.02, true)] {
            let v = corridor_labels(&c, &wall(0.3, y, 2.5, y), 0.0);
            assert_eq!(v.free[1], free, "wall at y = {y}");
        }
    }

    #[test]
    fn something_inside_the_margin_blocks_the_turn_towards_it() {
        let c = cfg();
        // Returns just left of the robot (bearing 90 deg), inside the margin: the left turn's
        // sector (-45..135 deg) sees them, the right turn's (-135..45) does not, and after a
        // right turn they lie behind the drive's sector.
        let r = c.inflated_radius();
        let beside = wall(-0.02, r - 0.02, 0.02, r - 0.02);
        let v = corridor_labels(&c, &beside, 0.0);
        assert!(!v.free[0], "{v:?}");
        assert!(v.free[2], "{v:?}");
    }
}
