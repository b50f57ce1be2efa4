//! The data pools of RA-DAE (section 4): B_r, the tau most recent batches, and B_ft, the
//! fine-tuning pool of eq. 6 (ALGORITHM.md section 3).
//!
//! Images are stored as the camera's 8-bit [`Observation`]s behind an [`Arc`], so an image
//! held by both pools costs its 7424 bytes once; at tau = 10000 batches of 5 images an `f32`
//! copy would take 1.5 GB per pool, the 8-bit shared form at most 0.75 GB for both.
//!
//! Both pools serialise compactly ([`ReplayPool::to_bytes`], [`Pools::to_bytes`]): one table
//! of distinct images as raw bytes, then batches as indices into it, so sharing survives a
//! checkpoint. Decoding checks every length and index: a truncated or foreign buffer gives a
//! [`PoolDecodeError`], never a panic.

use super::Labels;
use crate::action::Action;
use crate::preprocess::{Observation, INPUT_DIM};
use rand::Rng;
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use std::collections::{HashMap, HashSet, VecDeque};
use std::sync::Arc;
use thiserror::Error;

/// The paper's pool size tau, in batches (section 5: "tau = 10000").
pub const PAPER_TAU: usize = 10_000;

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

/// Heap bytes of one image behind an `Arc`: the Arc's two counters and the `Observation`
/// header, plus the pixel buffer (a `Box<[u8]>`, whose length is its capacity).
fn image_heap_bytes(img: &Observation) -> usize {
    2 * std::mem::size_of::<usize>() + std::mem::size_of::<Observation>() + img.pixels().len()
}

/// Heap bytes of `batches` and their distinct images, counting each image once across
/// every call sharing `seen` (so two pools holding the same image count it once).
fn batches_heap_bytes<'a>(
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
struct BoundedBatches {
    tau: usize,
    batches: VecDeque<PoolBatch>,
}

impl BoundedBatches {
    fn new(tau: usize) -> Self {
        BoundedBatches {
            tau,
            batches: VecDeque::new(),
        }
    }

    /// Appends `batches`, then drops the oldest, one batch at a time, while more than tau
    /// are held (eq. 6, third case, for B_ft).
    fn extend<'a>(&mut self, batches: impl IntoIterator<Item = &'a PoolBatch>) {
        self.batches.extend(batches.into_iter().cloned());
        while self.batches.len() > self.tau {
            self.batches.pop_front();
        }
    }

    fn sample<R: Rng + ?Sized>(&self, n: usize, rng: &mut R) -> Vec<&PoolBatch> {
        sample_deque(&self.batches, n, rng)
    }

    fn memory_bytes(&self) -> usize {
        self.ring_bytes() + batches_heap_bytes(self.batches.iter(), &mut HashSet::new())
    }

    fn ring_bytes(&self) -> usize {
        self.batches.capacity() * std::mem::size_of::<PoolBatch>()
    }
}

/// B_r (section 4): the tau most recently observed batches, a ring buffer that evicts the
/// oldest batch first. Increment(Delta) trains new neurons on it; during the first eta1
/// steps the network trains on it.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayPool {
    store: BoundedBatches,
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

    /// Compact serialisation: raw image bytes plus batch indices (see the module docs).
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut enc = Encoder::new(KIND_REPLAY);
        enc.section(self.store.tau, None, &self.store.batches);
        enc.finish()
    }

    /// Inverse of [`ReplayPool::to_bytes`]; an `Err` for any truncated or foreign buffer.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, PoolDecodeError> {
        let mut dec = Decoder::new(bytes, KIND_REPLAY)?;
        let (tau, _, batches) = dec.section(false)?;
        dec.finish()?;
        Ok(ReplayPool {
            store: BoundedBatches { tau, batches },
        })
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
    store: BoundedBatches,
    /// Outcome (y = 1 means safe) of the last episode pushed, `None` before the first.
    prev_safe: Option<bool>,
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

    /// Compact serialisation, including the previous episode's outcome.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut enc = Encoder::new(KIND_FINE_TUNE);
        enc.section(self.store.tau, Some(self.prev_safe), &self.store.batches);
        enc.finish()
    }

    /// Inverse of [`FineTunePool::to_bytes`]; an `Err` for any truncated or foreign buffer.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, PoolDecodeError> {
        let mut dec = Decoder::new(bytes, KIND_FINE_TUNE)?;
        let (tau, prev_safe, batches) = dec.section(true)?;
        dec.finish()?;
        Ok(FineTunePool {
            store: BoundedBatches { tau, batches },
            prev_safe,
        })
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

    /// Compact serialisation of both pools with one image table, so images shared by the
    /// pools are written once and shared again after [`Pools::from_bytes`].
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut enc = Encoder::new(KIND_BOTH);
        enc.section(self.b_r.store.tau, None, &self.b_r.store.batches);
        let ft = &self.b_ft.store;
        enc.section(ft.tau, Some(self.b_ft.prev_safe), &ft.batches);
        enc.finish()
    }

    /// Inverse of [`Pools::to_bytes`]; an `Err` for any truncated or foreign buffer.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, PoolDecodeError> {
        let mut dec = Decoder::new(bytes, KIND_BOTH)?;
        let (tau_r, _, b_r) = dec.section(false)?;
        let (tau_ft, prev_safe, b_ft) = dec.section(true)?;
        dec.finish()?;
        Ok(Pools {
            b_r: ReplayPool {
                store: BoundedBatches {
                    tau: tau_r,
                    batches: b_r,
                },
            },
            b_ft: FineTunePool {
                store: BoundedBatches {
                    tau: tau_ft,
                    batches: b_ft,
                },
                prev_safe,
            },
        })
    }
}

