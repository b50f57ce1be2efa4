//! The three learners of the paper behind one [`Learner`] implementation, [`Model`]:
//! RA-DAE (section 4), SDAE and LR (section 5's baselines). They share the [`Network`]
//! and differ in their configuration ([`ModelKind`]):
//!
//! | | hidden layers | pools | step after the episode's batches |
//! |---|---|---|---|
//! | RA-DAE | 64/48/32 (or 64), adaptive | B_r, B_ft | warm-up pretraining, then the controller's Pool / Increment / Merge |
//! | SDAE | 256/196/128 (or 256), fixed | B_r, B_ft | warm-up pretraining, then Pool |
//! | LR | none | none | none |
//!
//! # One episode (Algorithm 1, "Train RA-DAE_a"; docs/ALGORITHM.md section 2)
//! 1. The images of the decision are folded into the running mean image (section 5; the
//!    mean starts mid-grey, see [`MeanImage`]).
//! 2. They are split into batches of 5 (a shorter last batch is kept) and each batch takes
//!    `iterations` SGD steps (default 5, the authors' setting) of the combined objective
//!    L_disc + lambda L_gen on head a; the losses of the first step feed the controller.
//! 3. The batches enter B_r and, by eq. 6, B_ft.
//! 4. The adaptation step, with a fixed budget of batches so an episode's cost is
//!    bounded (the `*_batches` fields of [`LearnerConfig`]):
//!    - n <= eta1 (warm-up, "train the network with B_r"): layer-wise greedy
//!      pretraining, `pretrain_batches` batches of B_r per layer, bottom up.
//!    - Pool: `pool_batches` combined steps on batches sampled from B_ft (from B_r
//!      while B_ft is empty).
//!    - Increment(Delta): `increment_candidates` batches of B_r are scored by the layer's
//!      reconstruction error; the above-median images, in batches, train only the new
//!      neurons (`increment_batches` layer-wise DAE steps); then `finetune_batches`
//!      combined steps as Pool samples them.
//!    - Merge(Delta): up to Delta of the most similar pairs whose cosine similarity is at
//!      least `merge_similarity` (default 0.4; the authors' 0.94 is never reached here) are merged, then
//!      `finetune_batches` combined steps. Without the threshold the controller could
//!      average distinct features away and shrink a layer to `min_layer`.
//!
//! # How the per-layer controllers share the work (docs/ALGORITHM.md section 4)
//! One [`QController`] per hidden layer, and one adaptation per episode: after warm-up,
//! episode n hands the decision to layer `(n - eta1 - 1) mod J` (round robin, so no two
//! layers ever adapt at once and each layer gets every J-th episode). Each controller's
//! own warm-up is therefore 0 and its seeding phase lasts `ceil((eta2 - eta1) / J)` of its
//! decisions, so the network as a whole seeds Q for episodes eta1 < n <= eta2 as in the
//! paper. A decision is rewarded (eq. 4, with the node ratio nu of the adapted layer) at
//! the next episode, after that episode's batches have been trained: the reward sees the
//! change of L_c the adaptation caused.

use super::config::{LearnerConfig, LearnerConfigError, ModelKind, PoolSource, ValidLearnerConfig};
use super::controller::{size_term, AdaptAction, LossTracker, QController, State};
use super::network::{DaeStep, Network, StepLoss};
use super::pools::{PoolBatch, Pools};
use super::{Adaptation, Labels, Learner, TrainReport};
use crate::action::NUM_ACTIONS;
use crate::checked::Validate;
use crate::preprocess::{MeanImage, Observation, INPUT_DIM};
use nalgebra::DMatrix;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::sync::Arc;

