//! Worlds and simulator settings with known answers, shared by the simulator and safety
//! tests: a square room (ranges are analytic), noise-free sensors, and worlds of endless
//! walls and posts for the safety layer.

use radae_nav::geometry::Pose2D;
use radae_nav::sim::{CameraConfig, LaserConfig, SimConfig, World};
use serde_json::{json, Value};

/// A square room of half-size `h` centred on the origin, walls of colour `rgb`, optional
/// extra obstacles (JSON objects), start at the origin facing +x.
pub fn square_room(h: f64, rgb: [u8; 3], obstacles: &str) -> World {
    World::from_json_str(&format!(
        r#"{{"name": "room", "floor": {{"color": [80, 80, 80]}},
            "ceiling": {{"height": 2.5, "color": [80, 80, 80]}},
            "lighting": {{"ambient": 1.0, "diffuse": 0.0}},
            "starts": [{{"x": 0, "y": 0, "theta_deg": 0}}],
            "walls": [{{"points": [[-{h},-{h}],[{h},-{h}],[{h},{h}],[-{h},{h}]], "closed": true,
                        "height": 2.5, "material": {{"color": [{}, {}, {}]}}}}],
            "obstacles": [{obstacles}]}}"#,
        rgb[0], rgb[1], rgb[2]
    ))
    .unwrap()
}

/// The default simulator with its laser and camera noise off: ranges and pixels with known
/// answers.
pub fn exact_sim() -> SimConfig {
    SimConfig {
        laser: LaserConfig {
            noise_sigma: 0.0,
            ..LaserConfig::default()
        },
        camera: CameraConfig {
            noise: 0.0,
            ..CameraConfig::default()
        },
        ..SimConfig::default()
    }
}

/// An obstacle of a test world, turned into a map-file shape by [`Obstacle::to_spec`].
#[derive(Clone, Copy, Debug)]
pub enum Obstacle {
    /// A wall along the line through `p` with normal `n` (unit, pointing away from the
    /// robot), long enough to look endless from where the tests drive.
    Wall { p: (f64, f64), n: (f64, f64) },
    /// A post: a cylinder at `c` of radius `r`.
    Post { c: (f64, f64), r: f64 },
}

/// Half the length of a test wall, metres: beyond the laser's 30 m range from anywhere a
/// test drives, so a wall looks like the half-plane it stands for.
pub const WALL_HALF_LENGTH: f64 = 40.0;

impl Obstacle {
    /// The shape in the map-file format: `("walls" | "obstacles", shape)`.
    pub fn to_spec(self) -> (&'static str, Value) {
        let material = json!({"color": [150, 150, 150]});
        match self {
            Obstacle::Wall { p, n } => {
                let (tx, ty) = (-n.1 * WALL_HALF_LENGTH, n.0 * WALL_HALF_LENGTH);
                let points = [[p.0 - tx, p.1 - ty], [p.0 + tx, p.1 + ty]];
                let wall = json!({"points": points, "height": 2.0, "material": material});
                ("walls", wall)
            }
            Obstacle::Post { c, r } => {
                let post = json!({"shape": "cylinder", "center": [c.0, c.1], "radius": r,
                    "height": 1.0, "material": material});
                ("obstacles", post)
            }
        }
    }
}

/// A wall across +x at x = `x` (the robot starts facing it).
pub fn wall_ahead(x: f64) -> Obstacle {
    Obstacle::Wall {
        p: (x, 0.0),
        n: (1.0, 0.0),
    }
}

/// The world of `obstacles`, the robot starting at `start`. A world needs a shape: a thin
/// post far out of laser range stands in for free space.
pub fn world(obstacles: &[Obstacle], start: Pose2D) -> World {
    let far = Obstacle::Post {
        c: (-25.0, 25.0),
        r: 0.05,
    };
    let mut spec = json!({
        "name": "safety_test",
        "floor": {"color": [90, 90, 90]},
        "lighting": {"ambient": 0.7, "diffuse": 0.3},
        "starts": [{"x": start.x, "y": start.y, "theta_deg": start.theta.to_degrees()}],
        "walls": [],
        "obstacles": [],
    });
    for o in obstacles.iter().chain([&far]) {
        let (list, shape) = o.to_spec();
        spec[list].as_array_mut().unwrap().push(shape);
    }
    World::from_json_str(&spec.to_string()).expect("a valid test world")
}
