//! The controller by hand: EMA, reward, GP posterior, phases, the Q update, exploration,
//! config validation and serde.

use super::*;
use crate::checked::Validate;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-9
}

fn state(l_gen: f64, l_disc: f64, nu: f64) -> State {
    State {
        l_gen_ema: l_gen,
        l_disc_ema: l_disc,
        nu,
    }
}

#[test]
fn ema_by_hand() {
    // m = 3: alpha = 2/4 = 0.5. 1 -> 1 (first value); 3 -> 2; 5 -> 3.5.
    let mut e = Ema::new(3).unwrap();
    assert_eq!(e.alpha(), 0.5);
    assert_eq!(e.value(), None);
    assert_eq!(e.update(1.0), Some(1.0));
    assert_eq!(e.update(3.0), Some(2.0));
    assert_eq!(e.update(5.0), Some(3.5));
    assert_eq!(e.update(f64::NAN), Some(3.5), "non-finite is ignored");
    // m = 15 (paper): alpha = 0.125. 0 then 8 -> 1.
    let mut e = Ema::new(15).unwrap();
    assert!(close(e.alpha(), 0.125));
    e.update(0.0);
    assert!(close(e.update(8.0).unwrap(), 1.0));
    // m = 1: no smoothing.
    let mut e = Ema::new(1).unwrap();
    e.update(4.0);
    assert_eq!(e.update(-2.0), Some(-2.0));
    assert!(Ema::new(0).is_err());
}

#[test]
fn reward_by_hand() {
    let cfg = ControllerConfig::default();
    // g = (1 - (0.3 - 0.5)) (1 - 0.3) = 1.2 * 0.7 = 0.84.
    assert!(close(reward(0.3, 0.5, 1.2, &cfg), 0.84));
    // Error rose: g = (1 - 0.2) (1 - 0.6) = 0.32.
    assert!(close(reward(0.6, 0.4, 5.0, &cfg), 0.32));
    // nu_1 = 0.8 < V1: 0.84 - 0.5 |1.5 - 0.8| = 0.49.
    assert!(close(reward(0.3, 0.5, 0.8, &cfg), 0.49));
    // nu_1 = 12 > V2: 0.84 - 0.5 * 10.5 = -4.41.
    assert!(close(reward(0.3, 0.5, 12.0, &cfg), -4.41));
    // The band is closed: nu_1 = V1 and nu_1 = V2 are not penalised.
    assert!(close(reward(0.3, 0.5, 1.0, &cfg), 0.84));
    assert!(close(reward(0.3, 0.5, 10.0, &cfg), 0.84));
    // The scale is a setting: 1.0 doubles the penalty.
    let full = ControllerConfig {
        penalty_scale: 1.0,
        ..ControllerConfig::default()
    };
    assert!(close(reward(0.3, 0.5, 0.8, &full), 0.14));
}

#[test]
fn loss_tracker_builds_state_and_reward() {
    let cfg = ControllerConfig {
        m: 3,
        ..ControllerConfig::default()
    };
    let mut t = LossTracker::new(cfg.m).unwrap();
    assert_eq!(t.state(1.0), None);
    assert_eq!(t.reward(1.0, &cfg), None);
    t.observe(0.7, 0.5);
    // First step: L_c^{n-1} = L_c^n, g = 1 - 0.5.
    assert!(close(t.reward(1.0, &cfg).unwrap(), 0.5));
    t.observe(0.5, 0.3);
    assert_eq!(t.state(1.25), Some(state(0.6, 0.4, 1.25)));
    assert!(close(t.reward(1.2, &cfg).unwrap(), 0.84));
    t.observe(f64::NAN, f64::INFINITY);
    assert_eq!(t.state(1.25), Some(state(0.6, 0.4, 1.25)));
    assert!(close(t.reward(1.2, &cfg).unwrap(), 0.84));
}

