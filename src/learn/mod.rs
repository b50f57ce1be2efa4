//! The learning core: RA-DAE (section 4), and the SDAE and logistic-regression baselines
//! it is compared against (section 5).
//!
//! Every model implements [`Learner`]: train the head of one move on the images seen
//! when that move was chosen, labelled by whether it ended without a bump; predict
//! p_k = P(move k is safe | images) for every move.
//!
//! - `learner.rs` (re-exported here): [`Learner`], [`Labels`], [`TrainReport`],
//!   [`Adaptation`].
//! - [`config`]: hyperparameters, checked once ([`crate::checked::Validate`] on
//!   [`config::LearnerConfig`]).
//! - [`network`]: tied-weight sigmoid DAE layers and the K heads; L_gen, L_disc, the
//!   combined objective, plain SGD; how mean subtraction meets cross-entropy.
//! - [`adapt`]: Increment(Delta) and Merge(Delta) on a network whose layers change size.
//! - [`pools`]: B_r and B_ft (eq. 6); [`controller`]: the adaptation MDP and its
//!   Q-learning controller (eqs. 1-4).
//! - [`model`]: RA-DAE, SDAE and LR as one [`model::Model`]; the episode, the step
//!   budgets, how the per-layer controllers share the work.
//! - [`checkpoint`]: versioned, checksummed, atomic save / load of a whole model.
//! - [`visualize`]: activation-maximisation filters as PNG grids (the filter figure).
//!
//! ```
//! use radae_nav::learn::{checkpoint, model::Model, Learner};
//! use radae_nav::preprocess::{Observation, INPUT_DIM};
//! use radae_nav::Action;
//! let mut m = Model::radae(3, 7).unwrap();
//! let seen = vec![Observation::from_pixels(vec![90; INPUT_DIM]).unwrap(); 10];
//! let report = m.train(Action::Left, &seen, false); // the move bumped: y = 0
//! assert_eq!(report.adaptation, None); // warm-up (n <= eta1)
//! let p = m.predict(&seen[5..]);
//! assert!(p[0] < 0.5); // head L learned "not safe" for these images
//! let dir = tempfile::tempdir().unwrap();
//! checkpoint::save(&m, &dir.path().join("m.ckpt")).unwrap();
//! ```

pub mod adapt;
pub mod checkpoint;
pub mod config;
pub mod controller;
mod learner;
pub(crate) mod math;
pub mod model;
pub mod network;
pub mod pools;
pub mod visualize;

pub use learner::{Adaptation, Labels, Learner, TrainReport};
