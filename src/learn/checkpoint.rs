//! Saving and loading a whole [`Model`], so a robot restarted mid-run goes on learning:
//! weights and sizes, B_r and B_ft, the controllers (their Q approximators and pending
//! decisions), the loss tracker, the running mean image, the counters and the random
//! generator's position, so learning resumes exactly where it stopped.
//!
//! # Format (version 1, little-endian)
//! ```text
//! magic "RADAECKP" | version u32 | payload length u64 | CRC-32 of payload u32 | payload
//! payload = meta (u64 length + JSON) | mean sums (7424 f64) | network | pools (u64 length + bytes)
//! network = d u64 | J u64 | per layer: H u64, In u64, W (H x In f32, column-major), b, b'
//!           | heads: H_J u64, v (K x H_J f32), c (K f32)
//! ```
//! Weights are raw `f32` bits, so a round trip is bit-identical. The small, structured
//! parts (configuration, controllers, tracker) are JSON, parsed with full float
//! round-trip precision. The pools use their own compact format (8-bit images stored
//! once, see [`Pools::to_bytes`]).
//!
//! # Atomic writes
//! [`save`] writes a temporary file in the destination's directory, fsyncs it, renames it
//! over the destination and fsyncs the directory: a crash at any point leaves either the
//! old checkpoint or the new one, never a torn file. [`load`] rejects a foreign, truncated
//! or corrupted file with a [`CheckpointError`], never a panic.

use super::config::LearnerConfig;
use super::controller::{LossTracker, QController};
use super::model::Model;
use super::network::{DaeLayer, Heads, Network};
use super::pools::Pools;
use super::Adaptation;
use crate::action::NUM_ACTIONS;
use crate::checked::Validate;
use crate::preprocess::{MeanImage, INPUT_DIM};
use nalgebra::{DMatrix, DVector};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::fs::{self, File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// First bytes of every checkpoint.
pub const MAGIC: &[u8; 8] = b"RADAECKP";
/// The format version written by this build.
pub const VERSION: u32 = 1;
const HEADER: usize = 8 + 4 + 8 + 4;
/// Sanity bound on any length field, so a corrupted length cannot ask for terabytes.
const MAX_LEN: u64 = 1 << 36;

/// Why a checkpoint could not be written or read.
#[derive(Debug, Error)]
pub enum CheckpointError {
    /// The file system failed.
    #[error("checkpoint I/O on {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The file does not start with the checkpoint magic.
    #[error("not a radae_nav checkpoint (bad magic)")]
    NotACheckpoint,
    /// Written by an incompatible version.
    #[error("checkpoint version {0} is not supported (this build reads version {VERSION})")]
    UnsupportedVersion(u32),
    /// The file is shorter than its header says.
    #[error("checkpoint truncated: {got} bytes, expected {expected}")]
    Truncated {
        /// Bytes present.
        got: u64,
        /// Bytes the header announces.
        expected: u64,
    },
    /// The payload does not match its checksum.
    #[error("checkpoint corrupted: checksum mismatch")]
    Checksum,
    /// The payload is inconsistent (a bad length, shape or field).
    #[error("checkpoint corrupted: {0}")]
    Corrupt(String),
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> CheckpointError + '_ {
    move |source| CheckpointError::Io {
        path: path.to_path_buf(),
        source,
    }
}

fn corrupt(msg: impl Into<String>) -> CheckpointError {
    CheckpointError::Corrupt(msg.into())
}

/// The structured part of a checkpoint.
#[derive(Serialize, Deserialize)]
struct Meta {
    params: LearnerConfig,
    initial_sizes: Vec<usize>,
    mean_count: u64,
    episodes: u64,
    pending_layer: Option<usize>,
    last: Option<Adaptation>,
    controllers: Vec<QController>,
    tracker: LossTracker,
    rng_seed: [u8; 32],
    rng_stream: u64,
    /// The generator's word position (a u128), as a decimal string.
    rng_word_pos: String,
}

/// Serialises `model` into the checkpoint format (header included).
pub fn to_bytes(model: &Model) -> Vec<u8> {
    let meta = Meta {
        params: model.cfg.clone().into_params(),
        initial_sizes: model.initial_sizes.clone(),
        mean_count: model.mean.count(),
        episodes: model.episodes,
        pending_layer: model.pending_layer,
        last: model.last,
        controllers: model.controllers.clone(),
        tracker: model.tracker.clone(),
        rng_seed: model.rng.get_seed(),
        rng_stream: model.rng.get_stream(),
        rng_word_pos: model.rng.get_word_pos().to_string(),
    };
    let mut p = Vec::new();
    let json = serde_json::to_vec(&meta).expect("plain data serialises");
    put_bytes(&mut p, &json);
    for &s in model.mean.parts().0 {
        p.extend_from_slice(&s.to_le_bytes());
    }
    let net = &model.net;
    put_u64(&mut p, net.input_dim() as u64);
    put_u64(&mut p, net.layers().len() as u64);
    for l in net.layers() {
        put_u64(&mut p, l.size() as u64);
        put_u64(&mut p, l.inputs() as u64);
        put_f32s(&mut p, l.w.as_slice());
        put_f32s(&mut p, l.b.as_slice());
        put_f32s(&mut p, l.b_prime.as_slice());
    }
    put_u64(&mut p, net.heads().v.ncols() as u64);
    put_f32s(&mut p, net.heads().v.as_slice());
    put_f32s(&mut p, net.heads().c.as_slice());
    match &model.pools {
        Some(pools) => {
            p.push(1);
            put_bytes(&mut p, &pools.to_bytes());
        }
        None => p.push(0),
    }
    let mut out = Vec::with_capacity(HEADER + p.len());
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&VERSION.to_le_bytes());
    out.extend_from_slice(&(p.len() as u64).to_le_bytes());
    out.extend_from_slice(&crc32fast::hash(&p).to_le_bytes());
    out.extend_from_slice(&p);
    out
}

