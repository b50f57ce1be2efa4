//! Planar primitives of the simulator and their exact intersection queries.
//!
//! Every shape of a world is reduced to two primitives: line segments (walls, box and
//! polygon edges) and circles (cylinders). All queries here are closed-form; the
//! rendering and contact code build on them.

/// A 2-D vector or point, metres.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct V2 {
    /// x, metres.
    pub x: f64,
    /// y, metres.
    pub y: f64,
}

impl V2 {
    /// A vector from its parts.
    #[inline]
    pub const fn new(x: f64, y: f64) -> V2 {
        V2 { x, y }
    }
    /// Dot product.
    #[inline]
    pub fn dot(self, o: V2) -> f64 {
        self.x * o.x + self.y * o.y
    }
    /// z of the 3-D cross product (positive when `o` is counter-clockwise of `self`).
    #[inline]
    pub fn cross(self, o: V2) -> f64 {
        self.x * o.y - self.y * o.x
    }
    /// Euclidean length.
    #[inline]
    pub fn norm(self) -> f64 {
        self.x.hypot(self.y)
    }
    /// Squared length.
    #[inline]
    pub fn norm2(self) -> f64 {
        self.dot(self)
    }
    /// Difference `self - o`.
    #[inline]
    pub fn minus(self, o: V2) -> V2 {
        V2::new(self.x - o.x, self.y - o.y)
    }
    /// Sum `self + o`.
    #[inline]
    pub fn plus(self, o: V2) -> V2 {
        V2::new(self.x + o.x, self.y + o.y)
    }
    /// Scaled by `k`.
    #[inline]
    pub fn scale(self, k: f64) -> V2 {
        V2::new(self.x * k, self.y * k)
    }
    /// Rotated counter-clockwise by the angle whose sine and cosine are given.
    #[inline]
    pub fn rotate(self, s: f64, c: f64) -> V2 {
        V2::new(c * self.x - s * self.y, s * self.x + c * self.y)
    }
    /// The unit vector at heading `theta`.
    #[inline]
    pub fn from_angle(theta: f64) -> V2 {
        let (s, c) = theta.sin_cos();
        V2::new(c, s)
    }
}

/// A segment primitive, with the index of the obstacle it belongs to.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    /// Start point.
    pub a: V2,
    /// End point.
    pub b: V2,
    /// Index into the world's shape list (material, height).
    pub shape: u32,
    /// Walls are seen from both sides; edges of closed shapes only from outside
    /// (their points run counter-clockwise, so the outside is on the right of a->b).
    pub two_sided: bool,
    /// Texture coordinate (metres along the outline) at `a`, so textures run on across
    /// the corners of a polygon.
    pub u0: f64,
}

/// A circle primitive (a cylinder seen from above).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Circle {
    /// Centre.
    pub c: V2,
    /// Radius, metres.
    pub r: f64,
    /// Index into the world's shape list.
    pub shape: u32,
}

/// Distance from point `p` to segment `ab`.
pub fn dist_point_segment(p: V2, a: V2, b: V2) -> f64 {
    p.minus(closest_on_segment(p, a, b)).norm()
}

/// Whether segments `ab` and `cd` intersect (touching counts).
pub fn segments_intersect(a: V2, b: V2, c: V2, d: V2) -> bool {
    let d1 = b.minus(a).cross(c.minus(a));
    let d2 = b.minus(a).cross(d.minus(a));
    let d3 = d.minus(c).cross(a.minus(c));
    let d4 = d.minus(c).cross(b.minus(c));
    if ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0))
        && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0))
    {
        return true;
    }
    let on = |p: V2, q: V2, r: V2, d: f64| {
        d == 0.0
            && r.x >= p.x.min(q.x)
            && r.x <= p.x.max(q.x)
            && r.y >= p.y.min(q.y)
            && r.y <= p.y.max(q.y)
    };
    on(a, b, c, d1) || on(a, b, d, d2) || on(c, d, a, d3) || on(c, d, b, d4)
}

/// Distance between segments `ab` and `cd` (0 if they intersect).
pub fn dist_segment_segment(a: V2, b: V2, c: V2, d: V2) -> f64 {
    if segments_intersect(a, b, c, d) {
        return 0.0;
    }
    dist_point_segment(a, c, d)
        .min(dist_point_segment(b, c, d))
        .min(dist_point_segment(c, a, b))
        .min(dist_point_segment(d, a, b))
}

/// First parameter `t >= 0` at which the ray `o + t d` meets segment `ab`, if any.
/// `d` need not be a unit vector: `t` is in units of `|d|`.
#[inline]
pub fn ray_segment(o: V2, d: V2, a: V2, b: V2) -> Option<f64> {
    let e = b.minus(a);
    let den = d.cross(e);
    if den == 0.0 {
        return None;
    }
    let ao = a.minus(o);
    let t = ao.cross(e) / den;
    let s = ao.cross(d) / den;
    (t >= 0.0 && (0.0..=1.0).contains(&s)).then_some(t)
}

