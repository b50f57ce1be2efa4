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
//! [`Action::Straight`]: drive [`MOVE_DELTA`] = 1 m ahead. [`Action::Left`] /
//! [`Action::Right`]: rotate in place by +45 / -45 degrees ([`TURN_ANGLE`]), then drive
//! 1 m along the new heading. [`move_target`] gives the end pose;
//! [`World::move_free_distance`], [`Simulator::move_is_free`] and
//! [`Simulator::free_moves`] sweep the disc (grown by a margin) along the move's straight
//! part against the ground truth (a disc already touching a shape is blocked only if it
//! moves closer to it); the `oracle` policy and [`random_walk_bump_rate`] use them.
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
pub mod geom;
mod grid;
mod laser;
mod world;

pub use camera::CameraConfig;
pub use laser::LaserConfig;
pub use world::{
    Ceiling, LightVariation, Lighting, Material, ObstacleSpec, ShapeInfo, Sky, StartSpec, Texture,
    WallSpec, World, WorldError, WorldSpec, BUILTIN_WORLDS,
};

use crate::action::Action;
use crate::geometry::{normalize_angle, Pose2D, Twist};
use crate::preprocess::{Observation, CROP_ROWS, INPUT_HEIGHT, INPUT_WIDTH, RESIZED_HEIGHT};
use crate::sensors::{LaserScan, Odometry, RgbFrame};
use geom::V2;
use rand::{Rng, RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use std::sync::Arc;

/// Radius of the robot's disc, metres.
pub const ROBOT_RADIUS: f64 = 0.25;
// The move geometry is defined once, beside the moves; re-exported for the simulator's users.
pub use crate::action::{MOVE_DELTA, TURN_ANGLE};
/// Longest integration sub-step, seconds.
const MAX_SUBSTEP: f64 = 0.025;

/// Robot parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotConfig {
    /// Disc radius, metres.
    pub radius: f64,
    /// Speed limit, m/s.
    pub max_linear: f64,
    /// Turn-rate limit, rad/s.
    pub max_angular: f64,
    /// Linear acceleration limit, m/s^2.
    pub max_linear_accel: f64,
    /// Angular acceleration limit, rad/s^2.
    pub max_angular_accel: f64,
    /// Odometry noise: std of the relative error of each travelled distance (0 = exact).
    pub odom_linear_noise: f64,
    /// Odometry noise: std of the heading drift per metre travelled and per radian turned,
    /// radians (0 = exact).
    pub odom_angular_noise: f64,
}

impl Default for RobotConfig {
    fn default() -> Self {
        RobotConfig {
            radius: ROBOT_RADIUS,
            max_linear: 0.5,
            max_angular: 1.5,
            max_linear_accel: 1.0,
            max_angular_accel: 4.0,
            odom_linear_noise: 0.0,
            odom_angular_noise: 0.0,
        }
    }
}

/// All simulator parameters besides the world.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SimConfig {
    /// The robot.
    pub robot: RobotConfig,
    /// The camera.
    pub camera: CameraConfig,
    /// The laser.
    pub laser: LaserConfig,
}

/// The simulator: a world, the robot's ground-truth state, and its sensors.
#[derive(Debug, Clone)]
pub struct Simulator {
    world: Arc<World>,
    cfg: Arc<SimConfig>,
    beam_table: Arc<Vec<V2>>,
    pose: Pose2D,
    twist: Twist,
    odom: Pose2D,
    time: f64,
    contacts: u64,
    in_contact: bool,
    rng_laser: ChaCha8Rng,
    rng_rgb: ChaCha8Rng,
    rng_obs: ChaCha8Rng,
    rng_odom: ChaCha8Rng,
    ranges: Vec<f64>,
}

/// The end pose of a move from `pose` (turn by +-[`TURN_ANGLE`] for L/R, then 1 m ahead).
pub fn move_target(pose: Pose2D, action: Action) -> Pose2D {
    let th = normalize_angle(pose.theta + move_turn(action));
    Pose2D::new(
        pose.x + MOVE_DELTA * th.cos(),
        pose.y + MOVE_DELTA * th.sin(),
        th,
    )
}

