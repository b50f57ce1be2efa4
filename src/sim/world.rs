//! Worlds: the JSON map format, its validation, and the compiled primitives.
//!
//! The schema is documented in the [module doc of `sim`](super); the three built-in
//! worlds are shipped in the same format (`src/sim/worlds/*.json`).

use super::compile::{check_scene, Primitives, ShapeInfo};
use super::geom::{self, Circle, Segment, V2};
use super::grid::{Grid, Visit};
use super::spec::{invalid, WorldError, WorldSpec};
use std::path::Path;

/// A validated world, compiled to segments and circles.
#[derive(Debug, Clone, PartialEq)]
pub struct World {
    spec: WorldSpec,
    /// One entry per wall, then per obstacle.
    pub shapes: Vec<ShapeInfo>,
    /// All segment primitives.
    pub segments: Vec<Segment>,
    /// All circle primitives.
    pub circles: Vec<Circle>,
    /// Axis-aligned bounds of all primitives: (min, max).
    pub bounds: (V2, V2),
    /// Height of the tallest shape: nothing is seen over a shape this tall.
    pub max_height: f64,
    /// Uniform grid over the primitives, shared by the laser, camera and contact queries.
    pub(crate) grid: Grid,
}

/// The built-in worlds' names.
pub const BUILTIN_WORLDS: [&str; 3] = ["indoor", "office", "outdoor"];

impl World {
    /// Parses and validates a map file's text.
    ///
    /// ```
    /// use radae_nav::sim::World;
    /// let w = World::from_json_str(r#"{
    ///   "name": "box", "floor": {"color": [90, 90, 90]},
    ///   "lighting": {"ambient": 0.7, "diffuse": 0.3},
    ///   "starts": [{"x": 0, "y": 0, "theta_deg": 0}],
    ///   "walls": [{"points": [[-2,-2],[2,-2],[2,2],[-2,2]], "closed": true,
    ///              "height": 2.5, "material": {"color": [200, 40, 40]}}]
    /// }"#).unwrap();
    /// assert_eq!(w.segments.len(), 4);
    /// let err = World::from_json_str(r#"{"name": "x"}"#).unwrap_err();
    /// assert!(err.to_string().contains("missing field `floor`"));
    /// ```
    pub fn from_json_str(text: &str) -> Result<World, WorldError> {
        let spec: WorldSpec =
            serde_json::from_str(text).map_err(|e| WorldError::Json(e.to_string()))?;
        World::from_spec(spec)
    }

    /// Reads, parses and validates a map file.
    pub fn from_file(path: &Path) -> Result<World, WorldError> {
        let text = std::fs::read_to_string(path).map_err(|e| WorldError::Io {
            path: path.display().to_string(),
            reason: e.to_string(),
        })?;
        // Name the file in every message: a user loading several maps needs to know which.
        let file = path.display().to_string();
        World::from_json_str(&text).map_err(|e| match e {
            WorldError::Json(m) => WorldError::Json(format!("{file}: {m}")),
            WorldError::Invalid { path, reason } => WorldError::Invalid {
                path: format!("{file}: {path}"),
                reason,
            },
            other => other,
        })
    }

    /// A built-in world by name: `indoor`, `office` or `outdoor`.
    pub fn builtin(name: &str) -> Result<World, WorldError> {
        let text = match name {
            "indoor" => include_str!("worlds/indoor.json"),
            "office" => include_str!("worlds/office.json"),
            "outdoor" => include_str!("worlds/outdoor.json"),
            other => return Err(WorldError::UnknownBuiltin(other.to_string())),
        };
        World::from_json_str(text)
    }

    /// A built-in world by name, or else a map file at that path.
    pub fn load(name_or_path: &str) -> Result<World, WorldError> {
        if BUILTIN_WORLDS.contains(&name_or_path) {
            World::builtin(name_or_path)
        } else if Path::new(name_or_path).exists()
            || name_or_path.contains('/')
            || name_or_path.ends_with(".json")
        {
            // Looks like a path: a missing file is an I/O error, not an unknown name.
            World::from_file(Path::new(name_or_path))
        } else {
            Err(WorldError::UnknownBuiltin(name_or_path.to_string()))
        }
    }

