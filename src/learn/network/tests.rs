//! Gradient checks against finite differences, and the layer-wise step's and masking
//! noise's invariants.

#![allow(clippy::needless_range_loop)]

use super::dae::mask_inplace;
use super::*;
use crate::action::NUM_ACTIONS;
use crate::learn::math::ce_logit;
use nalgebra::{DMatrix, DVector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn rand_batch(d: usize, b: usize, rng: &mut ChaCha8Rng) -> (DMatrix<f32>, DMatrix<f32>) {
    let unit = DMatrix::from_fn(d, b, |_, _| rng.random_range(0.0..1.0f32));
    let centred = unit.map(|u| u - 0.45);
    (centred, unit)
}

/// Randomises every parameter (heads included) so no gradient is trivially zero.
fn randomise(net: &mut Network, rng: &mut ChaCha8Rng) {
    for l in net.layers_mut() {
        l.b = DVector::from_fn(l.b.len(), |_, _| rng.random_range(-0.5..0.5));
        l.b_prime = DVector::from_fn(l.b_prime.len(), |_, _| rng.random_range(-0.5..0.5));
    }
    let h = net.heads_mut();
    h.v = DMatrix::from_fn(h.v.nrows(), h.v.ncols(), |_, _| rng.random_range(-1.0..1.0));
    h.c = DVector::from_fn(h.c.len(), |_, _| rng.random_range(-0.5..0.5));
}

/// Central differences in f64 of the f32 loss; compares with the analytic gradient.
fn check_param(
    net: &mut Network,
    get: &mut dyn FnMut(&mut Network) -> &mut f32,
    analytic: f32,
    loss: &mut dyn FnMut(&mut Network) -> f64,
    what: &str,
) {
    let eps = 1e-2f32;
    let x0 = *get(net);
    *get(net) = x0 + eps;
    let lp = loss(net);
    *get(net) = x0 - eps;
    let lm = loss(net);
    *get(net) = x0;
    let num = (lp - lm) / (2.0 * eps as f64);
    let err = (num - analytic as f64).abs();
    let scale = num.abs().max(analytic.abs() as f64).max(1e-2);
    assert!(
        err / scale < 2e-2,
        "{what}: numeric {num} vs analytic {analytic}"
    );
}

fn one_head(a: usize, y: f32) -> HeadTargets {
    let mut t = [None; NUM_ACTIONS];
    t[a] = Some(y);
    t
}

/// Dense labels (all three heads, section "dense self-supervision" of the README): the
/// objective is the sum of the heads' L_disc plus lambda L_gen; every head's and the
/// shared layers' gradients match finite differences, and a head left unlabelled gets
/// no update.
#[test]
fn gradient_check_three_labelled_heads() {
    let mut rng = ChaCha8Rng::seed_from_u64(27);
    let mut net = Network::new(12, &[6, 4], &mut rng);
    randomise(&mut net, &mut rng);
    let (c, u) = rand_batch(12, 3, &mut rng);
    let lambda = 0.2f32;
    let t: HeadTargets = [Some(1.0), Some(0.0), Some(1.0)];
    net.load_raw(&c, &u);
    let s = net.forward_loss(&t, true, lambda);
    // The summed L_disc equals the sum of the three single-head losses.
    let mut single = 0.0;
    for a in 0..3 {
        let mut n = net.clone();
        n.load_raw(&c, &u);
        single += n
            .forward_loss(&one_head(a, t[a].unwrap()), true, lambda)
            .l_disc;
    }
    assert!((s.l_disc - single).abs() < 1e-5, "{} vs {single}", s.l_disc);
    net.backward(&t, lambda, true);
    let mut loss = |n: &mut Network| {
        n.load_raw(&c, &u);
        let s = n.forward_loss(&t, true, lambda);
        s.l_disc as f64 + lambda as f64 * s.l_gen as f64
    };
    // Every head's gradients before any check: a check's forward pass overwrites them.
    let all: Vec<DenseGrads> = (0..3).map(|a| net.dense_grads(true, a)).collect();
    for (a, (grads, dv, dc)) in all.into_iter().enumerate() {
        check_param(
            &mut net,
            &mut |n| &mut n.heads_mut().v[(a, 1)],
            dv[1],
            &mut loss,
            "v",
        );
        check_param(
            &mut net,
            &mut |n| &mut n.heads_mut().c[a],
            dc,
            &mut loss,
            "c",
        );
        check_param(
            &mut net,
            &mut |n| &mut n.layers_mut()[0].w[(2, 5)],
            grads[0].0[(2, 5)],
            &mut loss,
            "W0",
        );
    }
    // Head 1 unlabelled: a step leaves its weights alone, the others move.
    let before = net.heads().clone();
    let t2: HeadTargets = [Some(1.0), None, Some(0.0)];
    net.load_raw(&c, &u);
    net.forward_loss(&t2, true, lambda);
    net.backward(&t2, lambda, true);
    net.apply(&t2, 0.5, true);
    assert_eq!(net.heads().v.row(1), before.v.row(1));
    assert_eq!(net.heads().c[1], before.c[1]);
    assert_ne!(net.heads().v.row(0), before.v.row(0));
    assert_ne!(net.heads().c[2], before.c[2]);
}

/// Combined objective through 3 layers: every layer's W, b, b', and the head.
#[test]
fn gradient_check_combined_three_layers() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut net = Network::new(12, &[6, 5, 4], &mut rng);
    randomise(&mut net, &mut rng);
    let (c, u) = rand_batch(12, 3, &mut rng);
    let (action, lambda) = (1usize, 0.3f32);
    let t = one_head(action, 1.0);
    net.load_raw(&c, &u);
    net.forward_loss(&t, true, lambda);
    net.backward(&t, lambda, true);
    let (grads, dv, dc) = net.dense_grads(true, action);
    let mut loss = |n: &mut Network| {
        n.load_raw(&c, &u);
        let s = n.forward_loss(&t, true, lambda);
        s.l_disc as f64 + lambda as f64 * s.l_gen as f64
    };
    for l in 0..3 {
        let (dw, db, dbp) = &grads[l];
        for &(r, cc) in &[(0usize, 0usize), (1, 2), (3, 1)] {
            check_param(
                &mut net,
                &mut |n| &mut n.layers_mut()[l].w[(r, cc)],
                dw[(r, cc)],
                &mut loss,
                &format!("W{l}[{r},{cc}]"),
            );
        }
        check_param(
            &mut net,
            &mut |n| &mut n.layers_mut()[l].b[2],
            db[2],
            &mut loss,
            &format!("b{l}"),
        );
        check_param(
            &mut net,
            &mut |n| &mut n.layers_mut()[l].b_prime[1],
            dbp[1],
            &mut loss,
            &format!("b'{l}"),
        );
    }
    for k in 0..4 {
        check_param(
            &mut net,
            &mut |n| &mut n.heads_mut().v[(action, k)],
            dv[k],
            &mut loss,
            "v",
        );
    }
    check_param(
        &mut net,
        &mut |n| &mut n.heads_mut().c[action],
        dc,
        &mut loss,
        "c",
    );
}