fn unit_gp(noise: f64) -> GpRegressor {
    GpRegressor::new(GpConfig {
        length_scales: [1.0, 1.0, 2.0],
        signal_variance: 1.0,
        noise_variance: noise,
        max_support: 200,
    })
    .unwrap()
}

#[test]
fn gp_empty_and_one_point_by_hand() {
    let mut gp = unit_gp(0.5);
    assert_eq!(gp.predict(&[0.3, 0.1, 2.0]), 0.0);
    // One point: mu = y, so the posterior mean is y everywhere.
    gp.add([0.0, 0.0, 0.0], 2.0);
    assert!(close(gp.predict(&[0.0, 0.0, 0.0]), 2.0));
    assert!(close(gp.predict(&[5.0, -3.0, 9.0]), 2.0));
    assert!(!gp.add([f64::NAN, 0.0, 0.0], 1.0));
    assert_eq!(gp.len(), 1);
}

#[test]
fn gp_two_points_by_hand() {
    // x1 = 0, x2 one length scale away on the third axis (l3 = 2): k12 = e^{-1/2}.
    // y = (1, 3): mu = 2, y - mu = (-1, 1), K + 0.5 I = [[1.5, e], [e, 1.5]], so the
    // weights are (-1, 1) / (1.5 - e).
    let mut gp = unit_gp(0.5);
    gp.add([0.0, 0.0, 0.0], 1.0);
    gp.add([0.0, 0.0, 2.0], 3.0);
    let e = (-0.5f64).exp();
    assert!(close(gp.kernel(&[0.0; 3], &[0.0, 0.0, 2.0]), e));
    let w = 1.0 / (1.5 - e);
    // At x1: 2 + (-1 + e) w = 2 - 0.393469 / 0.893469 = 1.559616.
    let at_x1 = gp.predict(&[0.0; 3]);
    assert!(close(at_x1, 2.0 + (e - 1.0) * w));
    assert!((at_x1 - 1.559616).abs() < 1e-6);
    assert!(close(gp.predict(&[0.0, 0.0, 2.0]), 4.0 - at_x1));
    // Midway the two kernel values are equal and cancel: mu.
    assert!(close(gp.predict(&[0.0, 0.0, 1.0]), 2.0));
    // Far away: mu.
    assert!(close(gp.predict(&[100.0, 0.0, 0.0]), 2.0));
    // One length scale off x1 on the first axis: k = (e^{-1/2}, e^{-1/2 - 1/2}).
    let p = gp.predict(&[1.0, 0.0, 0.0]);
    assert!(close(p, 2.0 + (-e + (-1.0f64).exp()) * w));
}

#[test]
fn gp_keeps_most_recent_support_points() {
    let mut gp = GpRegressor::new(GpConfig {
        max_support: 3,
        ..unit_gp(0.1).cfg
    })
    .unwrap();
    for i in 0..10 {
        gp.add([i as f64 * 100.0, 0.0, 0.0], i as f64);
    }
    assert_eq!(gp.len(), 3);
    // Points 7, 8, 9 are far apart: mu = 8, each point's own value is shrunk towards
    // mu by 1 / (1 + noise): at x = 900, 8 + 1 / 1.1.
    assert!(close(gp.predict(&[900.0, 0.0, 0.0]), 8.0 + 1.0 / 1.1));
    // Point 0 has been evicted: at x = 0 the prediction is mu.
    assert!(close(gp.predict(&[0.0, 0.0, 0.0]), 8.0));
}

#[test]
fn gp_bounded_cost_with_duplicate_points() {
    // 500 identical inputs: the kernel matrix is singular without the noise term.
    let mut gp = GpRegressor::new(GpConfig::default()).unwrap();
    for i in 0..500 {
        gp.add([0.5, 0.5, 1.0], (i % 2) as f64);
    }
    assert_eq!(gp.len(), 200);
    assert!((gp.predict(&[0.5, 0.5, 1.0]) - 0.5).abs() < 1e-6);
}