/// RA-DAE, SDAE or LR: a network, its running mean image, its pools and (RA-DAE) one
/// adaptation controller per hidden layer. Seeded: the same seed and the same calls give
/// the same results.
///
/// ```
/// use radae_nav::learn::{Learner, model::Model};
/// use radae_nav::preprocess::{Observation, INPUT_DIM};
/// use radae_nav::Action;
/// let mut m = Model::radae(1, 42).unwrap();
/// let img = Observation::from_pixels(vec![128; INPUT_DIM]).unwrap();
/// let report = m.train(Action::Straight, &vec![img.clone(); 10], true);
/// assert!(report.l_disc > 0.0);
/// let p = m.predict(&[img]);
/// assert!(p.iter().all(|&x| (0.0..=1.0).contains(&x)));
/// assert_eq!(m.layer_sizes(), vec![64]);
/// ```
#[derive(Debug, Clone)]
pub struct Model {
    pub(crate) cfg: ValidLearnerConfig,
    pub(crate) net: Network,
    pub(crate) initial_sizes: Vec<usize>,
    pub(crate) mean: MeanImage,
    mean_f32: Vec<f32>,
    pub(crate) pools: Option<Pools>,
    pub(crate) controllers: Vec<QController>,
    pub(crate) tracker: LossTracker,
    pub(crate) pending_layer: Option<usize>,
    pub(crate) episodes: u64,
    pub(crate) rng: ChaCha8Rng,
    pub(crate) last: Option<Adaptation>,
}

impl PartialEq for Model {
    /// Same learned state: parameters, sizes, mean image, pools, controllers, counters,
    /// random stream position.
    fn eq(&self, o: &Self) -> bool {
        self.cfg == o.cfg
            && self.net == o.net
            && self.initial_sizes == o.initial_sizes
            && self.mean == o.mean
            && self.pools == o.pools
            && self.controllers == o.controllers
            && self.tracker == o.tracker
            && self.pending_layer == o.pending_layer
            && self.episodes == o.episodes
            && self.rng == o.rng
            && self.last == o.last
    }
}

/// Per-layer controller settings for the round-robin sharing described in the module
/// docs: no own warm-up, seeding spread over the layers.
fn layer_controller_config(cfg: &ValidLearnerConfig) -> super::controller::ValidControllerConfig {
    let j = cfg.hidden.len().max(1) as u64;
    let mut c = cfg.controller.clone();
    let seeding = c.eta2 - c.eta1;
    c.eta1 = 0;
    c.eta2 = seeding.div_ceil(j);
    c.validate().expect("derived from a validated config")
}

