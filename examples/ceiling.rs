//! How far are the learners from what the images allow? Samples random free poses of a
//! world, labels every move (L, S, R) at every pose by ground truth, trains a plain MLP
//! (one hidden layer of 256 sigmoid units, three sigmoid heads) and a linear model
//! (logistic regression) on the learners' own 128x58 grey input, and reports the heads'
//! ROC AUC on held-out poses. No autoencoder, no adaptation, no navigation loop: an upper
//! reference for the experiment's probe AUC (README, "Results"). A diagnostic, not a test.
//!
//! cargo run --release --example ceiling -- [world] [train_poses] [test_poses] [bag]
//!
//! Defaults: indoor, 4000, 1000. With `bag` (a run recorded by `radae-nav experiment
//! --method dense --record radae`), the models train instead on the images that run's
//! learner trained on, each labelled as the laser labelled it, and are scored on the same
//! held-out random poses: the ceiling of the closed loop's own data, whose poses are where
//! the policy drove, not spread over the world. Every pose contributes the 5 images a decision batch
//! holds ([`IMAGES_PER_POSE`]); a test pose's score is the heads' mean over its images, as
//! `Learner::predict` and the experiment's probes score a decision.
use nalgebra::{DMatrix, DVector};
use radae_nav::action::NUM_ACTIONS;
use radae_nav::checked::Validate;
use radae_nav::experiment::probe::ProbeSet;
use radae_nav::experiment::probe::{move_is_free, roc_auc, IMAGES_PER_POSE};
use radae_nav::experiment::replay::read_episodes;
use radae_nav::geometry::Pose2D;
use radae_nav::learn::config::ModelKind;
use radae_nav::learn::model::Model;
use radae_nav::learn::{Labels, Learner};
use radae_nav::method::{Method, Tuning};
use radae_nav::preprocess::{MeanImage, Observation, INPUT_DIM};
use radae_nav::safety::SafetyConfig;
use radae_nav::sim::Simulator;
use radae_nav::Action;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::time::Instant;

/// Hidden units of the MLP.
const HIDDEN: usize = 256;
/// Images per SGD minibatch.
const BATCH: usize = 32;
/// Passes over the training images (the MLP's held-out AUC is flat after 3-4 indoors).
const EPOCHS: usize = 5;
/// SGD step of the MLP (on the batch-mean cross-entropy). Large because the gradient that
/// reaches the hidden layer is small: it passes through the heads' weights (about +-0.15)
/// and the sigmoid's slope (at most 1/4). Indoors, 1000 poses: 0.05 leaves the MLP at the
/// linear model's AUC (0.73), 1.0 gives 0.83, 2.0 and 4.0 0.85; 4000 poses: 1.0-3.0 all
/// 0.89-0.91.
const MLP_RATE: f32 = 2.0;
/// SGD step of the linear model: small, because its gradient is the raw input, whose
/// squared norm is about 7424 * 0.04 = 300 (indoors, 1000 poses, 6-8 epochs: 0.0005 gives
/// AUC 0.71, 0.002 0.72, 0.005 0.73).
const LINEAR_RATE: f32 = 0.005;

/// One pose: its images and, per move, whether ground truth says the move completes.
struct Pose {
    images: Vec<Observation>,
    free: [bool; NUM_ACTIONS],
}

/// `n` random poses at least 0.15 m clear of every shape (the probes' rule), each with
/// [`IMAGES_PER_POSE`] images and its labels from the experiment's own move check.
fn sample(sim: &mut Simulator, n: usize, rng: &mut impl Rng, what: &str) -> Vec<Pose> {
    let safety = SafetyConfig::default();
    let (lo, hi) = sim.world().bounds;
    let mut v = Vec::with_capacity(n);
    while v.len() < n {
        let p = Pose2D::new(
            rng.random_range(lo.x..hi.x),
            rng.random_range(lo.y..hi.y),
            rng.random_range(-std::f64::consts::PI..std::f64::consts::PI),
        );
        if !sim.set_pose(p) || sim.clearance() <= 0.15 {
            continue;
        }
        let images = (0..IMAGES_PER_POSE)
            .map(|_| sim.render_observation())
            .collect();
        let free = Action::ALL.map(|a| move_is_free(sim.world(), p, a, &safety));
        v.push(Pose { images, free });
        if v.len() % 1000 == 0 {
            eprintln!("  {what}: {} / {n} poses", v.len());
        }
    }
    v
}

fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + (-x).exp())
}

/// Centred inputs (d x n): each pixel in [0, 1] minus the training set's mean image, as
/// the learners centre theirs.
fn centred(mean: &[f32], imgs: &[&Observation]) -> DMatrix<f32> {
    let mut x = DMatrix::zeros(INPUT_DIM, imgs.len());
    for (j, o) in imgs.iter().enumerate() {
        for (i, (&p, &m)) in o.pixels().iter().zip(mean).enumerate() {
            x[(i, j)] = p as f32 / 255.0 - m;
        }
    }
    x
}

/// A sigmoid layer y = sigma(W x + b).
struct Dense {
    w: DMatrix<f32>,
    b: DVector<f32>,
}

impl Dense {
    /// Glorot-uniform weights, zero biases.
    fn new(inputs: usize, outputs: usize, rng: &mut impl Rng) -> Dense {
        let r = (6.0 / (inputs + outputs) as f32).sqrt();
        Dense {
            w: DMatrix::from_fn(outputs, inputs, |_, _| rng.random_range(-r..r)),
            b: DVector::zeros(outputs),
        }
    }

    fn forward(&self, x: &DMatrix<f32>) -> DMatrix<f32> {
        let mut z = &self.w * x;
        for mut c in z.column_iter_mut() {
            c += &self.b;
            c.apply(|v| *v = sigmoid(*v));
        }
        z
    }

    /// SGD step given dL/dz (outputs x n, already divided by n) and the layer's input.
    fn step(&mut self, dz: &DMatrix<f32>, x: &DMatrix<f32>, rate: f32) {
        self.w.gemm(-rate, dz, &x.transpose(), 1.0);
        self.b -= dz.column_sum() * rate;
    }
}

/// The two models: the MLP (`hidden` = Some) or logistic regression (None), three heads.
struct Net {
    hidden: Option<Dense>,
    heads: Dense,
    rate: f32,
}

impl Net {
    fn mlp(rng: &mut impl Rng) -> Net {
        Net {
            hidden: Some(Dense::new(INPUT_DIM, HIDDEN, rng)),
            heads: Dense::new(HIDDEN, NUM_ACTIONS, rng),
            rate: env("CEIL_MLP_RATE").unwrap_or(MLP_RATE),
        }
    }

    fn linear() -> Net {
        Net {
            hidden: None,
            heads: Dense {
                w: DMatrix::zeros(NUM_ACTIONS, INPUT_DIM),
                b: DVector::zeros(NUM_ACTIONS),
            },
            rate: LINEAR_RATE,
        }
    }

    /// Head outputs (3 x n).
    fn predict(&self, x: &DMatrix<f32>) -> DMatrix<f32> {
        match &self.hidden {
            Some(h) => self.heads.forward(&h.forward(x)),
            None => self.heads.forward(x),
        }
    }

    /// One SGD step on the summed cross-entropy of the three heads, batch mean; every head
    /// is labelled at every image (`t`, 3 x n). Returns the loss.
    fn train(&mut self, x: &DMatrix<f32>, t: &DMatrix<f32>) -> f32 {
        let n = x.ncols() as f32;
        let h = self.hidden.as_ref().map(|l| l.forward(x));
        let y = self.heads.forward(h.as_ref().unwrap_or(x));
        let loss = y.zip_fold(t, 0.0, |acc, p, t| {
            let p = p.clamp(1e-6, 1.0 - 1e-6);
            acc - t * p.ln() - (1.0 - t) * (1.0 - p).ln()
        }) / n;
        // Sigmoid + cross-entropy: dL/dz = y - t.
        let dy = (&y - t) / n;
        if let (Some(hidden), Some(h)) = (self.hidden.as_mut(), h.as_ref()) {
            let mut dh = self.heads.w.transpose() * &dy;
            dh.zip_apply(h, |g, a| *g *= a * (1.0 - a));
            self.heads.step(&dy, h, self.rate);
            hidden.step(&dh, x, self.rate);
        } else {
            self.heads.step(&dy, x, self.rate);
        }
        loss
    }
}

