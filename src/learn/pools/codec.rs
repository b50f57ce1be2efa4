//! The pools' compact byte form (one table of distinct images, then batches as indices
//! into it), its checked decoding, and serde through it.

use super::batch::PoolBatch;
use super::pool::{FineTunePool, Pools, ReplayPool};
use super::store::BoundedBatches;
use crate::action::Action;
use crate::learn::Labels;
use crate::preprocess::{Observation, INPUT_DIM};
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use std::collections::{HashMap, VecDeque};
use std::sync::Arc;
use thiserror::Error;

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
pub(super) const KIND_REPLAY: u8 = 1;
const KIND_FINE_TUNE: u8 = 2;
pub(super) const KIND_BOTH: u8 = 3;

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

impl ReplayPool {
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

impl FineTunePool {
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

impl Pools {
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