impl Model {
    /// A fresh model of the kind and sizes `cfg` describes, seeded with `cfg.seed`.
    pub fn new(cfg: ValidLearnerConfig) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
        let net = Network::new(INPUT_DIM, &cfg.hidden, &mut rng);
        let pools = (cfg.kind != ModelKind::Lr).then(|| Pools::new(cfg.tau));
        let controllers = if cfg.kind == ModelKind::Radae {
            let c = layer_controller_config(&cfg);
            (0..cfg.hidden.len())
                .map(|_| QController::new(c.clone()))
                .collect()
        } else {
            Vec::new()
        };
        let tracker = LossTracker::new(cfg.controller.m).expect("validated m >= 1");
        let mean = MeanImage::new();
        let mean_f32 = (0..INPUT_DIM).map(|i| mean.mean(i)).collect();
        Model {
            initial_sizes: cfg.hidden.clone(),
            cfg,
            net,
            mean,
            mean_f32,
            pools,
            controllers,
            tracker,
            pending_layer: None,
            episodes: 0,
            rng,
            last: None,
        }
    }

    /// RA-DAE with the paper's settings, 1 (64) or 3 (64/48/32) hidden layers.
    /// A `layers` outside 1 to [`super::config::MAX_LAYERS`] is an error naming it.
    pub fn radae(layers: usize, seed: u64) -> Result<Self, LearnerConfigError> {
        Ok(Self::new(
            LearnerConfig::radae(layers).with_seed(seed).validate()?,
        ))
    }

    /// SDAE with the paper's settings, 1 (256) or 3 (256/196/128) hidden layers.
    /// A `layers` outside 1 to [`super::config::MAX_LAYERS`] is an error naming it.
    pub fn sdae(layers: usize, seed: u64) -> Result<Self, LearnerConfigError> {
        Ok(Self::new(
            LearnerConfig::sdae(layers).with_seed(seed).validate()?,
        ))
    }

    /// Logistic regression with the paper's settings.
    pub fn lr(seed: u64) -> Self {
        // Nothing in the preset is the caller's to set wrong.
        Self::new(
            LearnerConfig::lr()
                .with_seed(seed)
                .validate()
                .expect("the paper's LR settings are valid"),
        )
    }

    /// The configuration.
    pub fn config(&self) -> &ValidLearnerConfig {
        &self.cfg
    }

    /// The network (weights, sizes).
    pub fn network(&self) -> &Network {
        &self.net
    }

    /// The running mean image subtracted from every input.
    pub fn mean_image(&self) -> &MeanImage {
        &self.mean
    }

    /// B_r and B_ft (none for LR).
    pub fn pools(&self) -> Option<&Pools> {
        self.pools.as_ref()
    }

    /// The per-layer controllers (RA-DAE only), bottom layer first.
    pub fn controllers(&self) -> &[QController] {
        &self.controllers
    }

    /// Episodes trained so far, n.
    pub fn episodes(&self) -> u64 {
        self.episodes
    }

    /// nu_l = current / initial node count of hidden layer `l` (eq. 1).
    pub fn nu(&self, l: usize) -> f64 {
        self.net.layers()[l].size() as f64 / self.initial_sizes[l] as f64
    }

    /// The MDP state of layer `l` (eq. 1), once an episode was trained.
    pub fn state(&self, l: usize) -> Option<State> {
        self.tracker.state(self.nu(l))
    }

    /// Recomputes the f32 copy of the mean image the network reads (once per episode,
    /// not per image: 7424 divisions).
    pub(crate) fn refresh_mean(&mut self) {
        for (i, m) in self.mean_f32.iter_mut().enumerate() {
            *m = self.mean.mean(i);
        }
    }

    /// Runs the adaptation the controller would have chosen, on layer `l`: for tests and
    /// tools (the navigation loop goes through [`Learner::train`]).
    pub fn adapt(&mut self, action: AdaptAction, l: usize) -> Adaptation {
        match action {
            AdaptAction::Pool => {
                self.pool(self.cfg.pool_batches);
                Adaptation::Pool
            }
            AdaptAction::Increment => self.increment(l),
            AdaptAction::Merge => self.merge(l),
        }
    }

    /// Pool: `n` combined steps on batches sampled from B_ft (B_r while B_ft is empty).
    fn pool(&mut self, n: usize) {
        let Some(pools) = &self.pools else { return };
        let src = if pools.b_ft.is_empty() || self.cfg.pool_source == PoolSource::Replay {
            pools.b_r.sample(n, &mut self.rng)
        } else {
            pools.b_ft.sample(n, &mut self.rng)
        };
        for b in src {
            sgd_steps(&mut self.net, &self.mean_f32, &self.cfg, b, 1);
        }
    }

    /// `replay_steps` combined steps, each on `replay_images` images drawn one by one from
    /// B_r with their own labels ([`LearnerConfig::replay_steps`]).
    fn replay(&mut self) {
        let Some(pools) = &self.pools else { return };
        let rate = self.cfg.replay_rate.unwrap_or(self.cfg.learning_rate);
        for _ in 0..self.cfg.replay_steps {
            let picks = pools
                .b_r
                .sample_images(self.cfg.replay_images, &mut self.rng);
            if picks.is_empty() {
                return;
            }
            let targets: Vec<_> = picks.iter().map(|(_, l)| l.targets()).collect();
            self.net.combined_step_each(
                &self.mean_f32,
                picks.iter().map(|(img, _)| img.as_ref()),
                &targets,
                rate,
                self.cfg.lambda,
            );
        }
    }

    /// `denoise_steps` layer-wise denoising steps per hidden layer, bottom up, on each of
    /// `batches` (the episode's new data; [`LearnerConfig::denoise_steps`]).
    fn denoise(&mut self, batches: &[PoolBatch]) {
        for b in batches {
            let imgs: Vec<&Observation> = b.images.iter().map(|a| a.as_ref()).collect();
            let c = Network::centred(&self.mean_f32, &imgs);
            let u = Network::unit(&imgs);
            let step = self.dae_step(None);
            for l in 0..self.net.layers().len() {
                for _ in 0..self.cfg.denoise_steps {
                    self.net.layer_dae_step(l, &c, &u, step, &mut self.rng);
                }
            }
        }
    }

    /// The configured layer-wise denoising step, on neurons `first_row..` if given.
    fn dae_step(&self, first_row: Option<usize>) -> DaeStep {
        DaeStep {
            lr: self.cfg.learning_rate,
            corruption: self.cfg.corruption,
            first_row,
        }
    }

    /// Layer-wise greedy pretraining on B_r, bottom layer first (the warm-up).
    fn pretrain(&mut self) {
        let Some(pools) = &self.pools else { return };
        for l in 0..self.net.layers().len() {
            for b in pools.b_r.sample(self.cfg.pretrain_batches, &mut self.rng) {
                let imgs: Vec<&Observation> = b.images.iter().map(|a| a.as_ref()).collect();
                let c = Network::centred(&self.mean_f32, &imgs);
                let u = Network::unit(&imgs);
                let step = self.dae_step(None);
                self.net.layer_dae_step(l, &c, &u, step, &mut self.rng);
            }
        }
    }

    /// Increment(Delta) on layer `l` with its greedy training and fine-tuning.
    fn increment(&mut self, l: usize) -> Adaptation {
        let size = self.net.layers()[l].size();
        let add = self.cfg.delta.min(self.cfg.max_layer.saturating_sub(size));
        if add > 0 {
            // Harder examples: images of B_r whose reconstruction error at layer l is
            // above the median (authors), scored before the insertion.
            let (c, u) = match &self.pools {
                Some(pools) => {
                    let cands = pools
                        .b_r
                        .sample(self.cfg.increment_candidates, &mut self.rng);
                    let imgs: Vec<&Observation> = cands
                        .iter()
                        .flat_map(|b| b.images.iter().map(|a| a.as_ref()))
                        .collect();
                    (
                        Network::centred(&self.mean_f32, &imgs),
                        Network::unit(&imgs),
                    )
                }
                None => (DMatrix::zeros(INPUT_DIM, 0), DMatrix::zeros(INPUT_DIM, 0)),
            };
            let hard = if c.ncols() > 0 {
                let errs = self.net.layer_recon_errors(l, &c, &u);
                let mut sorted = errs.clone();
                sorted.sort_by(f32::total_cmp);
                let median = sorted[sorted.len() / 2];
                let mut idx: Vec<usize> = (0..errs.len()).filter(|&i| errs[i] > median).collect();
                if idx.is_empty() {
                    idx = (0..errs.len()).collect();
                }
                idx
            } else {
                Vec::new()
            };
            let first = self.net.increment(l, add, &mut self.rng);
            let bs = self.cfg.batch_size;
            for chunk in hard.chunks(bs).take(self.cfg.increment_batches) {
                let cb = c.select_columns(chunk.iter());
                let ub = u.select_columns(chunk.iter());
                let step = self.dae_step(Some(first));
                self.net.layer_dae_step(l, &cb, &ub, step, &mut self.rng);
            }
        }
        self.pool(self.cfg.finetune_batches);
        Adaptation::Increment {
            layer: l,
            delta: add,
        }
    }

    /// Merge(Delta) on layer `l`, then fine-tuning.
    fn merge(&mut self, l: usize) -> Adaptation {
        let size = self.net.layers()[l].size();
        let m = self.cfg.delta.min(size.saturating_sub(self.cfg.min_layer));
        let merged = if m > 0 {
            self.net
                .merge_similar(l, m, self.cfg.merge_similarity)
                .len()
        } else {
            0
        };
        self.pool(self.cfg.finetune_batches);
        Adaptation::Merge {
            layer: l,
            delta: merged,
        }
    }

    /// RA-DAE's step after the episode's batches (module docs).
    fn radae_step(&mut self) -> Option<Adaptation> {
        let ccfg = self.controllers.first().map(|c| c.config().clone())?;
        if let Some(l) = self.pending_layer.take() {
            let nu = self.nu(l);
            if let (Some(r), Some(s)) = (self.tracker.reward(nu, &ccfg), self.tracker.state(nu)) {
                let r = r + size_term(nu - self.growth_of_last(l), nu, &ccfg);
                self.controllers[l].learn(r, &s);
            }
        }
        if self.episodes <= self.cfg.controller.eta1 {
            self.pretrain();
            return None;
        }
        let j = self.controllers.len() as u64;
        let l = ((self.episodes - self.cfg.controller.eta1 - 1) % j) as usize;
        let state = self.state(l)?;
        let action = self.controllers[l].decide(&state, &mut self.rng)?;
        self.pending_layer = Some(l);
        Some(self.adapt(action, l))
    }

    /// The change of layer `l`'s nu made by the pending decision's adaptation (the last
    /// one: a decision is pending only once its adaptation ran).
    fn growth_of_last(&self, l: usize) -> f64 {
        let neurons = match self.last {
            Some(Adaptation::Increment { layer, delta }) if layer == l => delta as f64,
            Some(Adaptation::Merge { layer, delta }) if layer == l => -(delta as f64),
            _ => 0.0,
        };
        neurons / self.initial_sizes[l] as f64
    }

    /// SDAE's step: warm-up pretraining, then Pool.
    fn sdae_step(&mut self) -> Option<Adaptation> {
        if self.episodes <= self.cfg.controller.eta1 {
            self.pretrain();
            None
        } else {
            self.pool(self.cfg.pool_batches);
            Some(Adaptation::Pool)
        }
    }
}

