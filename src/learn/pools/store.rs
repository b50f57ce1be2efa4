//! The storage both pools share: at most tau batches, oldest evicted first; uniform
//! sampling without replacement; heap-byte accounting that counts a shared image once.

use super::batch::PoolBatch;
use crate::preprocess::Observation;
use rand::Rng;
use std::collections::{HashSet, VecDeque};
use std::sync::Arc;

/// Heap bytes of one image behind an `Arc`: the Arc's two counters and the `Observation`
/// header, plus the pixel buffer (a `Box<[u8]>`, whose length is its capacity).
fn image_heap_bytes(img: &Observation) -> usize {
    2 * std::mem::size_of::<usize>() + std::mem::size_of::<Observation>() + img.pixels().len()
}

/// Heap bytes of `batches` and their distinct images, counting each image once across
/// every call sharing `seen` (so two pools holding the same image count it once).
pub(super) fn batches_heap_bytes<'a>(
    batches: impl Iterator<Item = &'a PoolBatch>,
    seen: &mut HashSet<*const Observation>,
) -> usize {
    let mut bytes = 0;
    for b in batches {
        bytes += b.images.capacity() * std::mem::size_of::<Arc<Observation>>();
        for img in &b.images {
            if seen.insert(Arc::as_ptr(img)) {
                bytes += image_heap_bytes(img);
            }
        }
    }
    bytes
}

/// `n` distinct batches of `deque`, chosen uniformly without replacement (all of them, in
/// random order, when `n >= len`). Deterministic for a seeded `rng`.
fn sample_deque<'a, R: Rng + ?Sized>(
    deque: &'a VecDeque<PoolBatch>,
    n: usize,
    rng: &mut R,
) -> Vec<&'a PoolBatch> {
    rand::seq::index::sample(rng, deque.len(), n.min(deque.len()))
        .into_iter()
        .map(|i| &deque[i])
        .collect()
}

/// At most tau batches, oldest first, evicting the oldest: the storage both pools share
/// (they differ only in what they admit).
#[derive(Debug, Clone, PartialEq)]
pub(super) struct BoundedBatches {
    pub(super) tau: usize,
    pub(super) batches: VecDeque<PoolBatch>,
}

impl BoundedBatches {
    pub(super) fn new(tau: usize) -> Self {
        BoundedBatches {
            tau,
            batches: VecDeque::new(),
        }
    }

    /// Appends `batches`, then drops the oldest, one batch at a time, while more than tau
    /// are held (eq. 6, third case, for B_ft).
    pub(super) fn extend<'a>(&mut self, batches: impl IntoIterator<Item = &'a PoolBatch>) {
        self.batches.extend(batches.into_iter().cloned());
        while self.batches.len() > self.tau {
            self.batches.pop_front();
        }
    }

    pub(super) fn sample<R: Rng + ?Sized>(&self, n: usize, rng: &mut R) -> Vec<&PoolBatch> {
        sample_deque(&self.batches, n, rng)
    }

    pub(super) fn memory_bytes(&self) -> usize {
        self.ring_bytes() + batches_heap_bytes(self.batches.iter(), &mut HashSet::new())
    }

    pub(super) fn ring_bytes(&self) -> usize {
        self.batches.capacity() * std::mem::size_of::<PoolBatch>()
    }
}