fn cfg_with(f: impl FnOnce(&mut ControllerConfig)) -> ValidControllerConfig {
    let mut c = ControllerConfig::default();
    f(&mut c);
    c.validate().unwrap()
}

#[test]
fn phases_switch_exactly_at_eta1_and_eta2() {
    // Paper settings; epsilon 0 so the greedy phase is deterministic.
    let mut c = QController::new(cfg_with(|c| c.epsilon = 0.0));
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let s = state(0.6, 0.5, 1.0);
    let mut got = Vec::new();
    for n in 1..=33u64 {
        assert_eq!(c.next_phase(), c.phase_of(n));
        let a = c.decide(&s, &mut rng);
        assert_eq!(c.steps(), n);
        // Reward Merge only, so that greedy differs from the round robin at n = 31.
        let learned = c.learn(
            if a == Some(AdaptAction::Merge) {
                1.0
            } else {
                0.0
            },
            &s,
        );
        assert_eq!(learned.is_some(), a.is_some());
        got.push(a);
    }
    use AdaptAction::*;
    assert!(got[..5].iter().all(|a| a.is_none()), "n <= eta1 = 5");
    assert_eq!(got[5..8], [Some(Pool), Some(Increment), Some(Merge)]);
    assert_eq!(
        got[27..30],
        [Some(Increment), Some(Merge), Some(Pool)],
        "n = 28..30"
    );
    let seeded: Vec<_> = got[5..30].iter().map(|a| a.unwrap()).collect();
    assert_eq!(seeded.len(), 25);
    assert_eq!(seeded.iter().filter(|&&a| a == Pool).count(), 9);
    // n = 31 would be Increment in the round robin; greedy picks Merge.
    assert_eq!(got[30..33], [Some(Merge), Some(Merge), Some(Merge)]);
    assert_eq!(c.phase_of(5), Phase::Warmup);
    assert_eq!(c.phase_of(6), Phase::Seeding);
    assert_eq!(c.phase_of(30), Phase::Seeding);
    assert_eq!(c.phase_of(31), Phase::Greedy);
    assert_eq!(c.support_sizes(), [9, 8, 11]);
}

#[test]
fn q_update_matches_hand_computation() {
    // eta1 = eta2 = 0: greedy from step 1; epsilon 0; alpha 0.5, gamma 0.9.
    let cfg = cfg_with(|c| {
        c.eta1 = 0;
        c.eta2 = 0;
        c.epsilon = 0.0;
    });
    let noise = cfg.gp.noise_variance;
    let mut c = QController::new(cfg);
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    // States far apart (in length scales): the GP treats them as independent.
    let (s0, s1, s2) = (
        state(0.0, 0.0, 1.0),
        state(5.0, 0.0, 1.0),
        state(10.0, 0.0, 1.0),
    );
    assert_eq!(c.q_values(&s0), [0.0; 3]);
    // Step 1: all Q = 0, tie -> Pool. Q(s0, Pool) = 0.5 * 0 + 0.5 (1 + 0.9 * 0) = 0.5.
    assert_eq!(c.decide(&s0, &mut rng), Some(AdaptAction::Pool));
    assert!(close(c.learn(1.0, &s1).unwrap(), 0.5));
    // One point: the Pool GP is 0.5 everywhere.
    assert!(close(c.q_values(&s1)[0], 0.5));
    assert_eq!(c.q_values(&s1)[1..], [0.0, 0.0]);
    // Step 2: greedy Pool. Q(s1, Pool) = 0.5, max Q(s2) = 0.5:
    // 0.5 * 0.5 + 0.5 (0.2 + 0.9 * 0.5) = 0.25 + 0.325 = 0.575.
    assert_eq!(c.decide(&s1, &mut rng), Some(AdaptAction::Pool));
    assert!(close(c.learn(0.2, &s2).unwrap(), 0.575));
    // Two independent points (0.5, 0.575): mu = 0.5375, each shrunk towards mu by
    // signal / (signal + noise) = 1 / 1.05.
    let mu = 0.5375;
    assert!(close(c.q_values(&s0)[0], mu - 0.0375 / (1.0 + noise)));
    assert!(close(c.q_values(&s1)[0], mu + 0.0375 / (1.0 + noise)));
    // learn without a pending decision does nothing.
    assert_eq!(c.learn(1.0, &s0), None);
    // A non-finite reward is dropped.
    c.decide(&s0, &mut rng);
    assert_eq!(c.learn(f64::NAN, &s1), None);
    assert_eq!(c.support_sizes(), [2, 0, 0]);
}