/// The bottom decoder is swept in blocks of 512 inputs: check weights in three blocks.
#[test]
fn gradient_check_combined_across_decoder_blocks() {
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    let d = 1100;
    let mut net = Network::new(d, &[4, 3], &mut rng);
    randomise(&mut net, &mut rng);
    let (c, u) = rand_batch(d, 2, &mut rng);
    let (action, lambda) = (0usize, 0.05f32);
    let t = one_head(action, 0.0);
    net.load_raw(&c, &u);
    net.forward_loss(&t, true, lambda);
    net.backward(&t, lambda, true);
    let (grads, _, _) = net.dense_grads(true, action);
    let mut loss = |n: &mut Network| {
        n.load_raw(&c, &u);
        let s = n.forward_loss(&t, true, lambda);
        s.l_disc as f64 + lambda as f64 * s.l_gen as f64
    };
    for &(r, cc) in &[(0usize, 5usize), (2, 600), (3, 1090)] {
        let g = grads[0].0[(r, cc)];
        check_param(
            &mut net,
            &mut |n| &mut n.layers_mut()[0].w[(r, cc)],
            g,
            &mut loss,
            &format!("W0[{r},{cc}]"),
        );
    }
    check_param(
        &mut net,
        &mut |n| &mut n.layers_mut()[0].b[1],
        grads[0].1[1],
        &mut loss,
        "b0",
    );
    check_param(
        &mut net,
        &mut |n| &mut n.layers_mut()[1].w[(1, 2)],
        grads[1].0[(1, 2)],
        &mut loss,
        "W1",
    );
}

