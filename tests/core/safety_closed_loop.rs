//! The safety layer in closed loop with the embedded simulator: a policy that
//! picks random moves, in every built-in world. Ground truth checks what the robot itself
//! never sees: no contact, clearance kept, and every reverse back at the last safe pose.

use radae_nav::experiment::driver::{SimDriver, TICK};
use radae_nav::experiment::runner::default_safety;
use radae_nav::sim::Simulator;
use radae_nav::Action;
use rand::{Rng, SeedableRng};

struct Tally {
    moves: usize,
    bumps: usize,
    reverse_failed: usize,
    worst_return: (f64, f64),
    min_clearance: f64,
    contacts: u64,
}

fn random_moves(world: &str, start: usize, seed: u64, moves: usize) -> Tally {
    let cfg = default_safety();
    let sim = Simulator::builtin(world, start, seed).unwrap();
    let mut d = SimDriver::new(sim, cfg);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut t = Tally {
        moves: 0,
        bumps: 0,
        reverse_failed: 0,
        worst_return: (0.0, 0.0),
        min_clearance: f64::INFINITY,
        contacts: 0,
    };
    let mut in_a_row = 0;
    for _ in 0..moves {
        let a = Action::ALL[rng.random_range(0..3)];
        let start_pose = d.sim.pose();
        let out = d.execute(a);
        assert!(!out.aborted, "{world}: move {a} did not finish");
        t.moves += 1;
        if out.bumped {
            t.bumps += 1;
            in_a_row += 1;
            if out.reverse_failed {
                t.reverse_failed += 1;
            } else {
                let p = d.sim.pose();
                let e = (p.distance(&start_pose), p.heading_error(&start_pose));
                t.worst_return.0 = t.worst_return.0.max(e.0);
                t.worst_return.1 = t.worst_return.1.max(e.1);
            }
        } else {
            in_a_row = 0;
        }
        if in_a_row >= 3 {
            d.recover(std::f64::consts::PI);
            in_a_row = 0;
        }
    }
    t.min_clearance = d.min_clearance();
    t.contacts = d.sim.contacts();
    t
}

#[test]
fn ten_thousand_random_moves_never_touch_anything() {
    let cfg = default_safety();
    // The layer stops within one scan of seeing the margin crossed: at most one scan's
    // travel at top speed below the configured margin.
    let floor = cfg.margin - cfg.max_linear_speed * TICK;
    let runs = [
        ("indoor", 0, 1),
        ("indoor", 1, 2),
        ("office", 0, 3),
        ("office", 1, 4),
        ("outdoor", 0, 5),
        ("outdoor", 1, 6),
    ];
    let per_run = 10_000usize.div_ceil(runs.len());
    let tallies: Vec<_> = std::thread::scope(|s| {
        let hs: Vec<_> = runs
            .iter()
            .map(|&(w, st, seed)| s.spawn(move || (w, random_moves(w, st, seed, per_run))))
            .collect();
        hs.into_iter().map(|h| h.join().unwrap()).collect()
    });
    let mut total = 0;
    for (w, t) in &tallies {
        eprintln!(
            "{w}: {} moves, {} bumps, {} reverses out of tolerance, worst return {:.3} m {:.2} deg, min clearance {:.3} m, contacts {}",
            t.moves, t.bumps, t.reverse_failed, t.worst_return.0, t.worst_return.1.to_degrees(), t.min_clearance, t.contacts
        );
        total += t.moves;
        assert_eq!(t.contacts, 0, "{w}: the robot touched an obstacle");
        assert!(
            t.min_clearance >= floor,
            "{w}: clearance {:.4} below margin - one scan's travel {floor:.4}",
            t.min_clearance
        );
        assert!(
            t.bumps > t.moves / 10,
            "{w}: the random policy should bump often"
        );
        assert!(
            t.worst_return.0 <= cfg.reverse_position_tolerance,
            "{w}: {:?}",
            t.worst_return
        );
        assert!(
            t.worst_return.1 <= cfg.reverse_heading_tolerance,
            "{w}: {:?}",
            t.worst_return
        );
        // Every reverse that missed the tolerance reported it (ReverseFailed carries why).
        assert!(
            t.reverse_failed <= t.bumps / 20,
            "{w}: {} failed reverses",
            t.reverse_failed
        );
    }
    assert!(total >= 10_000);
}
