//! The self-supervised navigation loop (section 4, Algorithm 1), action selection (eq. 5)
//! and the collision metrics L_NW and L_W (section 5).

pub mod episode;
pub mod metrics;
pub mod navigator;
pub mod select;

pub use navigator::{
    Choice, Decision, EpisodeRecord, NavConfig, NavConfigError, Navigator, Supervision,
};