/// A head alone (L_disc on one layer, no generative term) and the LR baseline.
#[test]
fn gradient_check_head_and_lr() {
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    for hidden in [vec![5usize], vec![]] {
        let mut net = Network::new(10, &hidden, &mut rng);
        randomise(&mut net, &mut rng);
        let (c, u) = rand_batch(10, 4, &mut rng);
        let t = one_head(2, 0.0);
        net.load_raw(&c, &u);
        net.forward_loss(&t, false, 0.0);
        net.backward(&t, 0.0, false);
        let (grads, dv, dc) = net.dense_grads(false, 2);
        let mut loss = |n: &mut Network| {
            n.load_raw(&c, &u);
            n.forward_loss(&t, false, 0.0).l_disc as f64
        };
        for k in 0..dv.len().min(5) {
            check_param(
                &mut net,
                &mut |n| &mut n.heads_mut().v[(2, k)],
                dv[k],
                &mut loss,
                "v",
            );
        }
        check_param(
            &mut net,
            &mut |n| &mut n.heads_mut().c[2],
            dc,
            &mut loss,
            "c",
        );
        if !hidden.is_empty() {
            let dw = &grads[0].0;
            check_param(
                &mut net,
                &mut |n| &mut n.layers_mut()[0].w[(3, 7)],
                dw[(3, 7)],
                &mut loss,
                "W",
            );
        }
    }
}

/// The autoencoder layer's own objective (layer-wise pretraining): its SGD step moves
/// the parameters by -lr times the finite-difference gradient.
#[test]
fn gradient_check_autoencoder_layer() {
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let mut net = Network::new(9, &[5, 4], &mut rng);
    randomise(&mut net, &mut rng);
    let (c, u) = rand_batch(9, 3, &mut rng);
    for l in 0..2 {
        let loss = |n: &Network| -> f64 {
            let (inp, tgt) = n.layer_input(l, &c, &u);
            let layer = &n.layers()[l];
            let mut h = &layer.w * &inp;
            for mut col in h.column_iter_mut() {
                col += &layer.b;
            }
            Network::sigmoid_matrix(&mut h);
            let mut r = layer.w.transpose() * &h;
            for mut col in r.column_iter_mut() {
                col += &layer.b_prime;
            }
            let mut s = 0.0f64;
            for (z, t) in r.iter().zip(tgt.iter()) {
                s += ce_logit(*z, *t).0 as f64;
            }
            s / inp.ncols() as f64
        };
        let before = net.clone();
        let lr = 1e-3;
        let mut zero_rng = ChaCha8Rng::seed_from_u64(0);
        let step = DaeStep {
            lr,
            corruption: 0.0,
            first_row: None,
        };
        net.layer_dae_step(l, &c, &u, step, &mut zero_rng);
        let after = net.clone();
        net = before.clone();
        let eps = 1e-2f32;
        let num_grad = |f: &mut dyn FnMut(&mut Network) -> &mut f32| {
            let mut n = before.clone();
            let x0 = *f(&mut n);
            *f(&mut n) = x0 + eps;
            let lp = loss(&n);
            *f(&mut n) = x0 - eps;
            let lm = loss(&n);
            (lp - lm) / (2.0 * eps as f64)
        };
        for &(r, cc) in &[(0usize, 0usize), (2, 3), (3, 1)] {
            let num = num_grad(&mut |n| &mut n.layers_mut()[l].w[(r, cc)]);
            let step =
                (before.layers()[l].w[(r, cc)] - after.layers()[l].w[(r, cc)]) as f64 / lr as f64;
            assert!(
                (num - step).abs() / num.abs().max(1e-2) < 3e-2,
                "layer {l} W[{r},{cc}]: {num} vs {step}"
            );
        }
        let num = num_grad(&mut |n| &mut n.layers_mut()[l].b[1]);
        let step = (before.layers()[l].b[1] - after.layers()[l].b[1]) as f64 / lr as f64;
        assert!(
            (num - step).abs() / num.abs().max(1e-2) < 3e-2,
            "layer {l} b: {num} vs {step}"
        );
        let num = num_grad(&mut |n| &mut n.layers_mut()[l].b_prime[2]);
        let step =
            (before.layers()[l].b_prime[2] - after.layers()[l].b_prime[2]) as f64 / lr as f64;
        assert!(
            (num - step).abs() / num.abs().max(1e-2) < 3e-2,
            "layer {l} b': {num} vs {step}"
        );
    }
}