/// Per-head AUC on `test` (a pose scored by the heads' mean over its images) and their mean.
fn evaluate(net: &Net, mean: &[f32], test: &[Pose]) -> ([f64; NUM_ACTIONS], f64) {
    let mut scores: [Vec<(f32, bool)>; NUM_ACTIONS] = Default::default();
    for chunk in test.chunks(64) {
        let imgs: Vec<&Observation> = chunk.iter().flat_map(|p| &p.images).collect();
        let y = net.predict(&centred(mean, &imgs));
        let mut col = 0;
        for p in chunk {
            let m = p.images.len();
            for (k, s) in scores.iter_mut().enumerate() {
                let mean_p = (col..col + m).map(|j| y[(k, j)]).sum::<f32>() / m as f32;
                s.push((mean_p, p.free[k]));
            }
            col += m;
        }
    }
    let auc = scores.map(|s| roc_auc(&s));
    (auc, auc.iter().sum::<f64>() / NUM_ACTIONS as f64)
}

/// Trains `net` for [`EPOCHS`] passes over every training image, printing the loss and the
/// held-out AUC after each pass; returns the last AUCs.
fn fit(
    name: &str,
    net: &mut Net,
    mean: &[f32],
    train: &[Pose],
    test: &[Pose],
    rng: &mut impl Rng,
) -> ([f64; NUM_ACTIONS], f64) {
    let mut order: Vec<(usize, usize)> = (0..train.len())
        .flat_map(|i| (0..train[i].images.len()).map(move |j| (i, j)))
        .collect();
    let mut last = ([f64::NAN; NUM_ACTIONS], f64::NAN);
    // CEIL_MLP_EPOCHS, CEIL_MLP_BATCH, CEIL_MLP_ORDERED (no shuffle: the run's own order,
    // as an online learner meets it): how much of the gap is the online single pass.
    let epochs = env("CEIL_MLP_EPOCHS").unwrap_or(EPOCHS);
    let batch = env("CEIL_MLP_BATCH").unwrap_or(BATCH);
    let ordered = std::env::var("CEIL_MLP_ORDERED").is_ok();
    if let Some(k) = env::<usize>("CEIL_MLP_ONLINE") {
        // Online with replay: the run's images in order, 20 at a time (an episode), each
        // chunk trained once, then `k` steps on `batch` images drawn uniformly from
        // everything seen so far.
        let t = Instant::now();
        let step = |net: &mut Net, b: &[(usize, usize)]| {
            let imgs: Vec<&Observation> = b.iter().map(|&(i, j)| &train[i].images[j]).collect();
            let tg = DMatrix::from_fn(NUM_ACTIONS, b.len(), |kk, c| {
                train[b[c].0].free[kk] as u8 as f32
            });
            net.train(&centred(mean, &imgs), &tg);
        };
        let fresh = std::env::var("CEIL_MLP_NOFRESH").is_err();
        for end in (20..=order.len()).step_by(20) {
            if fresh {
                step(net, &order[end - 20..end]);
            }
            for _ in 0..k {
                let b: Vec<(usize, usize)> = (0..batch)
                    .map(|_| order[rng.random_range(0..end)])
                    .collect();
                step(net, &b);
            }
        }
        last = evaluate(net, mean, test);
        eprintln!(
            "  {name} online, {k} replay steps of {batch} per 20 images: held-out AUC L/S/R {:.3}/{:.3}/{:.3} mean {:.3} ({:.1} s)",
            last.0[0], last.0[1], last.0[2], last.1, t.elapsed().as_secs_f64()
        );
        return last;
    }
    for epoch in 1..=epochs {
        let t = Instant::now();
        if !ordered {
            order.shuffle(rng);
        }
        let mut loss = 0.0;
        for b in order.chunks(batch) {
            let imgs: Vec<&Observation> = b.iter().map(|&(i, j)| &train[i].images[j]).collect();
            let t = DMatrix::from_fn(NUM_ACTIONS, b.len(), |k, c| {
                train[b[c].0].free[k] as u8 as f32
            });
            loss += net.train(&centred(mean, &imgs), &t) * b.len() as f32;
        }
        last = evaluate(net, mean, test);
        eprintln!(
            "  {name} epoch {epoch}/{epochs}: loss {:.3}, held-out AUC L/S/R {:.3}/{:.3}/{:.3} mean {:.3} ({:.1} s)",
            loss / order.len() as f32,
            last.0[0],
            last.0[1],
            last.0[2],
            last.1,
            t.elapsed().as_secs_f64()
        );
    }
    last
}

