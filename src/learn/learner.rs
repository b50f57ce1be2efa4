//! The learner's interface and what it trades in: the [`Learner`] trait every model
//! implements, the [`Labels`] of one decision's images, the [`TrainReport`] of a call to
//! train, and the [`Adaptation`] the RA-DAE controller performs.

use super::network;
use crate::action::{Action, NUM_ACTIONS};
use crate::preprocess::Observation;
use serde::{Deserialize, Serialize};

/// A structural change made by the RA-DAE controller (eq. 2), or a Pool step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Adaptation {
    /// Fine-tune the whole network on B_ft.
    Pool,
    /// Add `delta` neurons to hidden layer `layer` (0-based).
    Increment {
        /// Hidden layer, 0-based.
        layer: usize,
        /// Neurons added.
        delta: usize,
    },
    /// Merge `delta` pairs of neurons of hidden layer `layer` (0-based).
    Merge {
        /// Hidden layer, 0-based.
        layer: usize,
        /// Neurons removed.
        delta: usize,
    },
}

impl Adaptation {
    /// The name episodes.csv uses: `pool`, `increment` or `merge`.
    pub fn name(self) -> &'static str {
        match self {
            Adaptation::Pool => "pool",
            Adaptation::Increment { .. } => "increment",
            Adaptation::Merge { .. } => "merge",
        }
    }

    /// The hidden layer (0-based) Increment or Merge changed; `None` for Pool.
    pub fn layer(self) -> Option<usize> {
        match self {
            Adaptation::Pool => None,
            Adaptation::Increment { layer, .. } | Adaptation::Merge { layer, .. } => Some(layer),
        }
    }
}

/// The labels of one decision's images, one per move: `Some(true)` safe (y = 1),
/// `Some(false)` blocked (y = 0), `None` unknown (that head is not trained).
///
/// The paper labels only the move taken, by its bump (Algorithm 1): [`Labels::one`].
/// Dense self-supervision adds the laser's verdict on the other moves
/// ([`crate::safety::corridor`]), so every head learns at every decision.
///
/// ```
/// use radae_nav::learn::Labels;
/// use radae_nav::Action;
/// let l = Labels::one(Action::Left, false).with(Action::Straight, Some(true));
/// assert_eq!(l.get(Action::Left), Some(false));
/// assert_eq!(l.get(Action::Right), None);
/// assert_eq!(l.count(), 2);
/// assert_eq!(Labels::from_byte(l.to_byte()), Some(l));
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash, Serialize, Deserialize)]
pub struct Labels(pub [Option<bool>; NUM_ACTIONS]);

impl Labels {
    /// No move labelled.
    pub const NONE: Labels = Labels([None; NUM_ACTIONS]);

    /// Only `action` labelled: the paper's label of the move taken.
    pub fn one(action: Action, safe: bool) -> Self {
        Labels::NONE.with(action, Some(safe))
    }

    /// This set with `action`'s label replaced.
    pub fn with(mut self, action: Action, label: Option<bool>) -> Self {
        self.0[action.index()] = label;
        self
    }

    /// The label of `action`.
    pub fn get(&self, action: Action) -> Option<bool> {
        self.0[action.index()]
    }

    /// Moves labelled.
    pub fn count(&self) -> usize {
        self.0.iter().filter(|l| l.is_some()).count()
    }

    /// The heads' targets y (1 safe, 0 blocked) for the network.
    pub fn targets(&self) -> network::HeadTargets {
        self.0.map(|l| l.map(|safe| if safe { 1.0 } else { 0.0 }))
    }

    /// One byte, 2 bits per move from L (bits 0-1): 0 none, 1 safe, 2 blocked.
    pub fn to_byte(&self) -> u8 {
        self.0.iter().enumerate().fold(0u8, |acc, (k, l)| {
            acc | (match l {
                None => 0u8,
                Some(true) => 1,
                Some(false) => 2,
            } << (2 * k))
        })
    }

    /// The inverse of [`Labels::to_byte`]; `None` for a byte no labels encode to.
    pub fn from_byte(b: u8) -> Option<Self> {
        if b >> (2 * NUM_ACTIONS) != 0 {
            return None;
        }
        let mut out = Labels::NONE;
        for k in 0..NUM_ACTIONS {
            out.0[k] = match (b >> (2 * k)) & 3 {
                0 => None,
                1 => Some(true),
                2 => Some(false),
                _ => return None,
            };
        }
        Some(out)
    }
}

/// What one call to [`Learner::train`] did.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct TrainReport {
    /// Mean generative (reconstruction) error of the batches, L_g.
    pub l_gen: f32,
    /// Mean discriminative error of the trained head, L_c.
    pub l_disc: f32,
    /// The adaptation performed after training, if any.
    pub adaptation: Option<Adaptation>,
}

/// A model that learns, online, which moves are safe from camera images.
pub trait Learner {
    /// Short name: `radae`, `sdae` or `lr`.
    fn name(&self) -> &'static str;

    /// Trains the head of `action` on `images` (the images seen when `action` was
    /// chosen), all labelled `safe` (y = 1) or bumped (y = 0), then takes one
    /// adaptation step (RA-DAE) or pool step (SDAE). Algorithm 1, "Train RA-DAE_a".
    fn train(&mut self, action: Action, images: &[Observation], safe: bool) -> TrainReport {
        self.train_labelled(images, Labels::one(action, safe), safe)
    }

    /// Trains every labelled head on `images` (the images seen at the decision), then
    /// takes the adaptation step. `safe` is the outcome of the move taken: it drives
    /// B_ft's admission (eq. 6). [`Learner::train`] is this with one label.
    fn train_labelled(
        &mut self,
        images: &[Observation],
        labels: Labels,
        safe: bool,
    ) -> TrainReport {
        self.train_groups(&[(labels, images)], safe)
    }

    /// One episode whose images come in groups with labels of their own (the laser's
    /// verdict at the pose each group was seen from): every group is split into batches
    /// that train its labelled heads, then one adaptation step. `safe` as in
    /// [`Learner::train_labelled`].
    fn train_groups(&mut self, groups: &[(Labels, &[Observation])], safe: bool) -> TrainReport;

    /// p_k for every move k: the mean output of head k over `images` (eq. 5's inputs).
    fn predict(&self, images: &[Observation]) -> [f32; NUM_ACTIONS];

    /// Current size of every hidden layer (empty for logistic regression).
    fn layer_sizes(&self) -> Vec<usize>;

    /// The last adaptation performed, if any.
    fn last_adaptation(&self) -> Option<Adaptation>;

    /// The network behind the heads, for drawing its filters
    /// ([`visualize`](super::visualize)); `None` for a learner without one. The experiment
    /// holds its learners as `dyn Learner`, so this is how it reaches the first RA-DAE's
    /// layers at the end of a run.
    fn network(&self) -> Option<&network::Network> {
        None
    }
}
