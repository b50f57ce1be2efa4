//! B_r and B_ft (eq. 6), and both together: what each admits and evicts, sampling and
//! memory. Their byte form is in `codec.rs`.

use super::batch::PoolBatch;
use super::store::{batches_heap_bytes, BoundedBatches};
use crate::learn::Labels;
use crate::preprocess::Observation;
use rand::Rng;
use std::collections::HashSet;
use std::sync::Arc;

/// The paper's pool size tau, in batches (section 5: "tau = 10000").
pub const PAPER_TAU: usize = 10_000;

/// B_r (section 4): the tau most recently observed batches, a ring buffer that evicts the
/// oldest batch first. Increment(Delta) trains new neurons on it; during the first eta1
/// steps the network trains on it.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayPool {
    pub(super) store: BoundedBatches,
}

impl ReplayPool {
    /// An empty B_r holding at most `tau` batches (the paper: 10000). With `tau == 0` it
    /// holds nothing.
    pub fn new(tau: usize) -> Self {
        ReplayPool {
            store: BoundedBatches::new(tau),
        }
    }

    /// The capacity tau, in batches.
    pub fn tau(&self) -> usize {
        self.store.tau
    }

    /// Number of batches held, at most tau.
    pub fn len(&self) -> usize {
        self.store.batches.len()
    }

    /// `true` if no batch is held.
    pub fn is_empty(&self) -> bool {
        self.store.batches.is_empty()
    }

    /// Appends `batch`, evicting the oldest batches while more than tau are held.
    pub fn push(&mut self, batch: PoolBatch) {
        self.store.extend([&batch]);
    }

    /// Appends clones of `batches` (cheap: images are shared), oldest first.
    pub fn extend(&mut self, batches: &[PoolBatch]) {
        self.store.extend(batches);
    }

    /// The batches, oldest first.
    pub fn iter(&self) -> impl ExactSizeIterator<Item = &PoolBatch> + '_ {
        self.store.batches.iter()
    }

    /// `n` distinct batches chosen uniformly without replacement (all of them, in random
    /// order, when `n >= len`): bounds the cost of training on the pool.
    pub fn sample<R: Rng + ?Sized>(&self, n: usize, rng: &mut R) -> Vec<&PoolBatch> {
        self.store.sample(n, rng)
    }

    /// Heap bytes held by this pool: the ring buffer, every batch's image list and each
    /// distinct image once (allocator bookkeeping excluded). Images also held elsewhere
    /// are counted in full; see [`Pools::memory_bytes`] for both pools together. O(images).
    pub fn memory_bytes(&self) -> usize {
        self.store.memory_bytes()
    }

    /// `n` images drawn one at a time with replacement, each with its batch's labels: a
    /// batch chosen uniformly, then one of its images. Batches hold equally many images
    /// but for a decision's last, so this is close to uniform over the images; unlike
    /// [`ReplayPool::sample`], consecutive frames of one move rarely share a minibatch.
    /// Empty when the pool is.
    pub fn sample_images<R: Rng + ?Sized>(
        &self,
        n: usize,
        rng: &mut R,
    ) -> Vec<(&Arc<Observation>, Labels)> {
        let batches = &self.store.batches;
        if batches.is_empty() {
            return Vec::new();
        }
        (0..n)
            .filter_map(|_| {
                let b = &batches[rng.random_range(0..batches.len())];
                if b.images.is_empty() {
                    return None;
                }
                Some((&b.images[rng.random_range(0..b.images.len())], b.labels))
            })
            .collect()
    }
}

/// B_ft (eq. 6): the batches of the episodes the network got wrong, used by Pool to
/// fine-tune the whole network.
///
/// After each episode i, with y^i its label (1 = no bump):
/// - y^i = 0 (the episode bumped): add D^i;
/// - y^i = 1 and y^{i-1} = 0 (succeeded right after a bump): add D^i;
/// - then drop the oldest batch while |B_ft| > tau;
/// - otherwise B_ft is unchanged.
///
/// The outcome of the previous episode is tracked inside; before the first episode there
/// is no previous bump, so a first successful episode is not added.
#[derive(Debug, Clone, PartialEq)]
pub struct FineTunePool {
    pub(super) store: BoundedBatches,
    /// Outcome (y = 1 means safe) of the last episode pushed, `None` before the first.
    pub(super) prev_safe: Option<bool>,
}

impl FineTunePool {
    /// An empty B_ft holding at most `tau` batches (the paper: 10000).
    pub fn new(tau: usize) -> Self {
        FineTunePool {
            store: BoundedBatches::new(tau),
            prev_safe: None,
        }
    }

    /// The capacity tau, in batches.
    pub fn tau(&self) -> usize {
        self.store.tau
    }

    /// Number of batches held, |B_ft| <= tau.
    pub fn len(&self) -> usize {
        self.store.batches.len()
    }

    /// `true` if no batch is held.
    pub fn is_empty(&self) -> bool {
        self.store.batches.is_empty()
    }

    /// The outcome of the last episode pushed (`Some(true)` = safe), `None` before any.
    pub fn previous_outcome(&self) -> Option<bool> {
        self.prev_safe
    }

    /// Applies eq. 6 for one episode whose data is `batches` and whose outcome is `safe`
    /// (y^i = 1). Returns whether the episode's batches were added. An episode with no
    /// batches still counts as the previous episode for the next call.
    pub fn push_episode(&mut self, batches: &[PoolBatch], safe: bool) -> bool {
        let bumped_before = self.prev_safe == Some(false);
        let add = !safe || bumped_before;
        self.prev_safe = Some(safe);
        if add {
            self.store.extend(batches);
        }
        add
    }

    /// The batches, oldest first.
    pub fn iter(&self) -> impl ExactSizeIterator<Item = &PoolBatch> + '_ {
        self.store.batches.iter()
    }

    /// `n` distinct batches chosen uniformly without replacement (all of them, in random
    /// order, when `n >= len`): bounds the cost of a Pool step.
    pub fn sample<R: Rng + ?Sized>(&self, n: usize, rng: &mut R) -> Vec<&PoolBatch> {
        self.store.sample(n, rng)
    }

    /// Heap bytes held by this pool, as [`ReplayPool::memory_bytes`].
    pub fn memory_bytes(&self) -> usize {
        self.store.memory_bytes()
    }
}

/// Both pools of one network, fed together so that they share images.
#[derive(Debug, Clone, PartialEq)]
pub struct Pools {
    /// B_r, the tau most recent batches.
    pub b_r: ReplayPool,
    /// B_ft, eq. 6.
    pub b_ft: FineTunePool,
}

impl Pools {
    /// Empty B_r and B_ft, both of capacity `tau` batches.
    pub fn new(tau: usize) -> Self {
        Pools {
            b_r: ReplayPool::new(tau),
            b_ft: FineTunePool::new(tau),
        }
    }

    /// Records one episode: every batch goes to B_r, and B_ft applies eq. 6. Returns
    /// whether B_ft took the batches.
    pub fn push_episode(&mut self, batches: &[PoolBatch], safe: bool) -> bool {
        self.b_r.extend(batches);
        self.b_ft.push_episode(batches, safe)
    }

    /// Heap bytes held by both pools, each distinct image counted once. O(images).
    pub fn memory_bytes(&self) -> usize {
        let mut seen = HashSet::new();
        self.b_r.store.ring_bytes()
            + self.b_ft.store.ring_bytes()
            + batches_heap_bytes(self.b_r.iter(), &mut seen)
            + batches_heap_bytes(self.b_ft.iter(), &mut seen)
    }
}
