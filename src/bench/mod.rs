//! `radae-nav bench`: the timings behind BENCHMARKS.md, as one JSON object (the figures
//! are listed on [`BenchReport`]).
//!
//! Above [`crate::method`] in the layers (it times the `dense` method's preset), so not
//! inside [`crate::learn`], whose kernels and models it times.
//!
//! - `learning.rs`: one combined SGD step, one episode's learning work per model.
//! - `peak.rs`: the machine's own AVX2 FMA peak, measured in the same run.
//! - `sweeps.rs`: the four sweeps over W_1 of one step, each alone.
//! - `report.rs`: what to run ([`BenchOptions`]), the report, [`run`].

mod learning;
mod peak;
mod report;
mod sweeps;

pub use learning::{combined_step_flops, episode, sgd_step, EpisodeTimes, StepTimes};
pub use peak::fma_peak_gflops;
pub use report::{run, BenchOptions, BenchReport};
pub use sweeps::{sweeps, Sweeps};