// ---------------------------------------------------------------------------------------
// Compact byte format (little-endian):
//   magic "RADAEPL" + version byte 1, kind byte (1 = B_r, 2 = B_ft, 3 = both),
//   n_images u32, then n_images x INPUT_DIM raw grey levels,
//   then one section per pool: tau u64, [B_ft only: previous outcome u8: 0 none, 1 safe,
//   2 bumped], n_batches u32, per batch: labels u8 ([`Labels::to_byte`]), n u32, n x u32
//   image index. Version 1 (one label per batch) had action u8, safe u8 for the labels
//   byte; it is still read.
// The buffer must be consumed exactly.
// ---------------------------------------------------------------------------------------

const MAGIC: &[u8; 7] = b"RADAEPL";
const VERSION: u8 = 2;
const KIND_REPLAY: u8 = 1;
const KIND_FINE_TUNE: u8 = 2;
const KIND_BOTH: u8 = 3;

/// Why a pool buffer could not be decoded.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum PoolDecodeError {
    /// The buffer ended early.
    #[error("pool buffer truncated: needed {needed} more bytes at offset {offset}")]
    Truncated {
        /// Offset where reading failed.
        offset: usize,
        /// Bytes that were missing.
        needed: usize,
    },
    /// The buffer does not start with the pool magic.
    #[error("not a pool buffer (bad magic)")]
    BadMagic,
    /// The format version is not one this code reads.
    #[error("unsupported pool format version {0}")]
    UnsupportedVersion(u8),
    /// The buffer holds another kind of pool.
    #[error("pool buffer holds kind {found}, expected kind {expected}")]
    WrongKind {
        /// Kind expected by the caller.
        expected: u8,
        /// Kind found in the buffer.
        found: u8,
    },
    /// A pool holds more batches than its tau.
    #[error("pool holds {len} batches but tau is {tau}")]
    OverCapacity {
        /// Batches in the buffer.
        len: usize,
        /// The pool's tau.
        tau: usize,
    },
    /// An action byte is not 0, 1 or 2.
    #[error("invalid action byte {0}")]
    BadAction(u8),
    /// A flag byte has an invalid value.
    #[error("invalid flag byte {0}")]
    BadFlag(u8),
    /// A batch refers to an image that is not in the table.
    #[error("image index {index} out of range ({n_images} images)")]
    BadImageIndex {
        /// The index read.
        index: usize,
        /// Images in the table.
        n_images: usize,
    },
    /// Bytes remain after the last pool.
    #[error("{0} trailing bytes after the pools")]
    TrailingBytes(usize),
}

struct Encoder {
    images: Vec<u8>,
    n_images: u32,
    index: HashMap<*const Observation, u32>,
    sections: Vec<u8>,
    kind: u8,
}

impl Encoder {
    fn new(kind: u8) -> Self {
        Encoder {
            images: Vec::new(),
            n_images: 0,
            index: HashMap::new(),
            sections: Vec::new(),
            kind,
        }
    }