/// The in-place rotation that starts a move: +[`TURN_ANGLE`] (L), 0 (S), -[`TURN_ANGLE`] (R).
pub fn move_turn(action: Action) -> f64 {
    action.rotation(TURN_ANGLE)
}

impl World {
    /// How far (up to [`MOVE_DELTA`]) the disc of radius `radius` can drive on the
    /// straight part of `action` from `pose` before touching a shape.
    pub fn move_free_distance(&self, pose: Pose2D, action: Action, radius: f64) -> f64 {
        let th = pose.theta + move_turn(action);
        self.sweep(
            V2::new(pose.x, pose.y),
            V2::from_angle(th),
            radius,
            MOVE_DELTA,
        )
    }

    /// Whether `action` from `pose` completes with the robot's disc grown by `margin`
    /// never touching a shape (ground truth).
    pub fn move_is_free(&self, pose: Pose2D, action: Action, radius: f64, margin: f64) -> bool {
        self.drive_is_free(pose, move_turn(action), radius + margin, MOVE_DELTA)
    }

    /// Whether a disc of radius `radius` at `pose`, turned in place by `turn` (rad), can
    /// drive `distance` straight ahead touching nothing: the one ground-truth test behind
    /// every "is this move free" question (the simulator's moves, the experiment's probes).
    pub fn drive_is_free(&self, pose: Pose2D, turn: f64, radius: f64, distance: f64) -> bool {
        let origin = V2::new(pose.x, pose.y);
        self.sweep(origin, V2::from_angle(pose.theta + turn), radius, distance) >= distance
    }
}

impl Simulator {
    /// A simulator on `world`, the robot at start pose `start` (0-based index into the
    /// world's `starts`), default parameters, all noise seeded by `seed`.
    pub fn new(world: World, start: usize, seed: u64) -> Result<Simulator, WorldError> {
        Simulator::with_config(world, start, seed, SimConfig::default())
    }

    /// A simulator on a built-in world (`indoor`, `office`, `outdoor`).
    pub fn builtin(name: &str, start: usize, seed: u64) -> Result<Simulator, WorldError> {
        Simulator::new(World::builtin(name)?, start, seed)
    }

    /// A simulator on a built-in world or, if `name_or_path` is not one, the map file at
    /// that path (what a `--world` flag takes).
    pub fn load(name_or_path: &str, start: usize, seed: u64) -> Result<Simulator, WorldError> {
        Simulator::new(World::load(name_or_path)?, start, seed)
    }

    /// A simulator with explicit parameters.
    pub fn with_config(
        world: World,
        start: usize,
        seed: u64,
        cfg: SimConfig,
    ) -> Result<Simulator, WorldError> {
        let pose = world.start(start).ok_or_else(|| WorldError::Invalid {
            path: "starts".into(),
            reason: format!(
                "start {} requested (0-based) but world {:?} has {} start pose(s)",
                start,
                world.name(),
                world.num_starts()
            ),
        })?;
        let (d, shape) = world.nearest(V2::new(pose.x, pose.y));
        if d <= cfg.robot.radius || world.inside_shape(V2::new(pose.x, pose.y)) {
            return Err(WorldError::Invalid {
                path: format!("starts[{start}]"),
                reason: format!(
                    "the robot disc (radius {} m) overlaps {}",
                    cfg.robot.radius, world.shapes[shape].label
                ),
            });
        }
        let stream = |k: u64| {
            let mut r = ChaCha8Rng::seed_from_u64(seed);
            r.set_stream(k);
            r
        };
        Ok(Simulator {
            beam_table: Arc::new(cfg.laser.beam_table()),
            world: Arc::new(world),
            cfg: Arc::new(cfg),
            pose,
            twist: Twist::ZERO,
            odom: pose,
            time: 0.0,
            contacts: 0,
            in_contact: false,
            rng_laser: stream(1),
            rng_rgb: stream(2),
            rng_obs: stream(3),
            rng_odom: stream(4),
            ranges: Vec::new(),
        })
    }