#[test]
fn epsilon_greedy_explores_at_two_thirds_epsilon() {
    let cfg = cfg_with(|c| {
        c.eta1 = 0;
        c.eta2 = 0;
        c.epsilon = 0.1;
    });
    let mut c = QController::new(cfg);
    let s = state(0.5, 0.5, 1.0);
    // Make Increment clearly greedy.
    c.q[1].add(s.to_array(), 3.0);
    assert_eq!(c.greedy(&s), AdaptAction::Increment);
    let mut rng = ChaCha8Rng::seed_from_u64(42);
    let mut counts = [0usize; 3];
    let n = 10_000;
    for _ in 0..n {
        counts[c.decide(&s, &mut rng).unwrap().index()] += 1;
    }
    // A random pick is uniform over all 3, so it is non-greedy with probability
    // epsilon * 2/3 = 0.0667 (binomial sd 0.0025 over 10000).
    let non_greedy = (counts[0] + counts[2]) as f64 / n as f64;
    assert!((non_greedy - 0.1 * 2.0 / 3.0).abs() < 0.01, "{counts:?}");
    for k in [0, 2] {
        let f = counts[k] as f64 / n as f64;
        assert!((f - 0.1 / 3.0).abs() < 0.01, "{counts:?}");
    }
    // epsilon = 0 never explores, epsilon = 1 is uniform.
    let mut g = QController::new(cfg_with(|c| {
        c.eta1 = 0;
        c.eta2 = 0;
        c.epsilon = 0.0;
    }));
    g.q[2].add(s.to_array(), 1.0);
    assert!((0..1000).all(|_| g.decide(&s, &mut rng) == Some(AdaptAction::Merge)));
    let mut u = QController::new(cfg_with(|c| {
        c.eta1 = 0;
        c.eta2 = 0;
        c.epsilon = 1.0;
    }));
    u.q[2].add(s.to_array(), 1.0);
    let merges = (0..3000)
        .filter(|_| u.decide(&s, &mut rng) == Some(AdaptAction::Merge))
        .count();
    assert!((900..=1100).contains(&merges), "{merges}");
}

#[test]
fn decisions_are_reproducible_from_the_seed() {
    let run = |seed| {
        let mut c = QController::new(cfg_with(|c| c.epsilon = 0.5));
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..80)
            .map(|i| {
                let s = state(0.5, 0.5 - i as f64 * 0.005, 1.0 + i as f64 * 0.01);
                let a = c.decide(&s, &mut rng);
                c.learn(0.1 * (i % 3) as f64, &s);
                a
            })
            .collect::<Vec<_>>()
    };
    assert_eq!(run(1), run(1));
    assert_ne!(run(1), run(2));
}

