//! An embedded 2-D simulator: worlds, a differential-drive robot, a ray-cast camera and a
//! Hokuyo-like laser, so the paper's experiment runs on any machine.
//!
//! Pure library: no threads, no clock (time is the sum of the `dt` given to
//! [`Simulator::step`]), no files unless a path is given. Everything random is drawn from
//! ChaCha8 streams seeded by the constructor: the same seed and the same calls give the
//! same frames, scans and poses. [`Simulator`] is `Clone` (cheap: the world is shared), so
//! a policy may clone it to look ahead.
//!
//! ```
//! use radae_nav::geometry::Twist;
//! use radae_nav::sim::Simulator;
//! use radae_nav::Action;
//!
//! let mut sim = Simulator::builtin("indoor", 0, 42).unwrap();
//! let free = sim.move_is_free(Action::Straight, 0.05);
//! sim.step(Twist::new(0.3, 0.0), 0.1);
//! let scan = sim.laser_scan();
//! assert_eq!(scan.ranges.len(), 1081);
//! let obs = sim.render_observation(); // 128x58 grey, as preprocess() gives
//! assert_eq!(obs.pixels().len(), 128 * 58);
//! # let _ = free;
//! ```
//!
//! # Frames and units
//! Metres, radians, seconds; REP 103 (x forward, y left, counter-clockwise angles). The
//! world frame is also the odometry frame: with exact odometry (the default),
//! [`Simulator::odometry`] is the ground-truth pose.
//!
//! # Robot
//! A disc of radius [`ROBOT_RADIUS`] = 0.25 m (a Pioneer-class base), differential drive,
//! limits in [`RobotConfig`] (default 0.5 m/s, 1.5 rad/s, 1 m/s^2, 4 rad/s^2). `step`
//! integrates exact unicycle arcs in sub-steps of at most 25 ms, rate- and
//! acceleration-limiting the command. Contact is ground truth: a sub-step that would make
//! the disc overlap a shape is cut short where it touches (bisection), the robot stops
//! (twist zero), and [`Simulator::contacts`] counts one contact per run of blocked steps.
//! Turning in place never collides (the disc is round). The robot never penetrates.
//!
//! # Moves (section 3 of the paper)
//! [`Action::Straight`] drives [`MOVE_DELTA`] = 1 m ahead. [`Action::Left`] /
//! [`Action::Right`] rotate in place by +45 / -45 degrees ([`TURN_ANGLE`]), then drive
//! 1 m along the new heading. [`move_target`] gives the end pose;
//! [`World::move_free_distance`], [`Simulator::move_is_free`] and
//! [`Simulator::free_moves`] sweep the disc (grown by a margin) along the move's straight
//! part against the ground truth (a disc already touching a shape is blocked only if it
//! moves closer to it); the `oracle` policy and [`random_walk_bump_rate`] use them.
//!
//! [`Action::Straight`]: crate::Action::Straight
//! [`Action::Left`]: crate::Action::Left
//! [`Action::Right`]: crate::Action::Right
//!
//! # Camera
//! See [`CameraConfig`]: 105 degrees horizontal field of view, 0.15 m ahead of the centre,
//! 0.45 m high, horizon at 42 % of the height (a shifted lens), 30 Hz. One ray per column,
//! exact depth per column, floor and ceiling (or sky) shading, textures, lighting
//! (ambient + horizontal directional light + depth attenuation, times an exposure gain
//! that may vary with sim time; values clip at 255), triangular per-channel sensor noise.
//! Shapes lower than the tallest one let the camera see over them; their tops are not
//! drawn. [`Simulator::render_rgb`] gives 640x480 (or any size) frames;
//! [`Simulator::render_observation`] renders only the rows that survive the crop of a
//! 128x96 frame and converts them to grey with exactly the arithmetic of
//! [`preprocess`](crate::preprocess::preprocess) at that size (tested), so its output is
//! `preprocess` of [`Simulator::render_learning_rgb`] with the same noise seed.
//!
//! # Laser
//! See [`LaserConfig`]: mounted [`LaserConfig::mount_x`] = 0.2 m ahead of the centre,
//! facing forward; 270 degrees, 1081 beams (0.25 degrees apart), 0.1-30 m, Gaussian noise
//! (sigma 1 cm), 40 Hz, `time_increment` = 1/(40 x 1440) s. REP 117: no return within
//! range gives `+inf`, a return closer than `range_min` gives `-inf`. Intensities are
//! empty. The scan is taken at one instant (no motion skew).
//!
//! # Acceleration
//! Worlds are compiled to segments and circles, bucketed in a uniform grid (2 m cells, or
//! larger for huge maps) that every query shares: the laser, the camera, the nearest
//! outline ([`Simulator::clearance`], contact) and disc sweeps (the move check). Queries
//! visit cells in rings of growing distance and stop when nothing farther can change
//! their answer, so their cost depends on what is near, not on the size of the map.
//!
//! # Map file format (JSON)
//! ```text
//! {
//!   "name": "indoor",                      required, string
//!   "description": "...",                  optional
//!   "floor": MATERIAL,                     required; textures use world x, y
//!   "ceiling": {"height": 2.6, "color": [r,g,b]},    optional (indoor)
//!   "sky": {"horizon": [r,g,b], "zenith": [r,g,b]},  optional, not with a ceiling
//!   "lighting": {
//!     "ambient": 0.6, "diffuse": 0.4,      required, >= 0 (shade = ambient + diffuse*max(0, n.l))
//!     "azimuth_deg": 30,                   optional, where the horizontal light comes from
//!     "exposure": 1.0,                     optional gain, > 0
//!     "attenuation": 0.05,                 optional darkening per metre of depth
//!     "variation": {                       optional: exposure x (1 + a sin(2 pi t/P)
//!       "period_s": 90, "amplitude": 0.4,  +  fa sin(2 pi t/fP + 1.3)), azimuth + rate*t
//!       "flicker_period_s": 13, "flicker_amplitude": 0.2,
//!       "azimuth_rate_deg_s": 0.5 }
//!   },
//!   "starts": [{"x": 1, "y": 2, "theta_deg": 90}, ...],   required, >= 1; start i of
//!                                          the CLI's --start i+1; must be free
//!   "walls": [                             thin polylines, seen from both sides
//!     {"points": [[x,y], ...], "closed": false, "height": 2.6, "material": MATERIAL}
//!   ],
//!   "obstacles": [                         closed shapes, tagged by "shape"
//!     {"shape": "box", "center": [x,y], "size": [lx, ly], "angle_deg": 0,
//!      "height": 0.8, "material": MATERIAL},
//!     {"shape": "cylinder", "center": [x,y], "radius": 0.3, "height": 1.2, "material": ...},
//!     {"shape": "polygon", "points": [[x,y], ...], "height": 0.5, "material": ...}
//!   ]
//! }
//! MATERIAL = {"color": [r,g,b] (0-255), "texture": "solid" | "stripes" | "bands" |
//!             "checker" | "noise" (default solid), "texture_scale": 0.25 (period, m),
//!             "texture_contrast": 0.35 (0-1)}
//! ```
//! Unknown fields are errors (typos do not pass silently). Errors name the field and
//! index, e.g. `map file: obstacles[3].radius: must be a positive number (got -1)` or
//! `map file: walls[0]: missing field `height``.

mod camera;
mod compile;
mod config;
pub mod geom;
mod grid;
mod laser;
mod motion;
mod sensing;
mod simulator;
mod spec;
#[cfg(test)]
mod tests;
mod world;

pub use camera::CameraConfig;
pub use compile::{ShapeInfo, WALL_CAP_RADIUS};
pub use laser::LaserConfig;
pub use spec::{
    Ceiling, LightVariation, Lighting, Material, ObstacleSpec, Sky, StartSpec, Texture, WallSpec,
    WorldError, WorldSpec,
};
pub use world::{World, BUILTIN_WORLDS};

pub use config::{RobotConfig, SimConfig, SimConfigError, ROBOT_RADIUS};
pub use motion::{move_target, move_turn, random_walk_bump_rate};
pub use simulator::{GroundTruth, Simulator};
// The move geometry is defined once, beside the moves; re-exported for the simulator's users.
pub use crate::action::{MOVE_DELTA, TURN_ANGLE};