    /// The world.
    pub fn world(&self) -> &World {
        &self.world
    }

    /// The parameters.
    pub fn config(&self) -> &SimConfig {
        &self.cfg
    }

    /// Sim time, seconds: the sum of all `dt` stepped.
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Ground-truth pose (for verification and the oracle only).
    pub fn pose(&self) -> Pose2D {
        self.pose
    }

    /// Ground-truth velocity, base frame.
    pub fn twist(&self) -> Twist {
        self.twist
    }

    /// Puts the robot at `pose`, at rest (tests, resets). Refused (returns false) if the
    /// disc would overlap a shape.
    pub fn set_pose(&mut self, pose: Pose2D) -> bool {
        let p = V2::new(pose.x, pose.y);
        if self.world.nearest(p).0 <= self.cfg.robot.radius || self.world.inside_shape(p) {
            return false;
        }
        self.pose = pose;
        self.odom = pose;
        self.twist = Twist::ZERO;
        self.in_contact = false;
        true
    }

    /// Ground-truth contacts so far: each run of consecutive blocked steps counts once.
    pub fn contacts(&self) -> u64 {
        self.contacts
    }

    /// Whether the last step was blocked by a contact.
    pub fn in_contact(&self) -> bool {
        self.in_contact
    }

    /// Ground-truth distance from the robot's disc to the nearest shape, metres
    /// (verification only: the robot learns from bumps).
    pub fn clearance(&self) -> f64 {
        self.world.nearest(V2::new(self.pose.x, self.pose.y)).0 - self.cfg.robot.radius
    }

    /// Whether `action` from the current ground-truth pose would complete with the disc
    /// grown by `margin` never touching a shape.
    pub fn move_is_free(&self, action: Action, margin: f64) -> bool {
        self.world
            .move_is_free(self.pose, action, self.cfg.robot.radius, margin)
    }

    /// For each move in [`Action::ALL`] order (L, S, R), whether it is free with `margin`
    /// (the `oracle` policy's view of the world).
    pub fn free_moves(&self, margin: f64) -> [bool; 3] {
        Action::ALL.map(|a| self.move_is_free(a, margin))
    }

    /// How far the straight part of `action` from the current pose can go before contact
    /// (up to [`MOVE_DELTA`]).
    pub fn move_free_distance(&self, action: Action) -> f64 {
        self.world
            .move_free_distance(self.pose, action, self.cfg.robot.radius)
    }

    /// Odometry: pose in the odometry (= world) frame and velocity in the base frame.
    pub fn odometry(&self) -> Odometry {
        Odometry {
            stamp: self.time,
            pose: self.odom,
            twist: self.twist,
        }
    }

