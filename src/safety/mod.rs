//! The safety layer: the laser as a bump sensor, stop, and reverse to the last safe pose
//! (section 5, Algorithm 1).
//!
//! In the paper the laser range finder "is solely used to simulate collisions to avoid
//! damages" (Fig. 1, section 5): it is a bump sensor, never an input of the learner. After a
//! bump the robot "reverses back to the last safe position" (Algorithm 1). This module is the
//! single place that logic lives; the in-process experiment and the ROS `safety_node` both
//! drive [`SafetyLayer`].
//!
//! Everything is pure: no threads, no clock. Time comes in as message stamps and as the
//! `now` argument of [`SafetyLayer::tick`], all on one clock (sim time or ROS time).
//!
//! - [`clock`]: message stamps against the node's clock (`use_sim_time` mismatches).
//! - [`config`]: parameters, validated once into [`ValidSafetyConfig`].
//! - [`detector`]: per-scan footprint-aware bump detection (REP 117 aware).
//! - [`corridor`]: the same test asked ahead of time for L, S and R: dense labels.
//! - [`control`]: braking-curve profile and acceleration limiter.
//! - [`executor`]: the L / S / R moves and the reverse to the last safe pose.
//! - [`watchdog`]: zero velocity when scans or odometry go stale.
//! - [`mux`]: command priorities (safety > teleoperation > learner).
//! - [`diagnostics`]: counters for the node and the experiment logs.
//! - [`layer`]: the facade, [`SafetyLayer`].

pub mod beams;
pub mod clock;
pub mod config;
pub mod control;
pub mod corridor;
pub mod detector;
pub mod diagnostics;
pub mod executor;
pub mod layer;
pub mod mux;
pub mod watchdog;

pub use beams::{BaseBeam, Motion, Proximity};
pub use clock::{ClockChange, ClockCheck, ClockSkew};
pub use config::{SafetyConfig, SafetyConfigError, Sector, ValidSafetyConfig};
pub use corridor::CorridorLabels;
pub use detector::{BumpDetector, BumpEvent, ScanError, ScanReading};
pub use diagnostics::Diagnostics;
pub use executor::{MoveExecutor, MoveStatus, ReverseExecutor, ReverseFailure, ReverseStatus};
pub use layer::{CancelReason, SafetyEvent, SafetyLayer, SafetyState, ScanOutcome, StartError};
pub use mux::Source;
pub use watchdog::{Freshness, Watchdog};
