//! The paper's experiment (section 5): RA-DAE, SDAE and LR navigating the embedded
//! simulator, with the table and figures of the paper.
//!
//! [`run`] ([`pipeline`]) is what `radae-nav experiment` does: load and check the world, run every model
//! for every seed ([`runner::run_all`]), summarise ([`results::summarize`]) and write
//! results.json, episodes.csv, collisions.png, growth.png, time.png and trajectories.png
//! ([`output`]), and the first seed's RA-DAE filters, filters_layerN.png, and
//! classifications.png ([`classifications`]), both written by its run
//! ([`runner::RunSpec::figures`]); with
//! `--record`, one run's rosbag2 MCAP bag ([`recording`]). [`run_shard`] and [`merge`]
//! split the runs over processes ([`shard`]). [`replay`] runs a learner on a recorded run.

pub mod classifications;
pub mod config;
pub mod driver;
pub mod models;
pub mod output;
pub mod pipeline;
pub mod plots;
pub mod probe;
pub mod recording;
pub mod replay;
pub mod results;
pub mod runner;
pub mod shard;

pub use pipeline::{merge, run, run_shard};