    fn section(&mut self, tau: usize, prev: Option<Option<bool>>, batches: &VecDeque<PoolBatch>) {
        let s = &mut self.sections;
        s.extend_from_slice(&(tau as u64).to_le_bytes());
        if let Some(prev) = prev {
            s.push(match prev {
                None => 0,
                Some(true) => 1,
                Some(false) => 2,
            });
        }
        s.extend_from_slice(&(batches.len() as u32).to_le_bytes());
        for b in batches {
            s.push(b.labels.to_byte());
            // Counts fit u32: 2^32 images would not fit in memory.
            s.extend_from_slice(&(b.images.len() as u32).to_le_bytes());
            for img in &b.images {
                let idx = *self.index.entry(Arc::as_ptr(img)).or_insert_with(|| {
                    self.images.extend_from_slice(img.pixels());
                    self.n_images += 1;
                    self.n_images - 1
                });
                s.extend_from_slice(&idx.to_le_bytes());
            }
        }
    }

    fn finish(self) -> Vec<u8> {
        let mut out = Vec::with_capacity(16 + self.images.len() + self.sections.len());
        out.extend_from_slice(MAGIC);
        out.push(VERSION);
        out.push(self.kind);
        out.extend_from_slice(&self.n_images.to_le_bytes());
        out.extend_from_slice(&self.images);
        out.extend_from_slice(&self.sections);
        out
    }
}

struct Decoder<'a> {
    buf: &'a [u8],
    pos: usize,
    images: Vec<Arc<Observation>>,
    version: u8,
}

impl<'a> Decoder<'a> {
    fn new(buf: &'a [u8], kind: u8) -> Result<Self, PoolDecodeError> {
        let mut d = Decoder {
            buf,
            pos: 0,
            images: Vec::new(),
            version: VERSION,
        };
        if d.take(MAGIC.len()).map_err(|_| PoolDecodeError::BadMagic)? != MAGIC {
            return Err(PoolDecodeError::BadMagic);
        }
        let version = d.u8()?;
        if !(1..=VERSION).contains(&version) {
            return Err(PoolDecodeError::UnsupportedVersion(version));
        }
        d.version = version;
        let found = d.u8()?;
        if found != kind {
            return Err(PoolDecodeError::WrongKind {
                expected: kind,
                found,
            });
        }
        let n = d.u32()? as usize;
        // Check the whole table is present before allocating for it.
        let table = d.take(n.saturating_mul(INPUT_DIM))?;
        d.images = table
            .chunks_exact(INPUT_DIM)
            .map(|px| {
                Arc::new(Observation::from_pixels(px.to_vec()).expect("chunk is INPUT_DIM long"))
            })
            .collect();
        Ok(d)
    }

    fn take(&mut self, n: usize) -> Result<&'a [u8], PoolDecodeError> {
        let rest = self.buf.len() - self.pos;
        if n > rest {
            return Err(PoolDecodeError::Truncated {
                offset: self.pos,
                needed: n - rest,
            });
        }
        let s = &self.buf[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }

    fn u8(&mut self) -> Result<u8, PoolDecodeError> {
        Ok(self.take(1)?[0])
    }

    fn u32(&mut self) -> Result<u32, PoolDecodeError> {
        Ok(u32::from_le_bytes(
            self.take(4)?.try_into().expect("4 bytes"),
        ))
    }

    fn u64(&mut self) -> Result<u64, PoolDecodeError> {
        Ok(u64::from_le_bytes(
            self.take(8)?.try_into().expect("8 bytes"),
        ))
    }

    fn bool(&mut self) -> Result<bool, PoolDecodeError> {
        match self.u8()? {
            0 => Ok(false),
            1 => Ok(true),
            b => Err(PoolDecodeError::BadFlag(b)),
        }
    }

