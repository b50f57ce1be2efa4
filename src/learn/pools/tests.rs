//! Eq. 6 case by case, eviction, sampling, memory accounting, and the byte form's round
//! trip and rejection of every truncation and corruption.

use super::codec::{KIND_BOTH, KIND_REPLAY};
use super::*;
use crate::action::Action;
use crate::learn::Labels;
use crate::preprocess::{Observation, INPUT_DIM};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::collections::{HashSet, VecDeque};
use std::sync::Arc;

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

/// `sample_images` draws single images with their own batch's labels, from every batch
/// (not whole batches), deterministically for a seeded generator; an empty pool gives none.
#[test]
fn sample_images_draws_single_images_with_their_labels() {
    let mut b_r = ReplayPool::new(100);
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    assert!(b_r.sample_images(8, &mut rng).is_empty());
    // Batches of 5 images, ids 5t..5t+5; batch t is labelled by t's action and t % 2.
    for t in 0..10 {
        b_r.push(batch(5 * t, 5, t % 2 == 0));
    }
    let draw = |seed| {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        b_r.sample_images(400, &mut rng)
            .into_iter()
            .map(|(i, l)| (i.pixels()[0] as usize, l))
            .collect::<Vec<_>>()
    };
    let picks = draw(9);
    assert_eq!(picks.len(), 400);
    assert_eq!(picks, draw(9));
    assert_ne!(picks, draw(10));
    for (id, l) in &picks {
        let t = id / 5;
        assert_eq!(
            *l,
            Labels::one(Action::ALL[(5 * t) % 3], t % 2 == 0),
            "image {id}"
        );
    }
    // Every one of the 50 images is drawn (400 draws: missing one has odds 50 e^-8).
    let seen: HashSet<usize> = picks.iter().map(|(id, _)| *id).collect();
    assert_eq!(seen.len(), 50);
}