/// With `first_row`, only the given neurons change.
#[test]
fn layer_step_restricted_to_new_rows() {
    let mut rng = ChaCha8Rng::seed_from_u64(10);
    let mut net = Network::new(9, &[6, 4], &mut rng);
    let (c, u) = rand_batch(9, 5, &mut rng);
    let before = net.clone();
    let step = DaeStep {
        lr: 0.5,
        corruption: 0.15,
        first_row: Some(4),
    };
    net.layer_dae_step(0, &c, &u, step, &mut rng);
    let (w0, w1) = (&before.layers()[0].w, &net.layers()[0].w);
    assert_eq!(w0.rows(0, 4), w1.rows(0, 4));
    assert_ne!(w0.rows(4, 2), w1.rows(4, 2));
    assert_eq!(before.layers()[0].b_prime, net.layers()[0].b_prime);
    assert_eq!(before.layers()[1], net.layers()[1]);
    assert_eq!(before.heads(), net.heads());
}

#[test]
fn masking_rate_is_the_corruption_level() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut xs = vec![1.0f32; 100_000];
    mask_inplace(&mut xs, 0.15, &mut rng);
    let zeros = xs.iter().filter(|&&x| x == 0.0).count() as f64 / 1e5;
    assert!((zeros - 0.15).abs() < 0.005, "{zeros}");
}