    /// Advances by `dt` seconds under velocity command `cmd` (limited by the robot's
    /// speed and acceleration limits). Returns true if the motion was blocked by contact.
    pub fn step(&mut self, cmd: Twist, dt: f64) -> bool {
        if dt.is_nan() || dt <= 0.0 {
            return false;
        }
        let cfg = Arc::clone(&self.cfg);
        let rc = &cfg.robot;
        let target_v = cmd.linear.clamp(-rc.max_linear, rc.max_linear);
        let target_w = cmd.angular.clamp(-rc.max_angular, rc.max_angular);
        let n = (dt / MAX_SUBSTEP).ceil().max(1.0) as usize;
        let h = dt / n as f64;
        let mut blocked = false;
        for _ in 0..n {
            let dv = (target_v - self.twist.linear)
                .clamp(-rc.max_linear_accel * h, rc.max_linear_accel * h);
            let dw = (target_w - self.twist.angular)
                .clamp(-rc.max_angular_accel * h, rc.max_angular_accel * h);
            self.twist.linear += dv;
            self.twist.angular += dw;
            let (v, w) = (self.twist.linear, self.twist.angular);
            let p0 = self.pose;
            let th1 = p0.theta + w * h;
            let (dx, dy) = if w.abs() < 1e-9 {
                (v * h * p0.theta.cos(), v * h * p0.theta.sin())
            } else {
                let r = v / w;
                (
                    r * (th1.sin() - p0.theta.sin()),
                    -r * (th1.cos() - p0.theta.cos()),
                )
            };
            let free = |k: f64| {
                let p = V2::new(p0.x + k * dx, p0.y + k * dy);
                self.world.nearest(p).0 > rc.radius
            };
            let mut k = 1.0;
            if (dx != 0.0 || dy != 0.0) && !free(1.0) {
                // Largest free fraction of this sub-step, by bisection.
                let (mut lo, mut hi) = (0.0, 1.0);
                for _ in 0..20 {
                    let mid = 0.5 * (lo + hi);
                    if free(mid) {
                        lo = mid;
                    } else {
                        hi = mid;
                    }
                }
                k = lo;
                blocked = true;
            }
            let new = Pose2D::new(p0.x + k * dx, p0.y + k * dy, normalize_angle(th1));
            self.advance_odom(p0, new);
            self.pose = new;
            if blocked {
                self.twist = Twist::ZERO;
                break;
            }
        }
        if blocked && !self.in_contact {
            self.contacts += 1;
        }
        self.in_contact = blocked;
        self.time += dt;
        blocked
    }

    fn advance_odom(&mut self, from: Pose2D, to: Pose2D) {
        let rc = &self.cfg.robot;
        let ds = from.distance(&to);
        let dth = normalize_angle(to.theta - from.theta);
        if rc.odom_linear_noise == 0.0 && rc.odom_angular_noise == 0.0 {
            self.odom = Pose2D::new(
                self.odom.x + (to.x - from.x),
                self.odom.y + (to.y - from.y),
                normalize_angle(self.odom.theta + dth),
            );
            return;
        }
        // Motion in the base frame of `from`, replayed from the odometry pose with noise.
        let (s, c) = from.theta.sin_cos();
        let (lx, ly) = (
            c * (to.x - from.x) + s * (to.y - from.y),
            -s * (to.x - from.x) + c * (to.y - from.y),
        );
        let scale =
            1.0 + rc.odom_linear_noise * self.rng_odom.sample::<f64, _>(rand_distr::StandardNormal);
        let drift = rc.odom_angular_noise
            * (ds + dth.abs())
            * self.rng_odom.sample::<f64, _>(rand_distr::StandardNormal);
        let (x, y) = self.odom.transform_point(lx * scale, ly * scale);
        self.odom = Pose2D::new(x, y, normalize_angle(self.odom.theta + dth + drift));
    }

    /// The laser's pose in the world frame.
    pub fn laser_pose(&self) -> Pose2D {
        let (x, y) = self.pose.transform_point(self.cfg.laser.mount_x, 0.0);
        Pose2D::new(x, y, self.pose.theta)
    }

    /// One laser scan at the current pose and sim time, with noise.
    pub fn laser_scan(&mut self) -> LaserScan {
        let lc = &self.cfg.laser;
        let lp = self.laser_pose();
        let mut ranges = std::mem::take(&mut self.ranges);
        laser::cast(
            &self.world,
            V2::new(lp.x, lp.y),
            lp.theta,
            lc.angle_min,
            lc.angle_increment(),
            &self.beam_table,
            lc.range_max,
            &mut ranges,
        );
        let normal =
            (lc.noise_sigma > 0.0).then(|| Normal::new(0.0, lc.noise_sigma).expect("sigma > 0"));
        let out: Vec<f32> = ranges
            .iter()
            .map(|&r| {
                if r > lc.range_max {
                    return f32::INFINITY;
                }
                let r = match &normal {
                    Some(n) => r + n.sample(&mut self.rng_laser),
                    None => r,
                };
                if r < lc.range_min {
                    f32::NEG_INFINITY
                } else if r > lc.range_max {
                    f32::INFINITY
                } else {
                    r as f32
                }
            })
            .collect();
        self.ranges = ranges;
        LaserScan {
            stamp: self.time,
            angle_min: lc.angle_min,
            angle_max: lc.angle_max,
            angle_increment: lc.angle_increment(),
            time_increment: 1.0 / (lc.rate_hz * lc.steps_per_revolution as f64),
            scan_time: 1.0 / lc.rate_hz,
            range_min: lc.range_min,
            range_max: lc.range_max,
            ranges: out,
            intensities: Vec::new(),
        }
    }

