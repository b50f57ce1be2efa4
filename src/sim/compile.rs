//! Compiling a parsed map ([`WorldSpec`]) into the primitives the queries use: the checks
//! of the scene settings, and each wall and obstacle turned into segments and circles.
//!
//! [`World::from_spec`](super::World::from_spec) runs these in order and keeps the first
//! error, so a map's errors come out in file order.

use super::geom::{self, Circle, Segment, V2};
use super::spec::{invalid, Material, ObstacleSpec, StartSpec, WallSpec, WorldError, WorldSpec};
use serde_json::Value;

/// Coordinates far beyond any real site are typos (and would degrade the grid), metres.
const LIMIT: f64 = 1e6;

/// The lighting, floor, ceiling or sky, and the start list, checked before any shape.
pub(super) fn check_scene(spec: &WorldSpec) -> Result<(), WorldError> {
    let l = &spec.lighting;
    for (f, v) in [
        ("ambient", l.ambient),
        ("diffuse", l.diffuse),
        ("attenuation", l.attenuation),
    ] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(invalid(
                format!("lighting.{f}"),
                format!("must be >= 0 (got {v})"),
            ));
        }
    }
    check_pos("lighting.exposure", l.exposure)?;
    if l.ambient + l.diffuse <= 0.0 {
        return Err(invalid(
            "lighting",
            "ambient + diffuse must be > 0 (the world would be black)",
        ));
    }
    if let Some(v) = &l.variation {
        check_pos("lighting.variation.period_s", v.period_s)?;
        if !(0.0..1.0).contains(&(v.amplitude.abs() + v.flicker_amplitude.abs())) {
            return Err(invalid(
                "lighting.variation",
                "amplitude + flicker_amplitude must be below 1 (exposure would go negative)",
            ));
        }
        if v.flicker_amplitude != 0.0 {
            check_pos("lighting.variation.flicker_period_s", v.flicker_period_s)?;
        }
    }
    check_material("floor", &spec.floor)?;
    if let Some(c) = &spec.ceiling {
        check_pos("ceiling.height", c.height)?;
        if spec.sky.is_some() {
            return Err(invalid(
                "sky",
                "a world has either a ceiling or a sky, not both",
            ));
        }
    }
    if spec.starts.is_empty() {
        return Err(invalid("starts", "at least one start pose is needed"));
    }
    Ok(())
}

/// Radius of the round cap at each open end of a wall, metres (half a wall's thickness).
pub const WALL_CAP_RADIUS: f64 = 0.05;

/// What a primitive belongs to: its material and height.
#[derive(Debug, Clone, PartialEq)]
pub struct ShapeInfo {
    /// `walls[i]` or `obstacles[i]`, for messages.
    pub label: String,
    /// Surface.
    pub material: Material,
    /// Height, metres.
    pub height: f64,
    /// Seed of this shape's noise texture, so that two shapes do not share a pattern.
    pub texture_seed: u64,
}

/// The shapes compiled so far: one [`ShapeInfo`] per wall or obstacle, and the segments
/// and circles that carry its index.
#[derive(Debug, Default)]
pub(super) struct Primitives {
    /// One entry per wall, then per obstacle.
    pub(super) shapes: Vec<ShapeInfo>,
    /// All segment primitives.
    pub(super) segments: Vec<Segment>,
    /// All circle primitives.
    pub(super) circles: Vec<Circle>,
}

