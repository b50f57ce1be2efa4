//! The simulator's state: construction, ground truth and the robot's state queries.

use super::geom::V2;
use super::{SimConfig, World, WorldError};
use crate::geometry::{Pose2D, Twist};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::sync::Arc;

/// The simulator: a world, the robot's ground-truth state, and its sensors.
#[derive(Debug, Clone)]
pub struct Simulator {
    pub(super) world: Arc<World>,
    pub(super) cfg: Arc<SimConfig>,
    pub(super) beam_table: Arc<Vec<V2>>,
    pub(super) pose: Pose2D,
    pub(super) twist: Twist,
    pub(super) odom: Pose2D,
    pub(super) time: f64,
    pub(super) contacts: u64,
    pub(super) in_contact: bool,
    pub(super) rng_laser: ChaCha8Rng,
    pub(super) rng_rgb: ChaCha8Rng,
    pub(super) rng_obs: ChaCha8Rng,
    pub(super) rng_odom: ChaCha8Rng,
    pub(super) ranges: Vec<f64>,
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