    /// Exact ranges (no noise, `inf` where nothing is hit, no range limits) of the
    /// laser's beams from the current pose: ground truth for tests and checks.
    pub fn laser_ranges_exact(&self) -> Vec<f64> {
        let lc = &self.cfg.laser;
        let lp = self.laser_pose();
        let mut ranges = Vec::new();
        laser::cast(
            &self.world,
            V2::new(lp.x, lp.y),
            lp.theta,
            lc.angle_min,
            lc.angle_increment(),
            &self.beam_table,
            f64::INFINITY,
            &mut ranges,
        );
        ranges
    }

    /// The camera's pose in the world frame.
    pub fn camera_pose(&self) -> Pose2D {
        let (x, y) = self.pose.transform_point(self.cfg.camera.mount_x, 0.0);
        Pose2D::new(x, y, self.pose.theta)
    }

    fn view(&self, noise_seed: u64) -> camera::View {
        let cp = self.camera_pose();
        camera::View {
            pos: V2::new(cp.x, cp.y),
            heading: cp.theta,
            time: self.time,
            noise_seed,
        }
    }

    /// Renders a `width` x `height` RGB camera frame (640x480 for the camera topic) at
    /// the current pose and sim time. Its noise comes from its own stream, so rendering
    /// these does not change the learning frames.
    pub fn render_rgb(&mut self, width: usize, height: usize) -> RgbFrame {
        let seed = self.rng_rgb.next_u64();
        self.render_rgb_seeded(width, height, seed)
    }

    /// Renders a frame with an explicit noise seed (pure: no state changes).
    pub fn render_rgb_seeded(&self, width: usize, height: usize, noise_seed: u64) -> RgbFrame {
        let mut data = vec![0u8; width * height * 3];
        let canvas = camera::Canvas {
            width,
            height,
            rows: 0..height,
            data: &mut data,
        };
        camera::render(
            &self.world,
            &self.cfg.camera,
            &self.view(noise_seed),
            canvas,
            true,
        );
        RgbFrame {
            stamp: self.time,
            width,
            height,
            data,
        }
    }

    /// The 128x96 frame of the learning path with noise seed `noise_seed`.
    pub fn render_learning_rgb(&self, noise_seed: u64) -> RgbFrame {
        self.render_rgb_seeded(INPUT_WIDTH, RESIZED_HEIGHT, noise_seed)
    }

    /// The learning-resolution observation: what [`preprocess`](crate::preprocess::preprocess)
    /// gives for the 128x96 frame, rendering only the rows the crop keeps. Its noise comes
    /// from its own stream.
    pub fn render_observation(&mut self) -> Observation {
        let seed = self.next_observation_seed();
        self.render_observation_seeded(seed)
    }

    /// The ground truth now (see [`GroundTruth`]).
    pub fn ground_truth(&self) -> GroundTruth {
        GroundTruth {
            contacts: self.contacts(),
            in_contact: self.in_contact(),
            clearance: self.clearance(),
            pose: self.pose(),
            sim_time: self.time(),
        }
    }

