//! One stored batch: the images of one decision and their labels.

use crate::action::Action;
use crate::learn::Labels;
use crate::preprocess::Observation;
use std::sync::Arc;

/// One stored batch: images seen at one decision (up to 5, the paper's batch size) and the
/// labels of the heads they train: the move taken by its bump (y = 1 safe, 0 bumped), and
/// with dense self-supervision the other moves too.
#[derive(Debug, Clone, PartialEq)]
pub struct PoolBatch {
    /// The label of every image, per move.
    pub labels: Labels,
    /// The images, shared with the other pool and with the learner.
    pub images: Vec<Arc<Observation>>,
}

impl PoolBatch {
    /// A batch of `action` labelled `safe` made of `images` (the paper's single label).
    pub fn new(action: Action, safe: bool, images: Vec<Arc<Observation>>) -> Self {
        PoolBatch::labelled(Labels::one(action, safe), images)
    }

    /// A batch with `labels` made of `images`.
    pub fn labelled(labels: Labels, images: Vec<Arc<Observation>>) -> Self {
        PoolBatch { labels, images }
    }
}