impl Primitives {
    /// Parses, checks and compiles `walls[i]`.
    pub(super) fn add_wall(&mut self, i: usize, raw: &Value) -> Result<(), WorldError> {
        let path = format!("walls[{i}]");
        let w: WallSpec = serde_json::from_value(raw.clone())
            .map_err(|e| WorldError::Json(format!("{path}: {e}")))?;
        check_pos(&format!("{path}.height"), w.height)?;
        check_material(&format!("{path}.material"), &w.material)?;
        if w.points.len() < 2 {
            return Err(invalid(
                format!("{path}.points"),
                "a wall needs at least two points",
            ));
        }
        let p = pts(&w.points);
        let n = p.len();
        let edges = if w.closed { n } else { n - 1 };
        let shape = self.shapes.len() as u32;
        let mut u = 0.0;
        for k in 0..edges {
            let (a, b) = (p[k], p[(k + 1) % n]);
            if a == b {
                return Err(invalid(
                    format!("{path}.points[{}]", (k + 1) % n),
                    "repeats the previous point",
                ));
            }
            self.segments.push(Segment {
                a,
                b,
                shape,
                two_sided: true,
                u0: u,
            });
            u += b.minus(a).norm();
        }
        if !w.closed {
            // A wall is a zero-width segment: seen end-on, no laser beam or camera ray
            // would ever hit it, and a robot driving at its tip would bump blind. A
            // round cap of the wall's half thickness at each open end makes the tip
            // visible, as a real wall's end face is.
            for end in [p[0], p[n - 1]] {
                self.circles.push(Circle {
                    c: end,
                    r: WALL_CAP_RADIUS,
                    shape,
                });
            }
        }
        self.push_shape(path, w.material, w.height);
        Ok(())
    }

    /// Parses, checks and compiles `obstacles[i]`.
    pub(super) fn add_obstacle(&mut self, i: usize, raw: &Value) -> Result<(), WorldError> {
        let path = format!("obstacles[{i}]");
        let o: ObstacleSpec = serde_json::from_value(raw.clone())
            .map_err(|e| WorldError::Json(format!("{path}: {e}")))?;
        let (material, height) = self.add_outline(&path, &o)?;
        check_pos(&format!("{path}.height"), height)?;
        check_material(&format!("{path}.material"), &material)?;
        self.push_shape(path, material, height);
        Ok(())
    }

    /// The outline of obstacle `o` (at `path`) as primitives of the next shape; its
    /// material and height, checked by the caller.
    fn add_outline(&mut self, path: &str, o: &ObstacleSpec) -> Result<(Material, f64), WorldError> {
        let shape = self.shapes.len() as u32;
        Ok(match o {
            ObstacleSpec::Box {
                center,
                size,
                angle_deg,
                height,
                material,
            } => {
                check_pos(&format!("{path}.size[0]"), size[0])?;
                check_pos(&format!("{path}.size[1]"), size[1])?;
                let (s, c) = angle_deg.to_radians().sin_cos();
                let (hx, hy) = (size[0] / 2.0, size[1] / 2.0);
                let ctr = V2::new(center[0], center[1]);
                // Counter-clockwise corners.
                let corners: Vec<V2> = [(-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy)]
                    .iter()
                    .map(|&(x, y)| ctr.plus(V2::new(x, y).rotate(s, c)))
                    .collect();
                push_closed(&mut self.segments, &corners, shape);
                (*material, *height)
            }
            ObstacleSpec::Cylinder {
                center,
                radius,
                height,
                material,
            } => {
                check_pos(&format!("{path}.radius"), *radius)?;
                self.circles.push(Circle {
                    c: V2::new(center[0], center[1]),
                    r: *radius,
                    shape,
                });
                (*material, *height)
            }
            ObstacleSpec::Polygon {
                points,
                height,
                material,
            } => {
                let p = simple_polygon(path, points)?;
                push_closed(&mut self.segments, &p, shape);
                (*material, *height)
            }
        })
    }

    fn push_shape(&mut self, label: String, material: Material, height: f64) {
        let texture_seed = self.shapes.len() as u64;
        self.shapes.push(ShapeInfo {
            label,
            material,
            height,
            texture_seed,
        });
    }

