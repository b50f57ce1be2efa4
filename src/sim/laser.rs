//! The Hokuyo-like laser: exact ranges by projecting primitives onto the beam fan.
//!
//! Instead of marching each of the 1081 beams through space, each primitive near enough to
//! matter is projected once onto the fan of beam angles (two `atan2` per segment, one per
//! circle) and only the beams it covers are intersected with it, keeping the nearest range
//! per beam (a 1-D z-buffer in angle). Primitives come from the world's grid, nearest ring
//! first, and the scan stops once every beam has a return nearer than anything left (or
//! the range limit is passed). The beam directions are a table in the laser frame,
//! rotated once per scan.

use super::geom::{Circle, Segment, V2};
use super::grid::Visit;
use super::world::World;
use std::f64::consts::TAU;

/// Laser model parameters (defaults: a Hokuyo UTM-30LX).
#[derive(Debug, Clone, PartialEq)]
pub struct LaserConfig {
    /// Mounting point ahead of the robot centre, metres (on the robot's x axis, facing
    /// forward). Default 0.2 m: at the front, inside the 0.25 m disc.
    pub mount_x: f64,
    /// Height of the scan plane, metres (documentation only: the 2-D world has every
    /// shape reach the floor, so the laser sees every shape whatever its height).
    pub mount_height: f64,
    /// Number of beams; default 1081.
    pub beams: usize,
    /// Bearing of the first beam, radians; default -135 deg.
    pub angle_min: f64,
    /// Bearing of the last beam, radians; default +135 deg.
    pub angle_max: f64,
    /// Minimum range, metres; default 0.1.
    pub range_min: f64,
    /// Maximum range, metres; default 30.
    pub range_max: f64,
    /// Standard deviation of the Gaussian range noise, metres; default 0.01 (0 = exact).
    pub noise_sigma: f64,
    /// Scan rate, Hz; default 40.
    pub rate_hz: f64,
    /// Angular steps per full mirror revolution (1440 for the UTM-30LX), which sets
    /// `time_increment = 1 / (rate_hz * steps_per_revolution)`.
    pub steps_per_revolution: usize,
}

impl Default for LaserConfig {
    fn default() -> Self {
        LaserConfig {
            mount_x: 0.2,
            mount_height: 0.2,
            beams: 1081,
            angle_min: -135f64.to_radians(),
            angle_max: 135f64.to_radians(),
            range_min: 0.1,
            range_max: 30.0,
            noise_sigma: 0.01,
            rate_hz: 40.0,
            steps_per_revolution: 1440,
        }
    }
}

impl LaserConfig {
    /// Angle between beams, radians.
    pub fn angle_increment(&self) -> f64 {
        (self.angle_max - self.angle_min) / (self.beams - 1) as f64
    }

    /// Beam unit vectors in the laser frame.
    pub fn beam_table(&self) -> Vec<V2> {
        let inc = self.angle_increment();
        (0..self.beams)
            .map(|i| V2::from_angle(self.angle_min + i as f64 * inc))
            .collect()
    }
}

/// One cast of a fan of beams: where from, and which beams.
#[derive(Debug, Clone, Copy)]
pub struct Beams<'a> {
    /// The laser's position in the world frame.
    pub origin: V2,
    /// The laser's heading in the world frame, radians.
    pub heading: f64,
    /// Bearing of the first beam in the laser frame, radians.
    pub angle_min: f64,
    /// Angle between beams, radians.
    pub inc: f64,
    /// Beam unit vectors in the laser frame, `angle_min + i * inc`
    /// ([`LaserConfig::beam_table`]).
    pub table: &'a [V2],
    /// No return farther than this, metres (`f64::INFINITY`: no limit).
    pub max_range: f64,
}