fn put_u64(p: &mut Vec<u8>, v: u64) {
    p.extend_from_slice(&v.to_le_bytes());
}

fn put_bytes(p: &mut Vec<u8>, b: &[u8]) {
    put_u64(p, b.len() as u64);
    p.extend_from_slice(b);
}

fn put_f32s(p: &mut Vec<u8>, xs: &[f32]) {
    p.reserve(xs.len() * 4);
    for x in xs {
        p.extend_from_slice(&x.to_le_bytes());
    }
}

/// A bounds-checked reader over the payload.
struct Reader<'a> {
    b: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8], CheckpointError> {
        let end = self
            .at
            .checked_add(n)
            .filter(|&e| e <= self.b.len())
            .ok_or_else(|| corrupt(format!("{what} runs past the end of the payload")))?;
        let s = &self.b[self.at..end];
        self.at = end;
        Ok(s)
    }

    fn u64(&mut self, what: &str) -> Result<u64, CheckpointError> {
        let s = self.take(8, what)?;
        Ok(u64::from_le_bytes(s.try_into().expect("8 bytes")))
    }

    fn len(&mut self, what: &str) -> Result<usize, CheckpointError> {
        let v = self.u64(what)?;
        if v > MAX_LEN {
            return Err(corrupt(format!("{what} = {v} is implausible")));
        }
        Ok(v as usize)
    }

    fn bytes(&mut self, what: &str) -> Result<&'a [u8], CheckpointError> {
        let n = self.len(what)?;
        self.take(n, what)
    }

    fn f32s(&mut self, n: usize, what: &str) -> Result<Vec<f32>, CheckpointError> {
        let bytes = n
            .checked_mul(4)
            .ok_or_else(|| corrupt(format!("{what} too large")))?;
        let s = self.take(bytes, what)?;
        Ok(s.chunks_exact(4)
            .map(|c| f32::from_le_bytes(c.try_into().expect("4 bytes")))
            .collect())
    }
}