    /// Draws the noise seed of the next learning frame from the stream
    /// [`Simulator::render_observation`] uses: with it, [`Simulator::render_learning_rgb`]
    /// gives the camera frame that preprocesses to exactly that observation (for a
    /// recording of what the learner saw).
    pub fn next_observation_seed(&mut self) -> u64 {
        self.rng_obs.next_u64()
    }

    /// [`Simulator::render_observation`] with an explicit noise seed (pure).
    pub fn render_observation_seeded(&self, noise_seed: u64) -> Observation {
        let (w, h) = (INPUT_WIDTH, RESIZED_HEIGHT);
        let mut data = vec![0u8; w * h * 3];
        let canvas = camera::Canvas {
            width: w,
            height: h,
            rows: CROP_ROWS..CROP_ROWS + INPUT_HEIGHT,
            data: &mut data,
        };
        camera::render(
            &self.world,
            &self.cfg.camera,
            &self.view(noise_seed),
            canvas,
            true,
        );
        let rows = &data[CROP_ROWS * w * 3..(CROP_ROWS + INPUT_HEIGHT) * w * 3];
        Observation::from_pixels(rows.chunks_exact(3).map(grey).collect()).expect("128x58 pixels")
    }
}

/// The grey level `preprocess` gives a pixel of a 128x96 frame: there the area resize is
/// the identity (every weight is exactly 1), so its output is
/// `round(0.299 r + 0.587 g + 0.114 b)` in f32, evaluated in the same order. Rounding is
/// done without `f32::round` (a libm call on baseline x86-64) but gives the same result:
/// `g - trunc(g)` is exact for 0 <= g < 256, and halves round up, as `round` does for
/// positive values.
#[inline]
fn grey(p: &[u8]) -> u8 {
    let g = 0.299f32 * p[0] as f32 + 0.587 * p[1] as f32 + 0.114 * p[2] as f32;
    let i = g as u32;
    let up = (g - i as f32 >= 0.5) as u32;
    (i + up).min(255) as u8
}

/// The simulator's ground truth at one instant: what `sim_node` reports on /diagnostics
/// (verification only: the robot never sees it).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GroundTruth {
    /// Contacts with any obstacle so far (the safety layer must keep this at 0).
    pub contacts: u64,
    /// Whether the robot touches an obstacle now.
    pub in_contact: bool,
    /// Distance from the robot's disc to the nearest obstacle, m.
    pub clearance: f64,
    /// The robot's true pose in the world.
    pub pose: Pose2D,
    /// Sim time, s.
    pub sim_time: f64,
}