    /// Reads one pool section: tau, the previous outcome (B_ft only) and the batches.
    #[allow(clippy::type_complexity)]
    fn section(
        &mut self,
        with_prev: bool,
    ) -> Result<(usize, Option<bool>, VecDeque<PoolBatch>), PoolDecodeError> {
        let tau = usize::try_from(self.u64()?).unwrap_or(usize::MAX);
        let prev = if with_prev {
            match self.u8()? {
                0 => None,
                1 => Some(true),
                2 => Some(false),
                b => return Err(PoolDecodeError::BadFlag(b)),
            }
        } else {
            None
        };
        let len = self.u32()? as usize;
        if len > tau {
            return Err(PoolDecodeError::OverCapacity { len, tau });
        }
        // Each batch takes at least 6 bytes: never reserve more than the buffer can hold.
        let mut batches = VecDeque::with_capacity(len.min((self.buf.len() - self.pos) / 6));
        for _ in 0..len {
            let labels = if self.version == 1 {
                let a = self.u8()?;
                let action = Action::from_index(a as usize).ok_or(PoolDecodeError::BadAction(a))?;
                Labels::one(action, self.bool()?)
            } else {
                let b = self.u8()?;
                Labels::from_byte(b).ok_or(PoolDecodeError::BadFlag(b))?
            };
            let n = self.u32()? as usize;
            let mut images = Vec::with_capacity(n.min((self.buf.len() - self.pos) / 4));
            for _ in 0..n {
                let index = self.u32()? as usize;
                let img = self
                    .images
                    .get(index)
                    .ok_or(PoolDecodeError::BadImageIndex {
                        index,
                        n_images: self.images.len(),
                    })?;
                images.push(Arc::clone(img));
            }
            batches.push_back(PoolBatch { labels, images });
        }
        Ok((tau, prev, batches))
    }

    fn finish(self) -> Result<(), PoolDecodeError> {
        match self.buf.len() - self.pos {
            0 => Ok(()),
            n => Err(PoolDecodeError::TrailingBytes(n)),
        }
    }
}

/// Serde support through the compact byte form: binary formats store it as one byte
/// string. (A JSON serialiser writes bytes as an array of numbers: store pools in a
/// separate binary file with `to_bytes` instead.)
macro_rules! serde_via_bytes {
    ($t:ty) => {
        impl Serialize for $t {
            fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
                s.serialize_bytes(&self.to_bytes())
            }
        }

        impl<'de> Deserialize<'de> for $t {
            fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
                let bytes = d.deserialize_byte_buf(BytesVisitor)?;
                <$t>::from_bytes(&bytes).map_err(serde::de::Error::custom)
            }
        }
    };
}

/// Accepts a byte string or a sequence of bytes (what text formats make of bytes).
struct BytesVisitor;

impl<'de> serde::de::Visitor<'de> for BytesVisitor {
    type Value = Vec<u8>;

    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        f.write_str("a pool as a byte string")
    }

    fn visit_bytes<E: serde::de::Error>(self, v: &[u8]) -> Result<Vec<u8>, E> {
        Ok(v.to_vec())
    }

    fn visit_byte_buf<E: serde::de::Error>(self, v: Vec<u8>) -> Result<Vec<u8>, E> {
        Ok(v)
    }

    fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut seq: A) -> Result<Vec<u8>, A::Error> {
        let mut v = Vec::with_capacity(seq.size_hint().unwrap_or(0).min(1 << 20));
        while let Some(b) = seq.next_element::<u8>()? {
            v.push(b);
        }
        Ok(v)
    }
}