/// First parameter `t >= 0` at which the ray `o + t d` (unit `d`) meets the circle of
/// centre `c` and radius `r`; 0 if `o` is inside.
#[inline]
pub fn ray_circle(o: V2, d: V2, c: V2, r: f64) -> Option<f64> {
    let oc = c.minus(o);
    let b = oc.dot(d);
    let c2 = oc.norm2() - r * r;
    if c2 <= 0.0 {
        return Some(0.0);
    }
    if b <= 0.0 {
        return None;
    }
    let disc = b * b - c2;
    if disc < 0.0 {
        return None;
    }
    Some(b - disc.sqrt())
}

/// Closest point of segment `ab` to `p`.
pub fn closest_on_segment(p: V2, a: V2, b: V2) -> V2 {
    let e = b.minus(a);
    let l2 = e.norm2();
    let t = if l2 > 0.0 {
        (p.minus(a).dot(e) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    a.plus(e.scale(t))
}

/// Verdict for a disc that already touches a convex shape whose nearest point is `q`:
/// blocked at once (`Some(0)`) if moving along `d` brings it closer, else never blocked
/// by that shape (distance to a convex set only grows once it starts growing). Without
/// this rule a move ending exactly at touching distance would leave the robot unable to
/// move in any direction.
fn touching(o: V2, d: V2, q: V2) -> Option<f64> {
    let away = o.minus(q);
    if away.norm2() < 1e-18 || away.dot(d) < 0.0 {
        Some(0.0)
    } else {
        None
    }
}

/// Distance a disc of radius `rad` centred at `o` can travel along unit direction `d`
/// before touching segment `ab` (`None` if never). A disc that already touches or
/// overlaps the segment gets 0 if it moves closer and `None` if it does not.
///
/// This is a ray cast against the segment grown by `rad` (a capsule): two offset edges
/// and two end circles.
pub fn sweep_disc_segment(o: V2, d: V2, rad: f64, a: V2, b: V2) -> Option<f64> {
    if dist_point_segment(o, a, b) <= rad {
        return touching(o, d, closest_on_segment(o, a, b));
    }
    let e = b.minus(a);
    let len = e.norm();
    let mut best: Option<f64> = None;
    let mut take = |t: Option<f64>| {
        if let Some(t) = t {
            best = Some(best.map_or(t, |b: f64| b.min(t)));
        }
    };
    take(ray_circle(o, d, a, rad));
    take(ray_circle(o, d, b, rad));
    if len > 0.0 {
        let n = V2::new(-e.y / len, e.x / len).scale(rad);
        take(ray_segment(o, d, a.plus(n), b.plus(n)));
        take(ray_segment(o, d, a.minus(n), b.minus(n)));
    }
    best
}

/// Distance a disc of radius `rad` at `o` can travel along unit `d` before touching the
/// circle (`c`, `r`) (`None` if never; a touching disc as in [`sweep_disc_segment`]).
pub fn sweep_disc_circle(o: V2, d: V2, rad: f64, c: V2, r: f64) -> Option<f64> {
    if o.minus(c).norm() <= r + rad {
        return touching(o, d, c);
    }
    ray_circle(o, d, c, r + rad)
}

/// Whether point `p` lies inside the polygon `pts` (even-odd rule).
pub fn point_in_polygon(p: V2, pts: &[V2]) -> bool {
    let mut inside = false;
    let n = pts.len();
    let mut j = n - 1;
    for i in 0..n {
        let (a, b) = (pts[i], pts[j]);
        if (a.y > p.y) != (b.y > p.y) && p.x < (b.x - a.x) * (p.y - a.y) / (b.y - a.y) + a.x {
            inside = !inside;
        }
        j = i;
    }
    inside
}

/// Twice the signed area of a polygon (positive when counter-clockwise).
pub fn signed_area2(pts: &[V2]) -> f64 {
    let n = pts.len();
    (0..n).map(|i| pts[i].cross(pts[(i + 1) % n])).sum()
}

/// Index pair of two non-adjacent edges of `pts` that cross, if the polygon is not simple.
pub fn self_intersection(pts: &[V2]) -> Option<(usize, usize)> {
    let n = pts.len();
    for i in 0..n {
        for j in i + 1..n {
            let adjacent = j == i + 1 || (i == 0 && j == n - 1);
            if adjacent {
                continue;
            }
            if segments_intersect(pts[i], pts[(i + 1) % n], pts[j], pts[(j + 1) % n]) {
                return Some((i, j));
            }
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-9
    }

    #[test]
    fn point_segment_distance() {
        let (a, b) = (V2::new(0.0, 0.0), V2::new(2.0, 0.0));
        assert!(close(dist_point_segment(V2::new(1.0, 1.5), a, b), 1.5));
        assert!(close(dist_point_segment(V2::new(-3.0, 4.0), a, b), 5.0));
        assert!(close(dist_point_segment(V2::new(5.0, 4.0), a, b), 5.0));
    }

    #[test]
    fn segment_segment() {
        let o = V2::new(0.0, 0.0);
        assert!(segments_intersect(
            o,
            V2::new(2.0, 2.0),
            V2::new(0.0, 2.0),
            V2::new(2.0, 0.0)
        ));
        assert!(!segments_intersect(
            o,
            V2::new(1.0, 0.0),
            V2::new(0.0, 1.0),
            V2::new(1.0, 1.0)
        ));
        // Collinear touching end to end.
        assert!(segments_intersect(
            o,
            V2::new(1.0, 0.0),
            V2::new(1.0, 0.0),
            V2::new(2.0, 0.0)
        ));
        let d = dist_segment_segment(o, V2::new(1.0, 0.0), V2::new(0.5, 2.0), V2::new(3.0, 2.0));
        assert!(close(d, 2.0));
    }

    #[test]
    fn rays() {
        let o = V2::new(0.0, 0.0);
        let d = V2::new(1.0, 0.0);
        let t = ray_segment(o, d, V2::new(3.0, -1.0), V2::new(3.0, 1.0)).unwrap();
        assert!(close(t, 3.0));
        assert!(ray_segment(o, d, V2::new(3.0, 0.5), V2::new(3.0, 1.0)).is_none());
        assert!(ray_segment(o, d, V2::new(-3.0, -1.0), V2::new(-3.0, 1.0)).is_none());
        let t = ray_circle(o, d, V2::new(5.0, 0.0), 1.0).unwrap();
        assert!(close(t, 4.0));
        // Grazing at distance 0.6 from the axis: t = 5 - sqrt(1 - 0.36) = 4.2.
        let t = ray_circle(o, d, V2::new(5.0, 0.6), 1.0).unwrap();
        assert!(close(t, 4.2));
        assert!(ray_circle(o, d, V2::new(5.0, 1.1), 1.0).is_none());
        assert!(ray_circle(o, d, V2::new(-5.0, 0.0), 1.0).is_none());
    }

    #[test]
    fn disc_sweeps() {
        let o = V2::new(0.0, 0.0);
        let d = V2::new(1.0, 0.0);
        // Wall across the path at x = 2: the disc of radius 0.25 stops at 1.75.
        let t = sweep_disc_segment(o, d, 0.25, V2::new(2.0, -1.0), V2::new(2.0, 1.0)).unwrap();
        assert!(close(t, 1.75));
        // Wall end just beside the path: touches the end circle.
        let t = sweep_disc_segment(o, d, 0.25, V2::new(2.0, 0.15), V2::new(2.0, 1.0)).unwrap();
        assert!(close(t, 2.0 - (0.25f64 * 0.25 - 0.15 * 0.15).sqrt()));
        // Parallel wall 0.3 away: never touches.
        assert!(sweep_disc_segment(o, d, 0.25, V2::new(-1.0, 0.3), V2::new(5.0, 0.3)).is_none());
        let t = sweep_disc_circle(o, d, 0.25, V2::new(3.0, 0.0), 0.5).unwrap();
        assert!(close(t, 2.25));
        // Touching a wall at x = 0.25: blocked towards it, free away from it and along it.
        let (a, b) = (V2::new(0.25, -1.0), V2::new(0.25, 1.0));
        assert_eq!(sweep_disc_segment(o, d, 0.25, a, b), Some(0.0));
        assert_eq!(sweep_disc_segment(o, V2::new(-1.0, 0.0), 0.25, a, b), None);
        assert_eq!(sweep_disc_segment(o, V2::new(0.0, 1.0), 0.25, a, b), None);
        // Same for a touching circle.
        let c = V2::new(0.75, 0.0);
        assert_eq!(sweep_disc_circle(o, d, 0.25, c, 0.5), Some(0.0));
        assert_eq!(sweep_disc_circle(o, V2::new(-1.0, 0.0), 0.25, c, 0.5), None);
    }

    #[test]
    fn polygons() {
        let sq = [
            V2::new(0.0, 0.0),
            V2::new(1.0, 0.0),
            V2::new(1.0, 1.0),
            V2::new(0.0, 1.0),
        ];
        assert!(point_in_polygon(V2::new(0.5, 0.5), &sq));
        assert!(!point_in_polygon(V2::new(1.5, 0.5), &sq));
        assert!(close(signed_area2(&sq), 2.0));
        assert!(self_intersection(&sq).is_none());
        let bow = [
            V2::new(0.0, 0.0),
            V2::new(1.0, 1.0),
            V2::new(1.0, 0.0),
            V2::new(0.0, 1.0),
        ];
        assert!(self_intersection(&bow).is_some());
    }
}