/// Per-image targets (a replay minibatch): the objective is each labelled (image, head)
/// pair's cross-entropy over the batch size, checked against finite differences through
/// two layers; a head no image labels is left alone; and targets that are the same for
/// every image give the uniform step bit for bit.
#[test]
fn gradient_check_per_image_targets() {
    let mut rng = ChaCha8Rng::seed_from_u64(41);
    let mut net = Network::new(12, &[6, 4], &mut rng);
    randomise(&mut net, &mut rng);
    let (c, u) = rand_batch(12, 3, &mut rng);
    let lambda = 0.2f32;
    let each: Vec<HeadTargets> = vec![
        [Some(1.0), None, None],
        [Some(0.0), Some(1.0), None],
        [None, Some(0.0), None],
    ];
    // The loss by hand: per-head probabilities from a uniform forward pass.
    net.load_raw(&c, &u);
    net.forward_loss(&[Some(0.5); NUM_ACTIONS], true, lambda);
    let p: Vec<f32> = net.ws.head.clone();
    let mut expect = 0.0f64;
    for (i, t) in each.iter().enumerate() {
        for (a, y) in t.iter().enumerate() {
            if let Some(y) = y {
                let p = p[a * 3 + i] as f64;
                expect -= (*y as f64 * p.ln() + (1.0 - *y as f64) * (1.0 - p).ln()) / 3.0;
            }
        }
    }
    net.load_raw(&c, &u);
    let s = net.forward_loss(each.as_slice(), true, lambda);
    assert!(
        (s.l_disc as f64 - expect).abs() < 1e-5,
        "{} vs {expect}",
        s.l_disc
    );
    net.backward(each.as_slice(), lambda, true);
    let mut loss = |n: &mut Network| {
        n.load_raw(&c, &u);
        let s = n.forward_loss(each.as_slice(), true, lambda);
        s.l_disc as f64 + lambda as f64 * s.l_gen as f64
    };
    let all: Vec<DenseGrads> = (0..2).map(|a| net.dense_grads(true, a)).collect();
    for (a, (grads, dv, dc)) in all.into_iter().enumerate() {
        check_param(
            &mut net,
            &mut |n| &mut n.heads_mut().v[(a, 2)],
            dv[2],
            &mut loss,
            "v",
        );
        check_param(
            &mut net,
            &mut |n| &mut n.heads_mut().c[a],
            dc,
            &mut loss,
            "c",
        );
        for l in 0..2 {
            check_param(
                &mut net,
                &mut |n| &mut n.layers_mut()[l].w[(1, 3)],
                grads[l].0[(1, 3)],
                &mut loss,
                "W",
            );
        }
    }
    // Head 2 is labelled by no image: a step leaves it alone.
    let before = net.heads().clone();
    net.load_raw(&c, &u);
    net.forward_loss(each.as_slice(), true, lambda);
    net.backward(each.as_slice(), lambda, true);
    net.apply(each.as_slice(), 0.5, true);
    assert_eq!(net.heads().v.row(2), before.v.row(2));
    assert_eq!(net.heads().c[2], before.c[2]);
    assert_ne!(net.heads().v.row(1), before.v.row(1));
    // Same targets for every image: the uniform step, bit for bit.
    let t: HeadTargets = [Some(1.0), None, Some(0.0)];
    let (mut x, mut y) = (net.clone(), net.clone());
    for (n, targets) in [
        (&mut x, BatchTargets::Same(&t)),
        (&mut y, BatchTargets::Each(&[t; 3])),
    ] {
        n.load_raw(&c, &u);
        n.forward_loss(targets, true, lambda);
        n.backward(targets, lambda, true);
        n.apply(targets, 0.5, true);
    }
    assert!(x == y);
}

/// `combined_steps` (one load, the fused update-then-encoder of W_1) gives the same
/// network, bit for bit, as the same number of separate `combined_step`s, for bottom
/// layers on and off the kernels' 16-row tiles, one and three layers, with and without
/// the reconstruction term.
#[test]
fn combined_steps_equal_repeated_steps() {
    use crate::preprocess::{Observation, INPUT_DIM};
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let imgs: Vec<Observation> = (0..5)
        .map(|_| {
            let px = (0..INPUT_DIM)
                .map(|_| rng.random_range(0..=255u8))
                .collect();
            Observation::from_pixels(px).expect("INPUT_DIM pixels")
        })
        .collect();
    let mean: Vec<f32> = (0..INPUT_DIM)
        .map(|i| 0.3 + (i % 7) as f32 * 0.05)
        .collect();
    let bits = |n: &Network| -> Vec<u32> {
        n.layers()
            .iter()
            .flat_map(|l| l.w.iter().chain(l.b.iter()).chain(l.b_prime.iter()))
            .chain(n.heads().v.iter())
            .chain(n.heads().c.iter())
            .map(|v| v.to_bits())
            .collect()
    };
    for sizes in [&[79usize, 48, 32][..], &[64], &[20, 9]] {
        for lambda in [0.5f32, 0.0] {
            let mut a = Network::new(INPUT_DIM, sizes, &mut rng);
            randomise(&mut a, &mut rng);
            let mut b = a.clone();
            let t = one_head(1, 1.0);
            let la = a.combined_steps(&mean, imgs.iter(), &t, 0.05, lambda, 5);
            let lb = b.combined_step(&mean, imgs.iter(), &t, 0.05, lambda);
            for _ in 1..5 {
                b.combined_step(&mean, imgs.iter(), &t, 0.05, lambda);
            }
            assert_eq!(la.l_gen.to_bits(), lb.l_gen.to_bits());
            assert_eq!(la.l_disc.to_bits(), lb.l_disc.to_bits());
            assert!(bits(&a) == bits(&b), "{sizes:?} lambda {lambda}");
        }
    }
}