/// `n` (at least 1) combined-objective steps on one stored batch (every labelled head);
/// the first step's losses.
fn sgd_steps(
    net: &mut Network,
    mean: &[f32],
    cfg: &ValidLearnerConfig,
    batch: &PoolBatch,
    n: usize,
) -> StepLoss {
    net.combined_steps(
        mean,
        batch.images.iter().map(|a| a.as_ref()),
        &batch.labels.targets(),
        cfg.learning_rate,
        cfg.lambda,
        n,
    )
}

impl Learner for Model {
    fn name(&self) -> &'static str {
        self.cfg.kind.name()
    }

    fn train_groups(&mut self, groups: &[(Labels, &[Observation])], safe: bool) -> TrainReport {
        let groups: Vec<&(Labels, &[Observation])> = groups
            .iter()
            .filter(|(l, imgs)| l.count() > 0 && !imgs.is_empty())
            .collect();
        if groups.is_empty() {
            return TrainReport::default();
        }
        for (_, imgs) in &groups {
            for img in imgs.iter() {
                self.mean.update(img);
            }
        }
        self.refresh_mean();
        let bs = self.cfg.batch_size;
        let batches: Vec<PoolBatch> = groups
            .iter()
            .flat_map(|(labels, imgs)| {
                imgs.chunks(bs).map(move |c| {
                    PoolBatch::labelled(*labels, c.iter().cloned().map(Arc::new).collect())
                })
            })
            .collect();
        if self.cfg.denoise_steps > 0 {
            self.denoise(&batches);
        }
        let (mut l_gen, mut l_disc) = (0.0f64, 0.0f64);
        for b in &batches {
            // The losses of the first pass are the ones the state and the reward see:
            // the error on data the network has not yet trained on.
            // (`iterations` steps on the batch, one call: see `Network::combined_steps`.)
            let s = sgd_steps(
                &mut self.net,
                &self.mean_f32,
                &self.cfg,
                b,
                self.cfg.iterations,
            );
            l_gen += s.l_gen as f64;
            l_disc += s.l_disc as f64;
        }
        // L_c per labelled head, so the controller's state keeps the paper's scale whether
        // one head or three are labelled.
        let nb: f64 = batches.iter().map(|b| b.labels.count() as f64).sum();
        // L_g per input value (the paper's sum / d), so the state's components are of
        // order 1 like L_c.
        let l_gen = l_gen / batches.len() as f64 / INPUT_DIM as f64;
        let l_disc = l_disc / nb;
        if let Some(p) = &mut self.pools {
            p.push_episode(&batches, safe);
        }
        self.replay();
        self.episodes += 1;
        self.tracker.observe(l_gen, l_disc);
        let adaptation = match self.cfg.kind {
            ModelKind::Lr => None,
            ModelKind::Sdae => self.sdae_step(),
            ModelKind::Radae => self.radae_step(),
        };
        if adaptation.is_some() {
            self.last = adaptation;
        }
        TrainReport {
            l_gen: l_gen as f32,
            l_disc: l_disc as f32,
            adaptation,
        }
    }

    fn predict(&self, images: &[Observation]) -> [f32; NUM_ACTIONS] {
        let refs: Vec<&Observation> = images.iter().collect();
        self.net.predict(&self.mean_f32, &refs)
    }

    fn layer_sizes(&self) -> Vec<usize> {
        self.net.sizes()
    }

    fn last_adaptation(&self) -> Option<Adaptation> {
        self.last
    }

    fn network(&self) -> Option<&Network> {
        Some(&self.net)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::action::Action;
    use crate::learn::config::LearnerConfig;
    use rand::Rng;

    fn stream(seed: u64, n: usize) -> Vec<(Action, Vec<Observation>, bool)> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..n)
            .map(|_| {
                let base = rng.random_range(0..180u8);
                let imgs = (0..7)
                    .map(|k| {
                        Observation::from_pixels(
                            (0..INPUT_DIM)
                                .map(|i| base.wrapping_add(((i + k) % 60) as u8))
                                .collect(),
                        )
                        .unwrap()
                    })
                    .collect();
                (
                    Action::ALL[rng.random_range(0..3)],
                    imgs,
                    rng.random_bool(0.6),
                )
            })
            .collect()
    }

    /// Replay steps change the training and stay reproducible; with none (the default,
    /// the paper's) the replay rate is unused and the model is the default one.
    #[test]
    fn replay_steps_are_reproducible_and_off_by_default() {
        let data = stream(2, 12);
        let run = |steps| {
            let mut p = LearnerConfig::radae(3);
            p.replay_steps = steps;
            p.replay_rate = Some(0.3);
            let mut m = Model::new(p.with_seed(4).validate().unwrap());
            for (a, i, s) in &data {
                m.train(*a, i, *s);
            }
            m
        };
        let (a, b, c) = (run(2), run(2), run(0));
        assert!(a == b);
        assert!(a != c);
        let mut d = Model::radae(3, 4).unwrap();
        for (a, i, s) in &data {
            d.train(*a, i, *s);
        }
        assert!(c.net == d.net && c.pools == d.pools && c.controllers == d.controllers);
    }

    /// Same seed and same calls: identical models and bit-identical predictions; another
    /// seed: a different model.
    #[test]
    fn seeded_models_are_reproducible() {
        let data = stream(1, 9);
        let run = |seed| {
            let mut m = Model::radae(3, seed).unwrap();
            let reports: Vec<TrainReport> =
                data.iter().map(|(a, i, s)| m.train(*a, i, *s)).collect();
            (m, reports)
        };
        let ((a, ra), (b, rb), (c, _)) = (run(4), run(4), run(5));
        assert!(a == b);
        assert_eq!(ra, rb);
        let probe = &data[0].1;
        assert_eq!(
            a.predict(probe).map(f32::to_bits),
            b.predict(probe).map(f32::to_bits)
        );
        assert!(a != c);
        // 9 episodes with eta1 = 5: four adaptations, one per layer in turn from layer 0.
        let adapted: Vec<Option<Adaptation>> = ra.iter().map(|r| r.adaptation).collect();
        assert!(adapted[..5].iter().all(Option::is_none));
        assert_eq!(
            adapted[5],
            Some(Adaptation::Pool),
            "seeding starts with Pool on layer 0"
        );
        assert_eq!(adapted[6], Some(Adaptation::Pool), "then Pool on layer 1");
        assert!(matches!(
            adapted[8],
            Some(Adaptation::Increment { layer: 0, delta: 5 })
        ));
    }

    /// The adaptation operations through the model: sizes move by Delta, shapes chain,
    /// Merge stops at min_layer, Increment at max_layer.
    #[test]
    fn adaptations_resize_layers_within_bounds() {
        // Merge whatever the similarity, so that every Merge removes Delta neurons.
        let mut p = LearnerConfig::radae(3);
        p.merge_similarity = -1.0;
        let mut m = Model::new(p.with_seed(2).validate().unwrap());
        for (a, i, s) in stream(2, 6) {
            m.train(a, &i, s);
        }
        assert_eq!(
            m.adapt(AdaptAction::Increment, 1),
            Adaptation::Increment { layer: 1, delta: 5 }
        );
        assert_eq!(m.layer_sizes(), vec![64, 53, 32]);
        assert_eq!(
            m.adapt(AdaptAction::Merge, 0),
            Adaptation::Merge { layer: 0, delta: 5 }
        );
        assert_eq!(m.layer_sizes(), vec![59, 53, 32]);
        assert!((m.nu(1) - 53.0 / 48.0).abs() < 1e-12);
        let net = m.network();
        assert!(
            Network::from_parts(INPUT_DIM, net.layers().to_vec(), net.heads().clone()).is_some()
        );
        // Merge never goes below min_layer (10): 32 -> 27 -> ... -> 12 -> 10.
        for _ in 0..6 {
            m.adapt(AdaptAction::Merge, 2);
        }
        assert_eq!(m.layer_sizes()[2], 10);
        assert_eq!(
            m.adapt(AdaptAction::Merge, 2),
            Adaptation::Merge { layer: 2, delta: 0 }
        );
        let p = m.predict(&stream(3, 1)[0].1);
        assert!(p.iter().all(|x| x.is_finite()));
    }

    /// The size term reaches the controller of the layer that grew, for the action that
    /// grew it: Pools cost nothing (same Q as without it), the first Increment does.
    #[test]
    fn size_cost_charges_the_increment_that_grew_the_layer() {
        let data = stream(1, 10);
        let run = |size_cost: f64, episodes: usize| {
            let mut p = LearnerConfig::radae(3);
            p.controller.size_cost = size_cost;
            let mut m = Model::new(p.with_seed(4).validate().unwrap());
            for (a, i, s) in &data[..episodes] {
                m.train(*a, i, *s);
            }
            m
        };
        let probe = State {
            l_gen_ema: 0.2,
            l_disc_ema: 0.5,
            nu: 1.0,
        };
        // Episode 9 Increments layer 0 (seeded_models_are_reproducible); its reward is
        // learnt in episode 10.
        let (free, costly) = (run(0.0, 9), run(2.0, 9));
        assert_eq!(
            costly.last,
            Some(Adaptation::Increment { layer: 0, delta: 5 })
        );
        assert!((costly.growth_of_last(0) - 5.0 / 64.0).abs() < 1e-12);
        assert_eq!(costly.growth_of_last(1), 0.0);
        for l in 0..3 {
            assert_eq!(
                free.controllers[l].q_values(&probe),
                costly.controllers[l].q_values(&probe),
                "only Pools were rewarded so far"
            );
        }
        let (free, costly) = (run(0.0, 10), run(2.0, 10));
        let (qf, qc) = (
            free.controllers[0].q_values(&probe),
            costly.controllers[0].q_values(&probe),
        );
        let inc = AdaptAction::Increment.index();
        assert!(qc[inc] < qf[inc], "Increment's Q fell: {qf:?} -> {qc:?}");
        assert_eq!(
            free.controllers[1].q_values(&probe),
            costly.controllers[1].q_values(&probe)
        );
    }

    #[test]
    fn merge_keeps_distinct_neurons_at_the_default_threshold() {
        // Fresh random rows in 7424 dimensions are nearly orthogonal: nothing reaches 0.4.
        let mut m = Model::radae(3, 4).unwrap();
        for (a, i, s) in stream(4, 6) {
            m.train(a, &i, s);
        }
        assert_eq!(
            m.adapt(AdaptAction::Merge, 0),
            Adaptation::Merge { layer: 0, delta: 0 }
        );
        assert_eq!(m.layer_sizes(), vec![64, 48, 32]);
    }
}