/// The decisions of a recorded run as training poses: every image with the laser's labels
/// when it arrived (the decision's labels when the bag has no per-image ones). Images with
/// a head unlabelled are left out, so every head sees the same images.
fn recorded(bag: &str) -> Vec<Pose> {
    let (episodes, _, warning) = read_episodes(std::path::Path::new(bag), None, IMAGES_PER_POSE)
        .unwrap_or_else(|e| panic!("{bag}: {e}"));
    if let Some(w) = warning {
        eprintln!("  {bag}: {w}");
    }
    let mut v = Vec::new();
    for ep in &episodes {
        for (i, img) in ep.images.iter().enumerate() {
            let labels = ep.image_labels.get(i).copied().flatten().or(ep.labels);
            let Some(l) = labels else { continue };
            let Some(free) = Action::ALL
                .iter()
                .map(|&a| l.get(a))
                .collect::<Option<Vec<bool>>>()
            else {
                continue;
            };
            v.push(Pose {
                images: vec![img.clone()],
                free: [free[0], free[1], free[2]],
            });
        }
    }
    eprintln!(
        "  {bag}: {} labelled images from {} decisions",
        v.len(),
        episodes.len()
    );
    v
}

/// Per-head AUC of a learner's `predict` on `test`, and their mean.
fn evaluate_learner(l: &dyn Learner, test: &[Pose]) -> ([f64; NUM_ACTIONS], f64) {
    let mut scores: [Vec<(f32, bool)>; NUM_ACTIONS] = Default::default();
    for p in test {
        let y = l.predict(&p.images);
        for (k, s) in scores.iter_mut().enumerate() {
            s.push((y[k], p.free[k]));
        }
    }
    let auc = scores.map(|s| roc_auc(&s));
    (auc, auc.iter().sum::<f64>() / NUM_ACTIONS as f64)
}

/// A setting from the environment (the learner harness's knobs).
fn env<T: std::str::FromStr>(name: &str) -> Option<T> {
    std::env::var(name).ok().and_then(|v| v.parse().ok())
}

