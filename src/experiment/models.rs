//! Builds the learner of each model kind under a method's settings (section 5's paper
//! settings with `--method paper`).

use super::config::Policy;
use crate::checked::Validate;
use crate::learn::model::Model;
use crate::learn::Learner;
use crate::method::{Method, Tuning};

/// The learner for `kind` with `layers` hidden layers, seeded, under `method` with
/// `overrides`; `None` for the reference policies, which do not learn. A setting the
/// learner's check refuses is an error naming it.
pub fn build(
    kind: Policy,
    layers: usize,
    seed: u64,
    method: Method,
    overrides: &Tuning,
) -> Result<Option<Box<dyn Learner + Send>>, String> {
    let Some(learner) = kind.learner() else {
        return Ok(None);
    };
    let cfg = method
        .learner_params(learner, layers, overrides)
        .with_seed(seed)
        .validate()
        .map_err(|e| format!("{kind}: {e}"))?;
    Ok(Some(Box::new(Model::new(cfg))))
}