#[test]
fn config_validation_rejects_each_bad_field() {
    assert!(ControllerConfig::default().validate().is_ok());
    let bad = |f: fn(&mut ControllerConfig), field: &str| {
        let mut c = ControllerConfig::default();
        f(&mut c);
        let err = c.validate().unwrap_err();
        assert_eq!(err.field, field, "{err}");
        assert!(err.to_string().contains(field));
    };
    bad(|c| c.eta1 = 31, "eta1");
    bad(|c| c.epsilon = -0.1, "epsilon");
    bad(|c| c.epsilon = 1.5, "epsilon");
    bad(|c| c.epsilon = f64::NAN, "epsilon");
    bad(|c| c.alpha = 0.0, "alpha");
    bad(|c| c.alpha = 1.01, "alpha");
    bad(|c| c.gamma = 1.0, "gamma");
    bad(|c| c.gamma = -0.5, "gamma");
    bad(|c| c.m = 0, "m");
    bad(|c| c.u = f64::INFINITY, "u");
    bad(|c| c.v1 = 11.0, "v1");
    bad(|c| c.v2 = f64::NAN, "v1");
    bad(|c| c.penalty_scale = -1.0, "penalty_scale");
    bad(|c| c.size_cost = -0.5, "size_cost");
    bad(|c| c.size_cost = f64::NAN, "size_cost");
    bad(|c| c.gp.length_scales[2] = 0.0, "gp.length_scales");
    bad(|c| c.gp.signal_variance = 0.0, "gp.signal_variance");
    bad(|c| c.gp.noise_variance = 0.0, "gp.noise_variance");
    bad(|c| c.gp.max_support = 0, "gp.max_support");
    // Boundaries that are allowed.
    let ok = |f: fn(&mut ControllerConfig)| {
        let mut c = ControllerConfig::default();
        f(&mut c);
        c.validate().unwrap();
    };
    ok(|c| c.eta1 = c.eta2);
    ok(|c| c.epsilon = 1.0);
    ok(|c| c.alpha = 1.0);
    ok(|c| c.gamma = 0.0);
    ok(|c| c.v2 = f64::INFINITY);
    let e = ControllerConfig {
        gamma: 1.0,
        ..Default::default()
    }
    .validate()
    .unwrap_err();
    assert_eq!(
        e.to_string(),
        "invalid controller config: gamma = 1, expected a value in [0, 1)"
    );
}

fn probe_state() -> State {
    state(0.5, 0.5, 1.0)
}

#[test]
fn serde_round_trip_and_validation_on_load() {
    let mut c = QController::new(ValidControllerConfig::default());
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for i in 0..40 {
        let s = state(0.5, 0.4 + 0.01 * i as f64, 1.0);
        c.decide(&s, &mut rng);
        c.learn(0.3, &s);
    }
    // Step 41 is decided but not yet learned when the checkpoint is taken.
    c.decide(&probe_state(), &mut rng);
    let json = serde_json::to_string(&c).unwrap();
    let back: QController = serde_json::from_str(&json).unwrap();
    // serde_json may round a float by one ulp, so compare Q up to rounding.
    assert_eq!(back.steps(), 41);
    assert_eq!(back.support_sizes(), c.support_sizes());
    assert_eq!(back.config(), c.config());
    for probe in [state(0.5, 0.6, 1.0), state(0.5, 0.45, 1.0)] {
        let (a, b) = (back.q_values(&probe), c.q_values(&probe));
        assert!((0..3).all(|k| (a[k] - b[k]).abs() < 1e-9), "{a:?} {b:?}");
    }
    // The pending decision survives too: learning after the reload works.
    assert!(back.clone().learn(0.1, &probe_state()).is_some());
    // A config that fails validation is refused on load.
    let cfg_json = r#"{"eta1": 40, "eta2": 30}"#;
    let err = serde_json::from_str::<ValidControllerConfig>(cfg_json).unwrap_err();
    assert!(err.to_string().contains("eta1"), "{err}");
    let partial: ValidControllerConfig = serde_json::from_str(r#"{"epsilon": 0.2}"#).unwrap();
    assert_eq!(partial.epsilon, 0.2);
    assert_eq!(partial.eta2, 30);
    assert!(serde_json::from_str::<ControllerConfig>(r#"{"epsilom": 0.2}"#).is_err());
}