/// Fraction of moves that bump for a uniformly random policy, from ground truth: each of
/// `episodes` moves is drawn uniformly from L, S, R; a move bumps if the disc grown by
/// `margin` would touch a shape on its straight part. After a bump the robot is back at
/// the move's start position with the turned heading (the safety layer reverses it to the
/// last safe pose); otherwise it is at the move's end.
pub fn random_walk_bump_rate(
    world: &World,
    start: usize,
    episodes: usize,
    seed: u64,
    margin: f64,
) -> Option<f64> {
    let mut pose = world.start(start)?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut bumps = 0usize;
    for _ in 0..episodes {
        let a = Action::ALL[rng.random_range(0..3)];
        if world.move_is_free(pose, a, ROBOT_RADIUS, margin) {
            pose = move_target(pose, a);
        } else {
            bumps += 1;
            pose.theta = normalize_angle(pose.theta + move_turn(a));
        }
    }
    Some(bumps as f64 / episodes.max(1) as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Random free poses in a world.
    fn poses(w: &World, n: usize, seed: u64) -> Vec<Pose2D> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let (lo, hi) = w.bounds;
        let mut out = Vec::new();
        while out.len() < n {
            let p = V2::new(rng.random_range(lo.x..hi.x), rng.random_range(lo.y..hi.y));
            if w.nearest(p).0 > ROBOT_RADIUS && !w.inside_shape(p) {
                out.push(Pose2D::new(p.x, p.y, rng.random_range(-3.2..3.2)));
            }
        }
        out
    }

    #[test]
    fn grid_queries_equal_brute_force() {
        for name in BUILTIN_WORLDS {
            let w = World::builtin(name).unwrap();
            let lc = LaserConfig::default();
            let table = lc.beam_table();
            for pose in poses(&w, 60, 1) {
                let o = V2::new(pose.x, pose.y);
                // Laser against every primitive.
                let mut got = Vec::new();
                laser::cast(
                    &w,
                    o,
                    pose.theta,
                    lc.angle_min,
                    lc.angle_increment(),
                    &table,
                    f64::INFINITY,
                    &mut got,
                );
                let (s, c) = pose.theta.sin_cos();
                for (i, d) in table.iter().enumerate() {
                    let d = d.rotate(s, c);
                    let mut best = f64::INFINITY;
                    for sg in &w.segments {
                        if let Some(t) = geom::ray_segment(o, d, sg.a, sg.b) {
                            best = best.min(t);
                        }
                    }
                    for ci in &w.circles {
                        if let Some(t) = geom::ray_circle(o, d, ci.c, ci.r) {
                            best = best.min(t);
                        }
                    }
                    assert!(
                        (got[i] - best).abs() < 1e-9,
                        "{name} beam {i}: {} vs {best}",
                        got[i]
                    );
                }
                // Nearest outline and disc sweeps.
                let brute_near = w
                    .segments
                    .iter()
                    .map(|sg| geom::dist_point_segment(o, sg.a, sg.b))
                    .chain(w.circles.iter().map(|ci| o.minus(ci.c).norm() - ci.r))
                    .fold(f64::INFINITY, f64::min);
                assert!((w.nearest(o).0 - brute_near).abs() < 1e-12);
                let dir = V2::from_angle(pose.theta);
                let brute_sweep = w
                    .segments
                    .iter()
                    .filter_map(|sg| geom::sweep_disc_segment(o, dir, 0.3, sg.a, sg.b))
                    .chain(
                        w.circles
                            .iter()
                            .filter_map(|ci| geom::sweep_disc_circle(o, dir, 0.3, ci.c, ci.r)),
                    )
                    .fold(5.0, f64::min);
                assert!((w.sweep(o, dir, 0.3, 5.0) - brute_sweep).abs() < 1e-12);
                // Camera: stopping early changes no pixel.
                let cfg = CameraConfig::default();
                let view = camera::View {
                    pos: o,
                    heading: pose.theta,
                    time: 0.0,
                    noise_seed: 1,
                };
                let mut a = vec![0u8; 128 * 96 * 3];
                let mut b = a.clone();
                let canvas = |data| camera::Canvas {
                    width: 128,
                    height: 96,
                    rows: 0..96,
                    data,
                };
                camera::render(&w, &cfg, &view, canvas(&mut a), true);
                camera::render(&w, &cfg, &view, canvas(&mut b), false);
                assert_eq!(a, b, "{name} at {pose:?}");
            }
        }
    }
    use crate::preprocess::{preprocess, PixelFormat};

    #[test]
    fn grey_matches_preprocess_on_every_grey_and_random_pixels() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for round in 0..40 {
            let mut frame = vec![0u8; 128 * 96 * 3];
            if round == 0 {
                // Every level on every channel somewhere in the kept rows.
                for (i, px) in frame.chunks_exact_mut(3).enumerate() {
                    let v = (i % 256) as u8;
                    px.copy_from_slice(&[v, (i / 256 % 256) as u8, v.wrapping_mul(7)]);
                }
            } else {
                rng.fill_bytes(&mut frame);
            }
            let want = preprocess(&frame, 128, 96, PixelFormat::Rgb8).unwrap();
            let rows = &frame[CROP_ROWS * 128 * 3..(CROP_ROWS + INPUT_HEIGHT) * 128 * 3];
            let got: Vec<u8> = rows.chunks_exact(3).map(grey).collect();
            assert_eq!(got, want.pixels());
        }
    }
}