    /// Validates a parsed map and compiles it to primitives.
    pub fn from_spec(spec: WorldSpec) -> Result<World, WorldError> {
        check_scene(&spec)?;
        let mut prims = Primitives::default();
        for (i, raw) in spec.walls.iter().enumerate() {
            prims.add_wall(i, raw)?;
        }
        for (i, raw) in spec.obstacles.iter().enumerate() {
            prims.add_obstacle(i, raw)?;
        }
        if prims.shapes.is_empty() {
            return Err(invalid("walls", "the world has no walls and no obstacles"));
        }
        let bounds = prims.bounds();
        prims.check_coordinates(&spec.starts)?;
        let Primitives {
            shapes,
            segments,
            circles,
        } = prims;
        let max_height = shapes.iter().map(|s| s.height).fold(0.0, f64::max);
        let grid = Grid::build(&segments, &circles, bounds.0, bounds.1);
        let world = World {
            spec,
            shapes,
            segments,
            circles,
            bounds,
            max_height,
            grid,
        };
        world.check_starts_free()?;
        Ok(world)
    }

    /// Refuses a start pose where the robot's disc would overlap a shape.
    fn check_starts_free(&self) -> Result<(), WorldError> {
        for (i, s) in self.spec.starts.iter().enumerate() {
            let p = V2::new(s.x, s.y);
            let (d, shape) = self.nearest(p);
            if d <= super::ROBOT_RADIUS {
                return Err(invalid(
                    format!("starts[{i}]"),
                    format!(
                        "the robot disc (radius {} m) at ({}, {}) overlaps {}",
                        super::ROBOT_RADIUS,
                        s.x,
                        s.y,
                        self.shapes[shape].label
                    ),
                ));
            }
        }
        Ok(())
    }

    /// The map in the file format (pretty JSON), e.g. to save a built-in world as a
    /// starting point for a user map.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(&self.spec).expect("a world spec always serialises")
    }

    /// The map as written.
    pub fn spec(&self) -> &WorldSpec {
        &self.spec
    }

    /// The world's name.
    pub fn name(&self) -> &str {
        &self.spec.name
    }

    /// Number of start poses.
    pub fn num_starts(&self) -> usize {
        self.spec.starts.len()
    }

    /// Start pose `i` (0-based), if it exists.
    pub fn start(&self, i: usize) -> Option<crate::geometry::Pose2D> {
        self.spec
            .starts
            .get(i)
            .map(|s| crate::geometry::Pose2D::new(s.x, s.y, s.theta_deg.to_radians()))
    }

    /// Distance from point `p` to the nearest shape's outline (negative inside a cylinder;
    /// inside a polygon it is the distance to its edges, see [`World::inside_shape`]), and
    /// that shape's index.
    pub fn nearest(&self, p: V2) -> (f64, usize) {
        let mut best = (f64::INFINITY, 0usize);
        self.grid.visit(p, |v| {
            let (d, shape) = match v {
                Visit::Seg(k) => {
                    let s = &self.segments[k];
                    (geom::dist_point_segment(p, s.a, s.b), s.shape)
                }
                Visit::Circle(k) => {
                    let c = &self.circles[k];
                    (p.minus(c.c).norm() - c.r, c.shape)
                }
                Visit::Ring(d) => return d >= best.0,
            };
            if d < best.0 {
                best = (d, shape as usize);
            }
            false
        });
        best
    }

    /// Distance a disc of radius `radius` at `p` can move along unit direction `dir`
    /// before touching anything, capped at `max_dist` (0 if it touches already).
    pub fn sweep(&self, p: V2, dir: V2, radius: f64, max_dist: f64) -> f64 {
        let mut best = max_dist;
        self.grid.visit(p, |v| {
            let t = match v {
                Visit::Seg(k) => {
                    let s = &self.segments[k];
                    geom::sweep_disc_segment(p, dir, radius, s.a, s.b)
                }
                Visit::Circle(k) => {
                    let c = &self.circles[k];
                    geom::sweep_disc_circle(p, dir, radius, c.c, c.r)
                }
                // Anything the disc touches within `best` is within best + radius of p.
                Visit::Ring(d) => return d > best + radius,
            };
            if let Some(t) = t {
                best = best.min(t);
            }
            false
        });
        best.max(0.0)
    }

    /// Whether point `p` is inside a closed shape or a cylinder (not reachable).
    pub fn inside_shape(&self, p: V2) -> bool {
        if self.circles.iter().any(|c| p.minus(c.c).norm() < c.r) {
            return true;
        }
        // Closed shapes are runs of one-sided segments with the same shape index.
        let mut i = 0;
        while i < self.segments.len() {
            let s = self.segments[i];
            let mut j = i;
            while j < self.segments.len() && self.segments[j].shape == s.shape {
                j += 1;
            }
            if !s.two_sided {
                let poly: Vec<V2> = self.segments[i..j].iter().map(|s| s.a).collect();
                if geom::point_in_polygon(p, &poly) {
                    return true;
                }
            }
            i = j;
        }
        false
    }
}
