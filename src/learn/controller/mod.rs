//! The adaptation MDP of RA-DAE and its Q-learning controller (section 4, eqs. 1-4;
//! docs/ALGORITHM.md section 4).
//!
//! - State (eq. 1): s = (EMA of L_gen, EMA of L_disc, nu_l), see [`Ema`], [`State`],
//!   [`LossTracker`].
//! - Actions (eq. 2): Pool, Increment(Delta), Merge(Delta), see [`AdaptAction`]; the network
//!   maps them to [`crate::learn::Adaptation`] with its layer and Delta.
//! - Reward (eq. 4): [`reward`].
//! - Q-learning over the continuous state with one Gaussian-process regressor per action,
//!   see [`GpRegressor`] and [`QController`] (one controller per hidden layer).
//!
//! Pure: the caller passes the random generator; no clock, no I/O.
//!
//! # Files
//! - `config.rs`: the controller's settings and their check ([`ControllerConfig`],
//!   [`ValidControllerConfig`], [`GpConfig`]).
//! - `mdp.rs`: the MDP's state, actions and reward ([`Ema`], [`LossTracker`], [`State`],
//!   [`AdaptAction`], [`reward`], [`size_term`]).
//! - `gp.rs`: the Gaussian-process Q approximator ([`GpRegressor`]).
//! - `qlearning.rs`: the phases and the Q-learning controller ([`Phase`], [`QController`]).

mod config;
mod gp;
mod mdp;
mod qlearning;

#[cfg(test)]
mod tests;

pub use config::{ControllerConfig, ControllerConfigError, GpConfig, ValidControllerConfig};
pub use gp::GpRegressor;
pub use mdp::{reward, size_term, AdaptAction, Ema, LossTracker, State};
pub use qlearning::{Phase, QController};
