//! Checks `Pools::memory_bytes` against the bytes really allocated, with a counting global
//! allocator (the `core` binary's) that counts only the threads that asked to be counted,
//! so the other tests of the binary, running beside these, do not count.
//!
//! The full-size worst case at the paper's tau = 10000 (both pools full, no image shared,
//! about 0.75 GB) is `#[ignore]`d: run it with
//! `cargo test --test core pools_memory -- --ignored --nocapture`.

use radae_nav::learn::pools::{PoolBatch, Pools, PAPER_TAU};
use radae_nav::preprocess::{Observation, INPUT_DIM};
use radae_nav::Action;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

/// Counts the bytes currently allocated through the global allocator by the threads that
/// asked to be counted (the test's own), so the harness's threads, which allocate at
/// their own pace (CI once saw 11 KB of theirs land inside a measurement), do not count.
struct Counting;

static LIVE: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    static COUNTED: Cell<bool> = const { Cell::new(false) };
}

fn counted() -> bool {
    COUNTED.try_with(|c| c.get()).unwrap_or(false)
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() && counted() {
            LIVE.fetch_add(layout.size(), Ordering::SeqCst);
        }
        p
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) };
        if counted() {
            LIVE.fetch_sub(layout.size(), Ordering::SeqCst);
        }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let p = unsafe { System.realloc(ptr, layout, new_size) };
        if !p.is_null() && counted() {
            LIVE.fetch_sub(layout.size(), Ordering::SeqCst);
            LIVE.fetch_add(new_size, Ordering::SeqCst);
        }
        p
    }
}

#[global_allocator]
static ALLOC: Counting = Counting;

/// Tests here measure one global counter: run them one at a time.
static SERIAL: Mutex<()> = Mutex::new(());

/// Bytes the harness may allocate on its own threads meanwhile (a thread name, a message).
const SLACK: usize = 1024;

fn live() -> usize {
    LIVE.load(Ordering::SeqCst)
}

/// Bytes allocated (net) by counted threads since `before`; frees of memory allocated
/// before counting began make the counter wrap, which the signed difference undoes.
fn since(before: usize) -> isize {
    live().wrapping_sub(before) as isize
}

/// Serialises the tests and counts the calling thread's allocations from now on.
fn lock() -> std::sync::MutexGuard<'static, ()> {
    let g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    COUNTED.with(|c| c.set(true));
    g
}

fn image(id: usize) -> Arc<Observation> {
    let mut px = vec![(id % 251) as u8; INPUT_DIM];
    px[0] = (id / 251 % 256) as u8;
    Arc::new(Observation::from_pixels(px).unwrap())
}

/// One episode of one batch of 5 fresh images; every third episode bumps.
fn episode(ep: usize) -> (Vec<PoolBatch>, bool) {
    let safe = ep % 3 != 0;
    let images = (0..5).map(|k| image(ep * 5 + k)).collect();
    (
        vec![PoolBatch::new(Action::ALL[ep % 3], safe, images)],
        safe,
    )
}

#[test]
fn memory_bytes_is_real_and_bounded() {
    let _serial = lock();
    memory_bytes_matches_the_allocator();
    pools_stay_bounded_at_tau();
}

fn memory_bytes_matches_the_allocator() {
    let before = live();
    let mut pools = Pools::new(PAPER_TAU);
    let n = 3_000;
    for ep in 0..n {
        let (batches, safe) = episode(ep);
        pools.push_episode(&batches, safe);
    }
    let allocated = since(before).max(0) as usize;
    let reported = pools.memory_bytes();
    println!(
        "{n} episodes: B_r {} batches, B_ft {} batches; allocated {allocated} B, \
         memory_bytes {reported} B ({:.1} B per B_r batch)",
        pools.b_r.len(),
        pools.b_ft.len(),
        reported as f64 / n as f64
    );
    assert_eq!(pools.b_r.len(), n);
    assert_eq!(pools.b_ft.len(), 2 * n / 3);
    // memory_bytes counts exactly what the pools own.
    assert!(
        allocated.abs_diff(reported) <= SLACK,
        "{allocated} vs {reported}"
    );
    drop(pools);
    assert!(since(before).unsigned_abs() <= SLACK, "everything freed");
}

fn pools_stay_bounded_at_tau() {
    let before = live();
    let tau = 200;
    let mut pools = Pools::new(tau);
    let mut peak = 0;
    for ep in 0..5_000 {
        let (batches, safe) = episode(ep);
        pools.push_episode(&batches, safe);
        drop(batches);
        peak = peak.max(since(before).max(0) as usize);
    }
    assert_eq!(pools.b_r.len(), tau);
    assert_eq!(pools.b_ft.len(), tau);
    // At most 2 tau batches of 5 images (B_ft reaches back further than B_r, so at most
    // all of them distinct), plus lists, ring slots and the episode in flight.
    let per_batch = 5 * (INPUT_DIM + 32) + 5 * 8 + 32;
    let bound = (2 * tau + 1) * per_batch + 4 * tau * 32;
    println!("tau {tau}: peak {peak} B, bound {bound} B");
    assert!(peak <= bound + SLACK, "peak {peak} > bound {bound}");
    let held = since(before).max(0) as usize;
    assert!(held.abs_diff(pools.memory_bytes()) <= SLACK);
}

/// The worst case at the paper's tau: both pools full of distinct images.
#[test]
#[ignore = "allocates about 0.75 GB; run with --ignored"]
fn paper_tau_worst_case_under_one_gigabyte() {
    let _serial = lock();
    let before = live();
    let mut pools = Pools::new(PAPER_TAU);
    // Bumped episodes go to both pools (shared); then 10000 safe-after-safe episodes
    // flush B_r without touching B_ft, so no image is shared.
    for ep in 0..PAPER_TAU {
        let images = (0..5).map(|k| image(ep * 5 + k)).collect();
        let b = PoolBatch::new(Action::Straight, false, images);
        pools.push_episode(&[b], false);
    }
    for ep in PAPER_TAU..2 * PAPER_TAU + 1 {
        let images = (0..5).map(|k| image(ep * 5 + k)).collect();
        let b = PoolBatch::new(Action::Straight, true, images);
        pools.push_episode(&[b], true);
    }
    let allocated = since(before).max(0) as usize;
    println!(
        "tau {PAPER_TAU}, both pools full, nothing shared: {allocated} B ({:.3} GB); \
         memory_bytes {} B",
        allocated as f64 / 1e9,
        pools.memory_bytes()
    );
    assert!(allocated.abs_diff(pools.memory_bytes()) <= SLACK);
    assert!(allocated < 800_000_000);
}