serde_via_bytes!(ReplayPool);
serde_via_bytes!(FineTunePool);
serde_via_bytes!(Pools);

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    /// An image whose first pixel identifies it (`id % 256`), the rest constant.
    fn img(id: usize) -> Arc<Observation> {
        let mut px = vec![(id / 256 % 256) as u8; INPUT_DIM];
        px[0] = (id % 256) as u8;
        Arc::new(Observation::from_pixels(px).unwrap())
    }

    /// A batch of `n` fresh images with ids from `first`, whose first image tags it.
    fn batch(first: usize, n: usize, safe: bool) -> PoolBatch {
        PoolBatch::new(
            Action::ALL[first % 3],
            safe,
            (first..first + n).map(img).collect(),
        )
    }

    /// The tag (first pixel of the first image) of every batch, oldest first.
    fn tags<'a>(it: impl Iterator<Item = &'a PoolBatch>) -> Vec<u8> {
        it.map(|b| b.images[0].pixels()[0]).collect()
    }

    #[test]
    fn replay_pool_evicts_oldest_first() {
        let mut b_r = ReplayPool::new(3);
        for t in 0..5 {
            b_r.push(batch(t, 1, true));
        }
        assert_eq!(b_r.len(), 3);
        assert_eq!(tags(b_r.iter()), vec![2, 3, 4]);
        b_r.extend(&[batch(10, 1, false), batch(11, 1, false)]);
        assert_eq!(tags(b_r.iter()), vec![4, 10, 11]);
    }

    #[test]
    fn eq6_first_safe_episode_is_not_added() {
        let mut b_ft = FineTunePool::new(100);
        assert_eq!(b_ft.previous_outcome(), None);
        assert!(!b_ft.push_episode(&[batch(1, 5, true)], true));
        assert!(b_ft.is_empty());
        assert_eq!(b_ft.previous_outcome(), Some(true));
    }

    #[test]
    fn eq6_bumped_episode_is_added() {
        let mut b_ft = FineTunePool::new(100);
        // Case 2, after nothing, after a safe episode and after a bump.
        assert!(b_ft.push_episode(&[batch(1, 5, false), batch(2, 5, false)], false));
        assert_eq!(tags(b_ft.iter()), vec![1, 2]);
        b_ft.push_episode(&[batch(3, 5, true)], true); // safe after bump: case 1
        assert!(b_ft.push_episode(&[batch(4, 5, false)], false));
        assert!(b_ft.push_episode(&[batch(5, 5, false)], false));
        assert_eq!(tags(b_ft.iter()), vec![1, 2, 3, 4, 5]);
    }

    #[test]
    fn eq6_safe_after_bump_is_added_safe_after_safe_is_not() {
        let mut b_ft = FineTunePool::new(100);
        b_ft.push_episode(&[batch(1, 5, false)], false);
        assert!(b_ft.push_episode(&[batch(2, 5, true)], true), "case 1");
        assert!(!b_ft.push_episode(&[batch(3, 5, true)], true), "case 4");
        assert!(!b_ft.push_episode(&[batch(4, 5, true)], true), "case 4");
        assert_eq!(tags(b_ft.iter()), vec![1, 2]);
        assert_eq!(b_ft.len(), 2);
    }

    #[test]
    fn eq6_empty_bumped_episode_still_counts_as_previous() {
        let mut b_ft = FineTunePool::new(100);
        assert!(b_ft.push_episode(&[], false));
        assert!(b_ft.is_empty());
        assert!(b_ft.push_episode(&[batch(7, 1, true)], true));
        assert_eq!(tags(b_ft.iter()), vec![7]);
    }

    #[test]
    fn eq6_evicts_oldest_batch_while_over_tau() {
        let mut b_ft = FineTunePool::new(3);
        b_ft.push_episode(&[batch(1, 1, false), batch(2, 1, false)], false);
        // |B_ft| would be 4 > tau = 3: exactly one batch (the oldest) goes.
        b_ft.push_episode(&[batch(3, 1, false), batch(4, 1, false)], false);
        assert_eq!(tags(b_ft.iter()), vec![2, 3, 4]);
        // An episode larger than tau keeps only its own newest tau batches.
        let big: Vec<_> = (10..15).map(|t| batch(t, 1, false)).collect();
        b_ft.push_episode(&big, false);
        assert_eq!(tags(b_ft.iter()), vec![12, 13, 14]);
        // Case 4 never evicts.
        b_ft.push_episode(&[batch(20, 1, true)], true);
        b_ft.push_episode(&[batch(21, 1, true)], true);
        assert_eq!(tags(b_ft.iter()), vec![13, 14, 20]);
    }

    #[test]
    fn sample_is_distinct_seeded_and_bounded() {
        let mut b_r = ReplayPool::new(50);
        for t in 0..50 {
            b_r.push(batch(t, 1, true));
        }
        let s1 = tags(
            b_r.sample(10, &mut ChaCha8Rng::seed_from_u64(7))
                .into_iter(),
        );
        let s2 = tags(
            b_r.sample(10, &mut ChaCha8Rng::seed_from_u64(7))
                .into_iter(),
        );
        assert_eq!(s1, s2, "same seed, same sample");
        assert_eq!(s1.len(), 10);
        let distinct: HashSet<_> = s1.iter().collect();
        assert_eq!(distinct.len(), 10);
        let s3 = tags(
            b_r.sample(10, &mut ChaCha8Rng::seed_from_u64(8))
                .into_iter(),
        );
        assert_ne!(s1, s3);
        // Asking for more than the pool holds gives every batch once.
        let mut all = tags(
            b_r.sample(500, &mut ChaCha8Rng::seed_from_u64(1))
                .into_iter(),
        );
        all.sort();
        assert_eq!(all, (0..50).collect::<Vec<u8>>());
        assert!(FineTunePool::new(5)
            .sample(3, &mut ChaCha8Rng::seed_from_u64(1))
            .is_empty());
    }

    #[test]
    fn sample_is_uniform() {
        let mut b_ft = FineTunePool::new(10);
        let eps: Vec<_> = (0..10).map(|t| batch(t, 1, false)).collect();
        b_ft.push_episode(&eps, false);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut counts = [0usize; 10];
        for _ in 0..10_000 {
            for t in tags(b_ft.sample(2, &mut rng).into_iter()) {
                counts[t as usize] += 1;
            }
        }
        // Each batch is in a sample of 2 of 10 with probability 0.2: 2000 of 10000
        // (sd 40); 200 is five sd.
        for c in counts {
            assert!((1800..=2200).contains(&c), "{counts:?}");
        }
    }

    /// Heap bytes of one image, written out: two Arc counters, the Box<[u8]> header,
    /// the pixels.
    const IMAGE_BYTES: usize = 8 + 8 + 16 + INPUT_DIM;

    #[test]
    fn memory_bytes_counts_shared_images_once() {
        let mut pools = Pools::new(10);
        let bumped = [batch(0, 5, false), batch(5, 5, false)];
        pools.push_episode(&bumped, false);
        let ring = |p: &VecDeque<PoolBatch>| p.capacity() * std::mem::size_of::<PoolBatch>();
        let lists: usize = bumped
            .iter()
            .map(|b| b.images.capacity() * std::mem::size_of::<Arc<Observation>>())
            .sum();
        assert_eq!(std::mem::size_of::<Arc<Observation>>(), 8);
        let one_pool = 10 * IMAGE_BYTES + lists;
        assert_eq!(
            pools.b_r.memory_bytes(),
            ring(&pools.b_r.store.batches) + one_pool
        );
        assert_eq!(
            pools.b_ft.memory_bytes(),
            ring(&pools.b_ft.store.batches) + one_pool
        );
        // Together: the 10 images once, the (cloned) image lists twice.
        assert_eq!(
            pools.memory_bytes(),
            ring(&pools.b_r.store.batches)
                + ring(&pools.b_ft.store.batches)
                + 10 * IMAGE_BYTES
                + 2 * lists
        );
        // The same image twice in one pool counts once.
        let shared = img(99);
        let mut b_r = ReplayPool::new(4);
        b_r.push(PoolBatch::new(Action::Left, true, vec![shared.clone()]));
        b_r.push(PoolBatch::new(Action::Left, true, vec![shared]));
        let lists = 2 * 8;
        assert_eq!(
            b_r.memory_bytes(),
            ring(&b_r.store.batches) + IMAGE_BYTES + lists
        );
    }

    #[test]
    fn pools_stay_bounded_far_past_tau() {
        let tau = 40;
        let mut pools = Pools::new(tau);
        let mut peak = 0;
        for ep in 0..2_000 {
            // Alternate bumps and successes so that B_ft keeps growing too.
            let safe = ep % 2 == 0;
            let eps: Vec<_> = (0..3).map(|k| batch(ep * 3 + k, 5, safe)).collect();
            pools.push_episode(&eps, safe);
            assert!(pools.b_r.len() <= tau && pools.b_ft.len() <= tau);
            peak = peak.max(pools.memory_bytes());
        }
        assert_eq!(pools.b_r.len(), tau);
        assert_eq!(pools.b_ft.len(), tau);
        // 6000 batches went in; at most 2 tau batches of 5 images (plus their lists and
        // the rings) are held.
        let per_batch = 5 * IMAGE_BYTES + 5 * 8 + std::mem::size_of::<PoolBatch>();
        // Ring capacity may be up to twice its length (growth by doubling).
        let bound = 2 * tau * per_batch + 2 * 2 * tau * std::mem::size_of::<PoolBatch>();
        assert!(peak <= bound, "peak {peak} > bound {bound}");
        assert!(pools.memory_bytes() >= tau * 5 * IMAGE_BYTES);
    }

    /// At the paper's tau = 10000, both pools stay well under 1 GB. Measured on 3000 real
    /// batches, extrapolated to full pools that share nothing (the worst case).
    #[test]
    fn paper_tau_fits_under_one_gigabyte() {
        let n = 3_000;
        let mut pools = Pools::new(PAPER_TAU);
        for ep in 0..n {
            let safe = ep % 3 != 0;
            pools.push_episode(&[batch(ep * 5, 5, safe)], safe);
        }
        assert_eq!(pools.b_r.len(), n);
        let per_batch_r = pools.b_r.memory_bytes() as f64 / n as f64;
        // A batch of 5 images costs its 5 x 7424 pixels plus under 1 % overhead (Arc
        // headers, the image list, the ring slot).
        assert!(per_batch_r >= (5 * INPUT_DIM) as f64);
        assert!(per_batch_r < 1.01 * (5 * INPUT_DIM) as f64, "{per_batch_r}");
        // Sharing: the pair costs much less than the two pools separately.
        let separate = pools.b_r.memory_bytes() + pools.b_ft.memory_bytes();
        let together = pools.memory_bytes();
        // Every B_ft image is also in B_r here, so together saves exactly their bytes.
        assert_eq!(pools.b_ft.len(), 2 * n / 3);
        assert_eq!(together, separate - pools.b_ft.len() * 5 * IMAGE_BYTES);
        // Worst case at tau = 10000: both full, no image shared.
        let worst = 2.0 * PAPER_TAU as f64 * per_batch_r;
        assert!(worst < 0.76e9, "worst case {worst} bytes");
    }

    fn sample_pools() -> Pools {
        let mut pools = Pools::new(6);
        pools.push_episode(&[batch(0, 5, false), batch(5, 3, false)], false);
        pools.push_episode(&[batch(8, 5, true)], true);
        pools.push_episode(&[batch(13, 2, true), batch(15, 0, true)], true);
        pools
    }

    #[test]
    fn bytes_round_trip_keeps_batches_sharing_and_outcome() {
        let pools = sample_pools();
        let bytes = pools.to_bytes();
        // One table of 15 distinct images, even though B_ft holds 13 of them too.
        assert!(bytes.len() < 16 * INPUT_DIM, "{}", bytes.len());
        let back = Pools::from_bytes(&bytes).unwrap();
        assert_eq!(back, pools);
        assert_eq!(back.b_ft.previous_outcome(), Some(true));
        // Sharing survives: the 15 distinct images are held once (B_ft's 13 are B_r's).
        assert_eq!(back.b_ft.len(), 3);
        assert!((15 * IMAGE_BYTES..16 * IMAGE_BYTES).contains(&back.memory_bytes()));
        assert!(Arc::ptr_eq(
            &back.b_r.iter().next().unwrap().images[0],
            &back.b_ft.iter().next().unwrap().images[0]
        ));
        let b_r = ReplayPool::from_bytes(&pools.b_r.to_bytes()).unwrap();
        assert_eq!(b_r, pools.b_r);
        let b_ft = FineTunePool::from_bytes(&pools.b_ft.to_bytes()).unwrap();
        assert_eq!(b_ft, pools.b_ft);
    }

    #[test]
    fn serde_uses_the_byte_form() {
        let pools = sample_pools();
        let json = serde_json::to_string(&pools.b_ft).unwrap();
        let back: FineTunePool = serde_json::from_str(&json).unwrap();
        assert_eq!(back, pools.b_ft);
        assert!(serde_json::from_str::<FineTunePool>("[1,2,3]").is_err());
    }

    #[test]
    fn every_truncation_and_corruption_is_an_error() {
        let bytes = sample_pools().to_bytes();
        for cut in 0..bytes.len() {
            assert!(Pools::from_bytes(&bytes[..cut]).is_err(), "cut at {cut}");
        }
        let mut longer = bytes.clone();
        longer.push(0);
        assert_eq!(
            Pools::from_bytes(&longer),
            Err(PoolDecodeError::TrailingBytes(1))
        );
        assert_eq!(
            ReplayPool::from_bytes(&bytes),
            Err(PoolDecodeError::WrongKind {
                expected: KIND_REPLAY,
                found: KIND_BOTH
            })
        );
        assert_eq!(
            Pools::from_bytes(b"{\"json\": true}"),
            Err(PoolDecodeError::BadMagic)
        );
        let mut v3 = bytes.clone();
        v3[7] = 3;
        assert_eq!(
            Pools::from_bytes(&v3),
            Err(PoolDecodeError::UnsupportedVersion(3))
        );
        // A huge image count must not allocate: it is a truncation.
        let mut huge = bytes[..9].to_vec();
        huge.extend_from_slice(&u32::MAX.to_le_bytes());
        assert!(matches!(
            Pools::from_bytes(&huge),
            Err(PoolDecodeError::Truncated { .. })
        ));
        // Flip every byte after the image table, one at a time: never a panic.
        let table_end = 13 + 15 * INPUT_DIM;
        for i in table_end..bytes.len() {
            let mut bad = bytes.clone();
            bad[i] ^= 0xff;
            let _ = Pools::from_bytes(&bad);
        }
    }

    proptest::proptest! {
        /// Against a plain reference model of eq. 6 and of B_r, for random episode
        /// sequences and capacities; the byte form round-trips every state.
        #[test]
        fn pools_match_reference_model(
            episodes in proptest::collection::vec((0usize..4, proptest::bool::ANY), 0..40),
            tau in 0usize..10,
        ) {
            let mut pools = Pools::new(tau);
            let (mut ref_r, mut ref_ft): (Vec<u8>, Vec<u8>) = (Vec::new(), Vec::new());
            let mut prev: Option<bool> = None;
            let mut next = 0;
            for (k, safe) in episodes {
                let eps: Vec<_> = (next..next + k).map(|t| batch(t, 1, safe)).collect();
                let new_tags: Vec<u8> = (next..next + k).map(|t| t as u8).collect();
                next += k;
                let added = pools.push_episode(&eps, safe);
                ref_r.extend(&new_tags);
                let keep = ref_r.len().saturating_sub(tau);
                ref_r.drain(..keep);
                let add = !safe || prev == Some(false);
                proptest::prop_assert_eq!(added, add);
                if add {
                    ref_ft.extend(&new_tags);
                    let keep = ref_ft.len().saturating_sub(tau);
                    ref_ft.drain(..keep);
                }
                prev = Some(safe);
                proptest::prop_assert_eq!(&tags(pools.b_r.iter()), &ref_r);
                proptest::prop_assert_eq!(&tags(pools.b_ft.iter()), &ref_ft);
            }
            let back = Pools::from_bytes(&pools.to_bytes()).unwrap();
            proptest::prop_assert_eq!(back, pools);
        }
    }

    #[test]
    fn decode_rejects_bad_fields() {
        let mut b_r = ReplayPool::new(2);
        b_r.push(batch(0, 1, true));
        let good = b_r.to_bytes();
        let sec = 13 + INPUT_DIM; // start of the section: tau u64
        let mut over = good.clone();
        over[sec..sec + 8].copy_from_slice(&0u64.to_le_bytes());
        assert_eq!(
            ReplayPool::from_bytes(&over),
            Err(PoolDecodeError::OverCapacity { len: 1, tau: 0 })
        );
        let batch0 = sec + 8 + 4;
        // Labels byte: 3 in a move's 2 bits, or bits above the three moves, are no labels.
        for bad in [3u8, 0x40] {
            let mut flag = good.clone();
            flag[batch0] = bad;
            assert_eq!(
                ReplayPool::from_bytes(&flag),
                Err(PoolDecodeError::BadFlag(bad))
            );
        }
        // Version 1 (action u8, safe u8 per batch) is still read, as one label.
        let mut v1 = good[..batch0].to_vec();
        v1[7] = 1;
        v1.extend_from_slice(&[2, 0]);
        v1.extend_from_slice(&good[batch0 + 1..]);
        let old = ReplayPool::from_bytes(&v1).unwrap();
        let labels = old.iter().next().unwrap().labels;
        assert_eq!(labels, Labels::one(Action::Right, false));
        v1[batch0] = 3;
        assert_eq!(
            ReplayPool::from_bytes(&v1),
            Err(PoolDecodeError::BadAction(3))
        );
        let mut index = good.clone();
        index[batch0 + 5..batch0 + 9].copy_from_slice(&1u32.to_le_bytes());
        assert_eq!(
            ReplayPool::from_bytes(&index),
            Err(PoolDecodeError::BadImageIndex {
                index: 1,
                n_images: 1
            })
        );
    }
}