    /// Axis-aligned bounds of all primitives: (min, max).
    pub(super) fn bounds(&self) -> (V2, V2) {
        let mut lo = V2::new(f64::INFINITY, f64::INFINITY);
        let mut hi = V2::new(f64::NEG_INFINITY, f64::NEG_INFINITY);
        let mut grow = |p: V2, r: f64| {
            lo = V2::new(lo.x.min(p.x - r), lo.y.min(p.y - r));
            hi = V2::new(hi.x.max(p.x + r), hi.y.max(p.y + r));
        };
        for s in &self.segments {
            grow(s.a, 0.0);
            grow(s.b, 0.0);
        }
        for c in &self.circles {
            grow(c.c, c.r);
        }
        (lo, hi)
    }

    /// Refuses coordinates beyond [`LIMIT`], in a shape (the first one found) or a start.
    pub(super) fn check_coordinates(&self, starts: &[StartSpec]) -> Result<(), WorldError> {
        let far = |p: V2| !(p.x.abs() <= LIMIT && p.y.abs() <= LIMIT);
        let bad = self
            .segments
            .iter()
            .find(|s| far(s.a) || far(s.b))
            .map(|s| s.shape)
            .or_else(|| {
                self.circles
                    .iter()
                    .find(|c| far(c.c) || c.r > LIMIT)
                    .map(|c| c.shape)
            });
        if let Some(k) = bad {
            return Err(invalid(
                self.shapes[k as usize].label.clone(),
                format!("coordinates must be within +-{LIMIT} m"),
            ));
        }
        for (i, st) in starts.iter().enumerate() {
            if far(V2::new(st.x, st.y)) {
                return Err(invalid(
                    format!("starts[{i}]"),
                    format!("coordinates must be within +-{LIMIT} m"),
                ));
            }
        }
        Ok(())
    }
}

/// The points of a polygon obstacle at `path`, counter-clockwise; refused when fewer than
/// three, self-intersecting or without area.
fn simple_polygon(path: &str, points: &[[f64; 2]]) -> Result<Vec<V2>, WorldError> {
    if points.len() < 3 {
        return Err(invalid(
            format!("{path}.points"),
            "a polygon needs at least three points",
        ));
    }
    let mut p = pts(points);
    if let Some((e1, e2)) = geom::self_intersection(&p) {
        return Err(invalid(
            format!("{path}.points"),
            format!("edges {e1} and {e2} cross (the polygon must be simple)"),
        ));
    }
    let a2 = geom::signed_area2(&p);
    if a2.abs() < 1e-9 {
        return Err(invalid(format!("{path}.points"), "the polygon has no area"));
    }
    if a2 < 0.0 {
        p.reverse();
    }
    Ok(p)
}

/// Refuses anything but a finite, positive value at `path`.
fn check_pos(path: &str, v: f64) -> Result<(), WorldError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(invalid(
            path,
            format!("must be a positive number (got {v})"),
        ))
    }
}

/// Refuses a material whose texture settings are out of range.
fn check_material(path: &str, m: &Material) -> Result<(), WorldError> {
    check_pos(&format!("{path}.texture_scale"), m.texture_scale)?;
    if !(0.0..=1.0).contains(&m.texture_contrast) {
        return Err(invalid(
            format!("{path}.texture_contrast"),
            format!("must be in [0, 1] (got {})", m.texture_contrast),
        ));
    }
    Ok(())
}

/// Map-file points as vectors.
fn pts(v: &[[f64; 2]]) -> Vec<V2> {
    v.iter().map(|p| V2::new(p[0], p[1])).collect()
}

/// The edges of the closed outline `p` (counter-clockwise), one-sided, of shape `shape`.
fn push_closed(segments: &mut Vec<Segment>, p: &[V2], shape: u32) {
    let n = p.len();
    let mut u = 0.0;
    for k in 0..n {
        let (a, b) = (p[k], p[(k + 1) % n]);
        segments.push(Segment {
            a,
            b,
            shape,
            two_sided: false,
            u0: u,
        });
        u += b.minus(a).norm();
    }
}