/// Parses a checkpoint produced by [`to_bytes`].
pub fn from_bytes(bytes: &[u8]) -> Result<Model, CheckpointError> {
    if bytes.len() < 8 || &bytes[..8] != MAGIC {
        return Err(CheckpointError::NotACheckpoint);
    }
    if bytes.len() < HEADER {
        return Err(CheckpointError::Truncated {
            got: bytes.len() as u64,
            expected: HEADER as u64,
        });
    }
    let version = u32::from_le_bytes(bytes[8..12].try_into().expect("4 bytes"));
    if version != VERSION {
        return Err(CheckpointError::UnsupportedVersion(version));
    }
    let len = u64::from_le_bytes(bytes[12..20].try_into().expect("8 bytes"));
    let crc = u32::from_le_bytes(bytes[20..24].try_into().expect("4 bytes"));
    let expected = (HEADER as u64).saturating_add(len);
    if (bytes.len() as u64) < expected {
        return Err(CheckpointError::Truncated {
            got: bytes.len() as u64,
            expected,
        });
    }
    if (bytes.len() as u64) > expected {
        return Err(corrupt("trailing bytes after the payload"));
    }
    let payload = &bytes[HEADER..];
    if crc32fast::hash(payload) != crc {
        return Err(CheckpointError::Checksum);
    }
    let mut r = Reader { b: payload, at: 0 };
    let meta: Meta =
        serde_json::from_slice(r.bytes("meta")?).map_err(|e| corrupt(format!("meta: {e}")))?;
    let cfg = meta
        .params
        .validate()
        .map_err(|e| corrupt(format!("configuration: {e}")))?;
    let sums: Vec<f64> = r
        .take(INPUT_DIM * 8, "mean image")?
        .chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
        .collect();
    let mean = MeanImage::from_parts(sums, meta.mean_count).expect("INPUT_DIM sums");
    let d = r.len("input dimension")?;
    let j = r.len("layer count")?;
    if d != INPUT_DIM || j != cfg.hidden.len() {
        return Err(corrupt(format!(
            "network {d} inputs, {j} layers does not match the configuration"
        )));
    }
    let mut layers = Vec::with_capacity(j);
    for l in 0..j {
        let h = r.len("layer size")?;
        let inp = r.len("layer inputs")?;
        let n = h
            .checked_mul(inp)
            .filter(|&n| n as u64 <= MAX_LEN)
            .ok_or_else(|| corrupt(format!("layer {l} shape {h} x {inp}")))?;
        let w = DMatrix::from_vec(h, inp, r.f32s(n, "weights")?);
        let b = DVector::from_vec(r.f32s(h, "bias")?);
        let bp = DVector::from_vec(r.f32s(inp, "decoder bias")?);
        layers.push(DaeLayer { w, b, b_prime: bp });
    }
    let hj = r.len("head inputs")?;
    let v = DMatrix::from_vec(NUM_ACTIONS, hj, r.f32s(NUM_ACTIONS * hj, "heads")?);
    let c = DVector::from_vec(r.f32s(NUM_ACTIONS, "head biases")?);
    let net = Network::from_parts(d, layers, Heads { v, c })
        .ok_or_else(|| corrupt("layer shapes do not chain"))?;
    let pools = match r.take(1, "pool flag")?[0] {
        0 => None,
        1 => {
            Some(Pools::from_bytes(r.bytes("pools")?).map_err(|e| corrupt(format!("pools: {e}")))?)
        }
        f => return Err(corrupt(format!("pool flag {f}"))),
    };
    if r.at != payload.len() {
        return Err(corrupt("unread bytes at the end of the payload"));
    }
    if meta.initial_sizes.len() != j
        || meta.controllers.len()
            != if cfg.kind == super::config::ModelKind::Radae {
                j
            } else {
                0
            }
        || meta.pending_layer.is_some_and(|l| l >= j)
        || meta.initial_sizes.contains(&0)
    {
        return Err(corrupt("controllers or sizes do not match the network"));
    }
    let word_pos: u128 = meta
        .rng_word_pos
        .parse()
        .map_err(|_| corrupt("random generator position"))?;
    let mut rng = ChaCha8Rng::from_seed(meta.rng_seed);
    rng.set_stream(meta.rng_stream);
    rng.set_word_pos(word_pos);
    let mut model = Model::new(cfg);
    model.net = net;
    model.initial_sizes = meta.initial_sizes;
    model.mean = mean;
    model.refresh_mean();
    model.pools = pools;
    model.controllers = meta.controllers;
    model.tracker = meta.tracker;
    model.pending_layer = meta.pending_layer;
    model.episodes = meta.episodes;
    model.rng = rng;
    model.last = meta.last;
    Ok(model)
}