/// Exact ranges (metres, `f64::INFINITY` where no shape is hit within `max_range`) of
/// `beams`, into `out`. Primitives are visited nearest first through the world's grid,
/// stopping once every beam has a return nearer than anything left.
pub fn cast(world: &World, beams: &Beams, out: &mut Vec<f64>) {
    let Beams {
        origin,
        heading,
        angle_min,
        inc,
        table,
        max_range,
    } = *beams;
    let n = table.len();
    out.clear();
    out.resize(n, f64::INFINITY);
    if n == 0 {
        return;
    }
    let (s, c) = heading.sin_cos();
    let dirs: Vec<V2> = table.iter().map(|d| d.rotate(s, c)).collect();
    let base = heading + angle_min;
    // Bearing relative to the first beam, in [0, 2 pi).
    let rel = |p: V2| (p.y.atan2(p.x) - base).rem_euclid(TAU);
    let fan = inc * (n - 1) as f64;
    world.grid.visit(origin, |v| {
        match v {
            Visit::Seg(k) => seg_hits(&world.segments[k], origin, &dirs, &rel, inc, fan, out),
            Visit::Circle(k) => circle_hits(&world.circles[k], origin, &dirs, &rel, inc, fan, out),
            Visit::Ring(d) => return d >= max_range || out.iter().all(|&r| r <= d),
        }
        false
    });
}

/// Lowers the ranges of the beams that hit segment `seg`.
#[inline]
fn seg_hits(
    seg: &Segment,
    origin: V2,
    dirs: &[V2],
    rel: &impl Fn(V2) -> f64,
    inc: f64,
    fan: f64,
    out: &mut [f64],
) {
    let n = dirs.len();
    {
        let a = seg.a.minus(origin);
        let b = seg.b.minus(origin);
        let e = b.minus(a);
        let cr = a.cross(b);
        let span = cr.atan2(a.dot(b));
        let (lo, span) = if span >= 0.0 {
            (rel(a), span)
        } else {
            (rel(b), -span)
        };
        let num = a.cross(e);
        for (i0, i1) in beam_ranges(lo, span, inc, fan, n) {
            for i in i0..i1 {
                let d = dirs[i];
                let den = d.cross(e);
                if den == 0.0 {
                    continue;
                }
                let t = num / den;
                let sp = a.cross(d) / den;
                if t > 0.0 && (-1e-9..=1.0 + 1e-9).contains(&sp) && t < out[i] {
                    out[i] = t;
                }
            }
        }
    }
}

/// Lowers the ranges of the beams that hit circle `circ`.
#[inline]
fn circle_hits(
    circ: &Circle,
    origin: V2,
    dirs: &[V2],
    rel: &impl Fn(V2) -> f64,
    inc: f64,
    fan: f64,
    out: &mut [f64],
) {
    let n = dirs.len();
    {
        let cc = circ.c.minus(origin);
        let d2 = cc.norm2();
        let r2 = circ.r * circ.r;
        if d2 <= r2 {
            return;
        }
        let half = (circ.r / d2.sqrt()).min(1.0).asin();
        let lo = (rel(cc) - half).rem_euclid(TAU);
        for (i0, i1) in beam_ranges(lo, 2.0 * half, inc, fan, n) {
            for i in i0..i1 {
                let d = dirs[i];
                let b = cc.dot(d);
                let perp2 = d2 - b * b;
                if b > 0.0 && perp2 <= r2 {
                    let t = b - (r2 - perp2).sqrt();
                    if t < out[i] {
                        out[i] = t;
                    }
                }
            }
        }
    }
}

/// Index ranges `[i0, i1)` of the beams (bearing `i * inc`, `0 <= i < n`, fan width `fan`)
/// whose bearing lies in `[lo, lo + span]` (bearings in `[0, 2 pi)`, `span < 2 pi`), widened
/// by one beam each side so that rounding never leaves a gap at a corner: the caller
/// checks each beam exactly.
#[inline]
fn beam_ranges(
    lo: f64,
    span: f64,
    inc: f64,
    fan: f64,
    n: usize,
) -> impl Iterator<Item = (usize, usize)> {
    let one = move |a: f64, b: f64| {
        if b < -inc || a > fan + inc {
            return None;
        }
        let i0 = ((a / inc).floor() - 1.0).max(0.0) as usize;
        let i1 = (((b / inc).ceil() + 2.0).max(0.0) as usize).min(n);
        (i0 < i1).then_some((i0, i1))
    };
    let hi = lo + span;
    let (first, second) = if hi < TAU {
        (one(lo, hi), None)
    } else {
        (one(lo, TAU), one(0.0, hi - TAU))
    };
    // A range ending just below 2 pi is also just below beam 0.
    let third = if hi > TAU - inc && hi < TAU {
        one(0.0, 0.0)
    } else {
        None
    };
    first.into_iter().chain(second).chain(third)
}