/// Trains `dense`'s learner online on the bag's decisions in their order, as the run's
/// learner did but without its feedback on where to drive, then `CEIL_EPOCHS - 1` more
/// passes; scores it after each pass. Knobs: CEIL_KIND (radae, sdae), CEIL_LAYERS,
/// CEIL_LR, CEIL_LAMBDA, CEIL_ITER, CEIL_POOL, CEIL_FT, CEIL_REPLAY, CEIL_REPLAY_IMAGES,
/// CEIL_REPLAY_RATE, CEIL_EPOCHS.
fn learner_on(bag: &[Pose], test: &[Pose]) {
    let kind = match std::env::var("CEIL_KIND").as_deref() {
        Ok("sdae") => ModelKind::Sdae,
        _ => ModelKind::Radae,
    };
    let tuning = Tuning {
        learning_rate: env("CEIL_LR"),
        lambda: env("CEIL_LAMBDA"),
        ..Tuning::default()
    };
    let mut p = Method::Dense.learner_params(kind, env("CEIL_LAYERS").unwrap_or(3), &tuning);
    if let Some(i) = env("CEIL_ITER") {
        p.iterations = i;
    }
    if let Some(i) = env("CEIL_POOL") {
        p.pool_batches = i;
    }
    if let Some(i) = env("CEIL_FT") {
        p.finetune_batches = i;
    }
    if let Some(i) = env("CEIL_REPLAY") {
        p.replay_steps = i;
    }
    if let Some(i) = env("CEIL_REPLAY_IMAGES") {
        p.replay_images = i;
    }
    if let Some(r) = env("CEIL_REPLAY_RATE") {
        p.replay_rate = Some(r);
    }
    let mut m = Model::new(p.with_seed(1).validate().expect("settings"));
    let world = radae_nav::sim::World::builtin("indoor").expect("indoor");
    let probes = ProbeSet::sample(&world, 300, &SafetyConfig::default()).expect("probes");
    let t = Instant::now();
    for epoch in 1..=env("CEIL_EPOCHS").unwrap_or(1usize) {
        for chunk in bag.chunks(4 * IMAGES_PER_POSE) {
            let imgs: Vec<Observation> = chunk.iter().map(|p| p.images[0].clone()).collect();
            let groups: Vec<(Labels, &[Observation])> = imgs
                .chunks(IMAGES_PER_POSE)
                .zip(chunk.chunks(IMAGES_PER_POSE))
                .map(|(i, ps)| (Labels(ps[ps.len() - 1].free.map(Some)), i))
                .collect();
            m.train_groups(&groups, true);
        }
        let (auc, mean) = evaluate_learner(&m, test);
        eprintln!(
            "  {} epoch {epoch}: held-out AUC L/S/R {:.3}/{:.3}/{:.3} mean {mean:.3}, probe set {:.3}, sizes {:?} ({:.1} s)",
            kind.name(),
            auc[0],
            auc[1],
            auc[2],
            probes.evaluate(&m, epoch).mean_auc(),
            m.layer_sizes(),
            t.elapsed().as_secs_f64()
        );
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let world = args.get(1).map_or("indoor", |s| s.as_str());
    let n_train: usize = args
        .get(2)
        .map_or(4000, |s| s.parse().expect("train_poses"));
    let n_test: usize = args.get(3).map_or(1000, |s| s.parse().expect("test_poses"));
    let start = Instant::now();
    let mut sim = Simulator::load(world, 0, 1).unwrap_or_else(|e| panic!("{world}: {e}"));
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    eprintln!("{world}: sampling {n_train} training and {n_test} held-out poses");
    let mut train = sample(&mut sim, n_train, &mut rng, "train");
    let test = sample(&mut sim, n_test, &mut rng, "test");
    if let Some(bag) = args.get(4) {
        train = recorded(bag);
        if std::env::var("CEIL_LEARNER").is_ok() {
            learner_on(&train, &test);
            return;
        }
    }
    let free: Vec<f64> = (0..NUM_ACTIONS)
        .map(|k| test.iter().filter(|p| p.free[k]).count() as f64 / test.len() as f64)
        .collect();
    eprintln!(
        "  free fraction of held-out moves L/S/R {:.2}/{:.2}/{:.2} ({:.1} s)",
        free[0],
        free[1],
        free[2],
        start.elapsed().as_secs_f64()
    );
    let mut m = MeanImage::new();
    train
        .iter()
        .flat_map(|p| &p.images)
        .for_each(|o| m.update(o));
    let mean: Vec<f32> = (0..INPUT_DIM).map(|i| m.mean(i)).collect();

    let t = Instant::now();
    let mlp = fit(
        "mlp",
        &mut Net::mlp(&mut rng),
        &mean,
        &train,
        &test,
        &mut rng,
    );
    let mlp_s = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let lin = fit("linear", &mut Net::linear(), &mean, &train, &test, &mut rng);
    let lin_s = t.elapsed().as_secs_f64();
    println!(
        "{world}, {n_train} train / {n_test} held-out poses, {IMAGES_PER_POSE} images each, {EPOCHS} epochs"
    );
    for (name, (auc, mean_auc), s) in [("mlp 256", mlp, mlp_s), ("linear", lin, lin_s)] {
        println!(
            "{name:>8}: AUC L {:.3}  S {:.3}  R {:.3}  mean {:.3}  ({s:.0} s)",
            auc[0], auc[1], auc[2], mean_auc
        );
    }
    println!("total {:.0} s", start.elapsed().as_secs_f64());
}