/// Atomically writes `model` to `path` (module docs).
///
/// ```
/// use radae_nav::learn::{checkpoint, model::Model};
/// let dir = tempfile::tempdir().unwrap();
/// let path = dir.path().join("lr.ckpt");
/// let m = Model::lr(1);
/// checkpoint::save(&m, &path).unwrap();
/// assert_eq!(checkpoint::load(&path).unwrap(), m);
/// ```
pub fn save(model: &Model, path: &Path) -> Result<(), CheckpointError> {
    save_bytes(&to_bytes(model), path, None)
}

/// Reads a checkpoint written by [`save`].
pub fn load(path: &Path) -> Result<Model, CheckpointError> {
    from_bytes(&fs::read(path).map_err(io(path))?)
}

/// The temporary file [`save`] writes before renaming it over `path`.
fn temp_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    path.with_file_name(format!(".{name}.tmp-{}", std::process::id()))
}

/// Writes `bytes` atomically. `fail_after` simulates a crash: only that many bytes reach
/// the temporary file, and the call fails before the rename (tests).
pub(crate) fn save_bytes(
    bytes: &[u8],
    path: &Path,
    fail_after: Option<usize>,
) -> Result<(), CheckpointError> {
    let tmp = temp_path(path);
    {
        let mut f = OpenOptions::new()
            .write(true)
            .create(true)
            .truncate(true)
            .open(&tmp)
            .map_err(io(&tmp))?;
        if let Some(n) = fail_after {
            f.write_all(&bytes[..n.min(bytes.len())])
                .map_err(io(&tmp))?;
            return Err(CheckpointError::Io {
                path: tmp,
                source: std::io::Error::other("simulated crash during save"),
            });
        }
        f.write_all(bytes).map_err(io(&tmp))?;
        f.sync_all().map_err(io(&tmp))?;
    }
    fs::rename(&tmp, path).map_err(io(path))?;
    // Make the rename itself durable.
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    if let Ok(d) = File::open(&dir) {
        d.sync_all().map_err(io(&dir))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::action::Action;
    use crate::learn::Learner;
    use crate::preprocess::Observation;
    use rand::Rng;

    fn images(n: usize, rng: &mut ChaCha8Rng) -> Vec<Observation> {
        (0..n)
            .map(|_| {
                let base = rng.random_range(0..200u8);
                Observation::from_pixels(
                    (0..INPUT_DIM)
                        .map(|i| base.wrapping_add((i % 50) as u8))
                        .collect(),
                )
                .unwrap()
            })
            .collect()
    }

    fn trained(model: &mut Model, episodes: usize, rng: &mut ChaCha8Rng) {
        for e in 0..episodes {
            let imgs = images(10, rng);
            model.train(Action::ALL[e % 3], &imgs, e % 4 != 0);
        }
    }

    /// Save, load: identical state, bit-identical predictions, and identical training
    /// afterwards (same adaptations, same weights), for every model kind.
    #[test]
    fn round_trip_is_bit_identical_and_resumes() {
        let dir = tempfile::tempdir().unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        // 8 episodes: past eta1 = 5, so RA-DAE's controllers hold pending decisions.
        for (i, mut m) in [
            Model::radae(3, 1).unwrap(),
            Model::sdae(1, 2).unwrap(),
            Model::lr(3),
        ]
        .into_iter()
        .enumerate()
        {
            trained(&mut m, 8, &mut rng);
            let path = dir.path().join(format!("m{i}.ckpt"));
            save(&m, &path).unwrap();
            let mut back = load(&path).unwrap();
            assert!(
                back == m,
                "{}: state differs after the round trip",
                m.name()
            );
            let probe = images(4, &mut rng);
            let (p, q) = (m.predict(&probe), back.predict(&probe));
            assert_eq!(p.map(f32::to_bits), q.map(f32::to_bits));
            let mut rng_a = ChaCha8Rng::seed_from_u64(9);
            let mut rng_b = rng_a.clone();
            for e in 0..4 {
                let imgs = images(10, &mut rng_a);
                let _ = images(10, &mut rng_b);
                let ra = m.train(Action::ALL[e % 3], &imgs, e % 2 == 0);
                let rb = back.train(Action::ALL[e % 3], &imgs, e % 2 == 0);
                assert_eq!(ra, rb);
            }
            assert!(
                back == m,
                "{}: training diverged after the round trip",
                m.name()
            );
        }
    }

    #[test]
    fn foreign_truncated_and_corrupted_files_are_errors() {
        let m = Model::lr(1);
        let bytes = to_bytes(&m);
        assert!(matches!(
            from_bytes(b"hello world, not a checkpoint"),
            Err(CheckpointError::NotACheckpoint)
        ));
        assert!(matches!(
            from_bytes(&[]),
            Err(CheckpointError::NotACheckpoint)
        ));
        for cut in [9, HEADER, HEADER + 10, bytes.len() - 1] {
            assert!(
                matches!(
                    from_bytes(&bytes[..cut]),
                    Err(CheckpointError::Truncated { .. })
                ),
                "cut at {cut}"
            );
        }
        let mut flipped = bytes.clone();
        let mid = bytes.len() / 2;
        flipped[mid] ^= 0x40;
        assert!(matches!(
            from_bytes(&flipped),
            Err(CheckpointError::Checksum)
        ));
        let mut v2 = bytes.clone();
        v2[8] = 2;
        assert!(matches!(
            from_bytes(&v2),
            Err(CheckpointError::UnsupportedVersion(2))
        ));
        // A payload with a valid checksum but nonsense inside is still only an error.
        let mut bad = bytes[..HEADER].to_vec();
        let junk = vec![0xffu8; 64];
        bad[12..20].copy_from_slice(&(junk.len() as u64).to_le_bytes());
        bad[20..24].copy_from_slice(&crc32fast::hash(&junk).to_le_bytes());
        bad.extend_from_slice(&junk);
        assert!(matches!(from_bytes(&bad), Err(CheckpointError::Corrupt(_))));
        let err = load(Path::new("/nonexistent/dir/x.ckpt")).unwrap_err();
        assert!(err.to_string().contains("/nonexistent/dir/x.ckpt"), "{err}");
    }

    /// A save killed mid-write leaves the previous checkpoint loadable, and the next
    /// save succeeds over the stale temporary file.
    #[test]
    fn crash_during_save_keeps_the_old_checkpoint() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("radae.ckpt");
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let mut m = Model::radae(1, 5).unwrap();
        trained(&mut m, 3, &mut rng);
        save(&m, &path).unwrap();
        let old = m.clone();
        trained(&mut m, 2, &mut rng);
        let bytes = to_bytes(&m);
        assert!(save_bytes(&bytes, &path, Some(bytes.len() / 2)).is_err());
        assert!(
            temp_path(&path).exists(),
            "the torn temporary file is left behind"
        );
        assert!(load(&path).unwrap() == old);
        save(&m, &path).unwrap();
        assert!(load(&path).unwrap() == m);
        assert!(!temp_path(&path).exists());
    }
}
