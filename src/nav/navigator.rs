//! Algorithm 1: label each move by its outcome, train the head of the move taken, choose
//! the next move. World-agnostic: the in-process experiment and `radae_node` both drive it.

use super::select::{
    ActionSelector, SelectionConfig, SelectionConfigError, SelectionMode, SelectionRule,
};
use crate::action::{Action, NUM_ACTIONS};
use crate::checked::Validate;
use crate::learn::{Labels, Learner, TrainReport};
use crate::preprocess::Observation;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// The half turn in place that leaves a trap: the recovery after `trap_bumps` bumps in a
/// row ([`super::episode`]) and the escape of the dense method (no head above mu1).
pub const RECOVERY_TURN: f64 = std::f64::consts::PI;

/// What labels a decision's images (README, "Dense self-supervision").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Supervision {
    /// The paper's Algorithm 1: only the move taken, by whether it bumped.
    #[default]
    Bump,
    /// Also the other moves, by the laser's corridor test at the decision pose
    /// ([`crate::safety::corridor`]); the move taken keeps its bump label.
    Laser,
}

impl Supervision {
    /// The name on the command line and in results.json: `bump` or `laser`.
    pub fn name(self) -> &'static str {
        match self {
            Supervision::Bump => "bump",
            Supervision::Laser => "laser",
        }
    }
}

impl std::str::FromStr for Supervision {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "bump" => Ok(Supervision::Bump),
            "laser" => Ok(Supervision::Laser),
            _ => Err(format!(
                "unknown supervision {s:?} (expected bump or laser)"
            )),
        }
    }
}

/// Settings of the navigation loop.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NavConfig {
    /// Thresholds of eq. 5.
    pub selection: SelectionConfig,
    /// Images per batch (the paper's 5: [`crate::learn::config::BATCH_SIZE`], the learner's
    /// default too).
    pub batch_size: usize,
    /// After this many bumps in a row (every move from the same safe pose bumping: a robot
    /// facing a wall or in a corner) the loop asks for a recovery turn before the next
    /// decision. Not in the paper, whose Algorithm 1 would retry for ever; 0 disables it.
    pub trap_bumps: usize,
    /// How the move is chosen among the candidates (eq. 5 or greedy).
    #[serde(default)]
    pub selection_mode: SelectionMode,
    /// What labels the decision's images.
    #[serde(default)]
    pub supervision: Supervision,
    /// When no head is above mu1, turn half a turn in place (an escape: a recovery, not an
    /// episode) instead of eq. 5's random move. Not twice in a row: after an escape eq. 5
    /// decides whatever the heads say. Not in the paper.
    #[serde(default)]
    pub escape: bool,
}

impl Default for NavConfig {
    fn default() -> Self {
        NavConfig {
            selection: SelectionConfig::default(),
            batch_size: crate::learn::config::BATCH_SIZE,
            trap_bumps: 3,
            selection_mode: SelectionMode::Eq5,
            supervision: Supervision::Bump,
            escape: false,
        }
    }
}

/// Why a [`NavConfig`] was refused.
#[derive(Debug, PartialEq, thiserror::Error)]
pub enum NavConfigError {
    /// A decision needs at least one image.
    #[error("batch_size = 0: a decision needs at least 1 image")]
    ZeroBatch,
    /// Eq. 5's thresholds were refused.
    #[error(transparent)]
    Selection(#[from] SelectionConfigError),
}

impl Validate for NavConfig {
    type Valid = ValidNavConfig;
    type Error = NavConfigError;

    /// Validates the settings: eq. 5's thresholds, and a batch of at least one image.
    fn validate(self) -> Result<ValidNavConfig, NavConfigError> {
        if self.batch_size == 0 {
            return Err(NavConfigError::ZeroBatch);
        }
        let selector = self.selection.validate()?;
        Ok(ValidNavConfig {
            selector,
            batch_size: self.batch_size,
            trap_bumps: self.trap_bumps,
            selection_mode: self.selection_mode,
            supervision: self.supervision,
            escape: self.escape,
        })
    }
}

/// A [`NavConfig`] that passed [`Validate::validate`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ValidNavConfig {
    selector: ActionSelector,
    batch_size: usize,
    trap_bumps: usize,
    selection_mode: SelectionMode,
    supervision: Supervision,
    escape: bool,
}

/// A choice of move, with what it was based on.
#[derive(Debug, Clone, PartialEq)]
pub struct Decision {
    /// The move to execute.
    pub action: Action,
    /// p_k of every move when it was chosen.
    pub probs: [f32; NUM_ACTIONS],
    /// Which branch of eq. 5 chose it.
    pub rule: SelectionRule,
    /// The images the choice was made from; they are labelled by the move's outcome.
    pub images: Vec<Observation>,
    /// The laser's labels at the decision pose, with [`Supervision::Laser`] (else none).
    pub labels: Labels,
    /// With [`Supervision::Laser`], the laser's labels at the pose each image was taken
    /// from (one per image; empty when unknown): each batch of images is labelled by the
    /// verdict at its own last image, so a label describes what that image saw.
    pub image_labels: Vec<Option<Labels>>,
}

/// What the navigator chose to do next.
#[derive(Debug, Clone, PartialEq)]
pub enum Choice<'a> {
    /// Execute this decision's move.
    Move(&'a Decision),
    /// No head is above mu1: turn in place by this angle (rad, counter-clockwise), then
    /// decide again from new images. Not an episode.
    Escape(f64),
}

impl<'a> Choice<'a> {
    /// The decision, unless this is an escape.
    pub fn decision(&self) -> Option<&'a Decision> {
        match self {
            Choice::Move(d) => Some(d),
            Choice::Escape(_) => None,
        }
    }
}

/// What one episode (one move) gave.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeRecord {
    /// Episode index i, from 0.
    pub index: usize,
    /// The move executed.
    pub action: Action,
    /// p_k of every move at the decision.
    pub probs: [f32; NUM_ACTIONS],
    /// Which branch of eq. 5 chose the move.
    pub rule: SelectionRule,
    /// Whether the move ended in a bump (y = 0).
    pub bumped: bool,
    /// The labels the learner was trained with (the move taken's, and with laser
    /// supervision the others').
    #[serde(default)]
    pub labels: Labels,
    /// The learner's report, when it was trained (not on episode 0: Algorithm 1's i > 0).
    pub report: Option<TrainReport>,
}

impl EpisodeRecord {
    /// p_k of the move taken: the weight of this episode's bump in L_W.
    pub fn p_taken(&self) -> f32 {
        self.probs[self.action.index()]
    }

    /// This episode's weight in L_W if it bumped (section 5): [`EpisodeRecord::p_taken`],
    /// or 1 for a move chosen without probabilities (the first move, a reference
    /// policy's draw).
    pub fn bump_weight(&self) -> f32 {
        super::metrics::bump_weight(self.p_taken())
    }
}

/// The navigation loop's state between moves.
#[derive(Debug, Clone)]
pub struct Navigator {
    cfg: ValidNavConfig,
    rng: ChaCha8Rng,
    episode: usize,
    pending: Option<Decision>,
    bumps_in_a_row: usize,
    escaped: bool,
    escapes: usize,
}

/// Keeps the later half of the whole batches of `frames` (the ones nearest the decision
/// point; docs/ALGORITHM.md section 2). With fewer frames than one batch, keeps them all.
///
/// ```
/// use radae_nav::nav::navigator::decision_images;
/// use radae_nav::preprocess::{Observation, INPUT_DIM};
/// let frames: Vec<_> = (0..23u8)
///     .map(|i| Observation::from_pixels(vec![i; INPUT_DIM]).unwrap())
///     .collect();
/// let kept = decision_images(&frames, 5);
/// // 4 whole batches, counted back from the decision point -> the last 2 batches.
/// assert_eq!(kept.len(), 10);
/// assert_eq!(kept.last().unwrap().pixels()[0], 22);
/// ```
pub fn decision_images(frames: &[Observation], batch: usize) -> Vec<Observation> {
    let batch = batch.max(1);
    let whole = frames.len() / batch;
    if whole == 0 {
        return frames.to_vec();
    }
    let keep = whole.div_ceil(2) * batch;
    frames[frames.len() - keep..].to_vec()
}

impl Navigator {
    /// A navigator before the first move; `seed` drives eq. 5's random choices.
    pub fn new(cfg: ValidNavConfig, seed: u64) -> Self {
        Navigator {
            cfg,
            rng: ChaCha8Rng::seed_from_u64(seed),
            episode: 0,
            pending: None,
            bumps_in_a_row: 0,
            escaped: false,
            escapes: 0,
        }
    }

    /// Escapes so far ([`NavConfig::escape`]).
    pub fn escapes(&self) -> usize {
        self.escapes
    }

    /// What labels decisions.
    pub fn supervision(&self) -> Supervision {
        self.cfg.supervision
    }

    /// Index of the episode about to run (or running).
    pub fn episode(&self) -> usize {
        self.episode
    }

    /// The decision being executed, if any.
    pub fn pending(&self) -> Option<&Decision> {
        self.pending.as_ref()
    }

    /// Images per batch.
    pub fn batch_size(&self) -> usize {
        self.cfg.batch_size
    }

    /// Eq. 5's thresholds in use.
    pub fn selection(&self) -> SelectionConfig {
        self.cfg.selector.config()
    }

    /// Replaces eq. 5's thresholds from the next decision on (a node's parameters set while
    /// it runs). Invalid thresholds are refused and the old ones kept.
    pub fn set_selection(
        &mut self,
        selection: SelectionConfig,
    ) -> Result<(), SelectionConfigError> {
        self.cfg.selector = selection.validate()?;
        Ok(())
    }

    /// Algorithm 1's start: "Execute action a^0 = S", from the images at the start pose.
    pub fn first_decision(&mut self, images: Vec<Observation>) -> &Decision {
        self.pending = Some(Decision {
            action: Action::Straight,
            probs: [f32::NAN; NUM_ACTIONS],
            rule: SelectionRule::First,
            images,
            labels: Labels::NONE,
            image_labels: Vec::new(),
        });
        self.pending.as_ref().expect("just set")
    }

    /// Algorithm 1's next decision from `images` (with the laser's `labels` at the
    /// decision pose, kept with [`Supervision::Laser`]): S on the first episode, then eq. 5
    /// on `learner`'s probabilities, or without a learner eq. 5 on none (a uniform draw).
    /// With [`NavConfig::escape`], a learner's heads all at or below mu1 give an escape
    /// instead (not twice in a row).
    pub fn next_decision<L: Learner + ?Sized>(
        &mut self,
        learner: Option<&L>,
        images: Vec<Observation>,
        labels: Option<Labels>,
        image_labels: Vec<Option<Labels>>,
    ) -> Choice<'_> {
        if self.episode == 0 && self.pending.is_none() {
            return Choice::Move(self.first_decision(images));
        }
        let probs = match learner {
            Some(l) => l.predict(&images),
            None => [f32::NAN; NUM_ACTIONS],
        };
        let escape = self.cfg.escape
            && learner.is_some()
            && !self.escaped
            && !self.cfg.selector.has_candidate(probs);
        self.escaped = escape;
        if escape {
            self.pending = None;
            self.escapes += 1;
            return Choice::Escape(RECOVERY_TURN);
        }
        self.decide_from(probs, images);
        if let (Some(d), Supervision::Laser) = (self.pending.as_mut(), self.cfg.supervision) {
            d.labels = labels.unwrap_or(Labels::NONE);
            if image_labels.len() == d.images.len() {
                d.image_labels = image_labels;
            }
        }
        Choice::Move(self.pending.as_ref().expect("just set"))
    }

    /// Chooses the next move by eq. 5 from `images` (taken at the current pose: the end of
    /// the last move, or the last safe pose after a reverse).
    pub fn decide<L: Learner + ?Sized>(
        &mut self,
        learner: &L,
        images: Vec<Observation>,
    ) -> &Decision {
        let probs = learner.predict(&images);
        self.decide_from(probs, images)
    }

    /// Eq. 5 on given probabilities (for reference policies and replays).
    pub fn decide_from(
        &mut self,
        probs: [f32; NUM_ACTIONS],
        images: Vec<Observation>,
    ) -> &Decision {
        let (action, rule) =
            self.cfg
                .selector
                .select_with(self.cfg.selection_mode, probs, &mut self.rng);
        self.pending = Some(Decision {
            action,
            probs,
            rule,
            images,
            labels: Labels::NONE,
            image_labels: Vec::new(),
        });
        self.pending.as_ref().expect("just set")
    }

    /// Replaces the pending move (reference policies that choose by other means).
    pub fn override_action(&mut self, action: Action) {
        if let Some(d) = self.pending.as_mut() {
            d.action = action;
        }
    }

    /// Ends the episode: labels the decision images y = 1 (no bump) or y = 0 (bump) for
    /// the move taken, adds the decision's laser labels of the other moves, and trains the
    /// labelled heads (Algorithm 1; skipped for i = 0).
    ///
    /// # Panics
    /// If no decision is pending (call [`Navigator::first_decision`] or
    /// [`Navigator::decide`] first).
    pub fn finish_episode<L: Learner + ?Sized>(
        &mut self,
        learner: Option<&mut L>,
        bumped: bool,
    ) -> EpisodeRecord {
        let d = self
            .pending
            .take()
            .expect("finish_episode needs a pending decision");
        // The bump the move met is the truth for the move taken, whatever the laser said.
        let labels = d.labels.with(d.action, Some(!bumped));
        let report = match learner {
            Some(l) if self.episode > 0 && !d.images.is_empty() => {
                let taken = |l: Option<Labels>| l.unwrap_or(d.labels).with(d.action, Some(!bumped));
                let bs = self.cfg.batch_size;
                let groups: Vec<(Labels, &[Observation])> = if d.image_labels.is_empty() {
                    vec![(labels, &d.images[..])]
                } else {
                    d.images
                        .chunks(bs)
                        .zip(d.image_labels.chunks(bs))
                        .map(|(imgs, ls)| (taken(ls.last().copied().flatten()), imgs))
                        .collect()
                };
                Some(l.train_groups(&groups, !bumped))
            }
            _ => None,
        };
        let rec = EpisodeRecord {
            index: self.episode,
            action: d.action,
            probs: d.probs,
            rule: d.rule,
            bumped,
            labels,
            report,
        };
        self.episode += 1;
        self.bumps_in_a_row = if bumped { self.bumps_in_a_row + 1 } else { 0 };
        rec
    }

    /// Whether the robot seems trapped (`trap_bumps` bumps in a row): the world side should
    /// make a recovery turn, call [`Navigator::recovered`], then decide from new images.
    pub fn needs_recovery(&self) -> bool {
        self.cfg.trap_bumps > 0 && self.bumps_in_a_row >= self.cfg.trap_bumps
    }

    /// The recovery turn was made: count bumps afresh.
    pub fn recovered(&mut self) {
        self.bumps_in_a_row = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::Adaptation;
    use crate::preprocess::INPUT_DIM;

    /// Records what it was trained on; predicts fixed probabilities.
    struct Spy {
        trained: Vec<(Labels, usize)>,
        p: [f32; 3],
    }

    impl Learner for Spy {
        fn name(&self) -> &'static str {
            "spy"
        }
        fn train_groups(&mut self, groups: &[(Labels, &[Observation])], _: bool) -> TrainReport {
            for (labels, images) in groups {
                self.trained.push((*labels, images.len()));
            }
            TrainReport::default()
        }
        fn predict(&self, _: &[Observation]) -> [f32; 3] {
            self.p
        }
        fn layer_sizes(&self) -> Vec<usize> {
            vec![]
        }
        fn last_adaptation(&self) -> Option<Adaptation> {
            None
        }
    }

    fn obs(v: u8) -> Observation {
        Observation::from_pixels(vec![v; INPUT_DIM]).unwrap()
    }

    #[test]
    fn bad_settings_are_refused_by_name() {
        // A batch of 0 used to become 1 silently.
        let e = NavConfig {
            batch_size: 0,
            ..NavConfig::default()
        }
        .validate()
        .unwrap_err();
        assert_eq!(e, NavConfigError::ZeroBatch);
        assert!(e.to_string().starts_with("batch_size = 0"), "{e}");
        let mut c = NavConfig::default();
        (c.selection.mu1, c.selection.mu2) = (0.9, 0.5);
        let e = c.validate().unwrap_err();
        assert!(matches!(e, NavConfigError::Selection(_)), "{e:?}");
        assert_eq!(e.to_string(), "mu1 = 0.9 must not exceed mu2 = 0.5");
        let mut c = NavConfig::default();
        c.selection.mu2 = 1.5;
        assert!(c
            .validate()
            .unwrap_err()
            .to_string()
            .starts_with("mu2 = 1.5"));
        let c = NavConfig {
            batch_size: 1,
            ..NavConfig::default()
        };
        assert_eq!(Navigator::new(c.validate().unwrap(), 1).batch_size(), 1);
    }

    #[test]
    fn selection_changes_between_decisions() {
        let mut nav = Navigator::new(NavConfig::default().validate().unwrap(), 1);
        let p = [0.5, 0.6, 0.7];
        // Defaults (0.45, 0.95): three candidates, not all confident.
        assert_eq!(
            nav.decide_from(p, vec![]).rule,
            SelectionRule::LeastConfident
        );
        let strict = SelectionConfig {
            mu1: 0.65,
            mu2: 0.95,
        };
        nav.set_selection(strict).unwrap();
        assert_eq!(nav.selection(), strict);
        let d = nav.decide_from(p, vec![]);
        assert_eq!((d.rule, d.action), (SelectionRule::Single, Action::Right));
        // Refused: the old thresholds stay.
        assert!(nav
            .set_selection(SelectionConfig { mu1: 0.9, mu2: 0.5 })
            .is_err());
        assert!(nav
            .set_selection(SelectionConfig { mu1: 1.5, mu2: 2.0 })
            .is_err());
        assert_eq!(nav.selection(), strict);
        nav.set_selection(SelectionConfig { mu1: 0.0, mu2: 0.0 })
            .unwrap();
        assert_eq!(
            nav.decide_from(p, vec![]).rule,
            SelectionRule::RandomConfident
        );
    }

    #[test]
    fn algorithm1_labels_the_decision() {
        let mut nav = Navigator::new(NavConfig::default().validate().unwrap(), 1);
        let mut spy = Spy {
            trained: vec![],
            p: [0.1, 0.2, 0.8],
        };
        assert_eq!(nav.first_decision(vec![obs(1)]).action, Action::Straight);
        let r0 = nav.finish_episode(Some(&mut spy), false);
        assert!(r0.report.is_none(), "episode 0 is not trained (i > 0)");
        assert_eq!(r0.rule, SelectionRule::First);
        let d = nav.decide(&spy, vec![obs(2), obs(3)]);
        assert_eq!((d.action, d.rule), (Action::Right, SelectionRule::Single));
        let r1 = nav.finish_episode(Some(&mut spy), true);
        assert!(r1.bumped && r1.report.is_some());
        assert_eq!(r1.p_taken(), 0.8);
        // The bumped move's head is trained with y = 0 on the 2 decision images.
        assert_eq!(spy.trained, vec![(Labels::one(Action::Right, false), 2)]);
        assert_eq!(nav.episode(), 2);
        assert!(!nav.needs_recovery());
        for _ in 0..2 {
            nav.decide(&spy, vec![obs(4)]);
            nav.finish_episode(Some(&mut spy), true);
        }
        assert!(nav.needs_recovery(), "three bumps in a row");
        nav.recovered();
        assert!(!nav.needs_recovery());
    }

    fn cfg(f: impl FnOnce(&mut NavConfig)) -> ValidNavConfig {
        let mut c = NavConfig::default();
        f(&mut c);
        c.validate().unwrap()
    }

    #[test]
    fn laser_labels_join_the_bump_label_of_the_move_taken() {
        let laser = Labels([Some(true), Some(true), Some(false)]);
        for (sup, want) in [
            (Supervision::Bump, Labels::one(Action::Right, false)),
            // The move taken (R, p 0.8) bumped: its bump label wins over the laser's.
            (
                Supervision::Laser,
                Labels([Some(true), Some(true), Some(false)]),
            ),
        ] {
            let mut nav = Navigator::new(cfg(|c| c.supervision = sup), 1);
            let mut spy = Spy {
                trained: vec![],
                p: [0.1, 0.2, 0.8],
            };
            nav.first_decision(vec![obs(1)]);
            nav.finish_episode(Some(&mut spy), false);
            let d = nav.next_decision(Some(&spy), vec![obs(2)], Some(laser), vec![]);
            assert_eq!(d.decision().unwrap().action, Action::Right);
            let rec = nav.finish_episode(Some(&mut spy), true);
            assert_eq!(rec.labels, want, "{sup:?}");
            assert_eq!(spy.trained, vec![(want, 1)]);
        }
        // The laser said R was blocked but it completed: y = 1 for R.
        let mut nav = Navigator::new(cfg(|c| c.supervision = Supervision::Laser), 1);
        let mut spy = Spy {
            trained: vec![],
            p: [0.1, 0.2, 0.8],
        };
        nav.first_decision(vec![obs(1)]);
        nav.finish_episode(Some(&mut spy), false);
        nav.next_decision(Some(&spy), vec![obs(2)], Some(laser), vec![]);
        let rec = nav.finish_episode(Some(&mut spy), false);
        assert_eq!(rec.labels.get(Action::Right), Some(true));
    }

    #[test]
    fn each_batch_takes_the_laser_labels_of_its_last_image() {
        let mut nav = Navigator::new(cfg(|c| c.supervision = Supervision::Laser), 1);
        let mut spy = Spy {
            trained: vec![],
            p: [0.1, 0.8, 0.2],
        };
        nav.first_decision(vec![obs(1)]);
        nav.finish_episode(Some(&mut spy), false);
        let far = Labels([Some(true), Some(true), Some(true)]);
        let near = Labels([Some(false), Some(false), Some(true)]);
        // 7 images: a batch of 5 seen far from the wall, then 2 near it (the last unknown).
        let imgs: Vec<_> = (0..7).map(obs).collect();
        let mut per = vec![Some(far); 5];
        per.extend([Some(near), None]);
        nav.next_decision(Some(&spy), imgs, Some(near), per);
        let rec = nav.finish_episode(Some(&mut spy), false);
        // S (taken) completed: y = 1 in both batches; the others by each batch's laser,
        // the last batch's unknown label falling back to the decision's.
        assert_eq!(
            spy.trained,
            vec![
                (Labels([Some(true), Some(true), Some(true)]), 5),
                (Labels([Some(false), Some(true), Some(true)]), 2),
            ]
        );
        assert_eq!(rec.labels, Labels([Some(false), Some(true), Some(true)]));
        // Labels that do not match the images one for one are not used per image.
        nav.next_decision(
            Some(&spy),
            vec![obs(1), obs(2)],
            Some(far),
            vec![Some(near)],
        );
        spy.trained.clear();
        nav.finish_episode(Some(&mut spy), false);
        assert_eq!(spy.trained, vec![(far, 2)]);
    }

    #[test]
    fn escape_when_no_head_passes_mu1_but_not_twice() {
        let mut nav = Navigator::new(cfg(|c| c.escape = true), 1);
        let spy = Spy {
            trained: vec![],
            p: [0.1, 0.45, 0.3],
        };
        nav.first_decision(vec![obs(1)]);
        nav.finish_episode::<Spy>(None, false);
        assert_eq!(
            nav.next_decision(Some(&spy), vec![obs(2)], None, vec![]),
            Choice::Escape(std::f64::consts::PI)
        );
        assert!(nav.pending().is_none());
        assert_eq!((nav.escapes(), nav.episode()), (1, 1), "not an episode");
        // Right after an escape: eq. 5's random move.
        let c = nav.next_decision(Some(&spy), vec![obs(3)], None, vec![]);
        assert_eq!(c.decision().unwrap().rule, SelectionRule::RandomAll);
        nav.finish_episode::<Spy>(None, false);
        assert!(matches!(
            nav.next_decision(Some(&spy), vec![obs(4)], None, vec![]),
            Choice::Escape(_)
        ));
        // A candidate: no escape. Without a learner (reference policies): never.
        let ok = Spy {
            trained: vec![],
            p: [0.1, 0.5, 0.3],
        };
        let c = nav.next_decision(Some(&ok), vec![obs(5)], None, vec![]);
        assert_eq!(c.decision().unwrap().action, Action::Straight);
        nav.finish_episode::<Spy>(None, false);
        assert!(nav
            .next_decision::<Spy>(None, vec![obs(6)], None, vec![])
            .decision()
            .is_some());
        nav.finish_episode::<Spy>(None, false);
        // Escape off (the paper): a random move.
        let mut paper = Navigator::new(cfg(|_| {}), 1);
        paper.first_decision(vec![obs(1)]);
        paper.finish_episode::<Spy>(None, false);
        let c = paper.next_decision(Some(&spy), vec![obs(2)], None, vec![]);
        assert_eq!(c.decision().unwrap().rule, SelectionRule::RandomAll);
    }

    #[test]
    fn greedy_mode_takes_the_most_confident_move() {
        let mut nav = Navigator::new(cfg(|c| c.selection_mode = SelectionMode::Greedy), 1);
        let d = nav.decide_from([0.6, 0.9, 0.7], vec![]);
        assert_eq!(
            (d.action, d.rule),
            (Action::Straight, SelectionRule::MostConfident)
        );
    }

    #[test]
    fn decision_images_keep_the_later_half() {
        let frames: Vec<_> = (0..20).map(obs).collect();
        let k = decision_images(&frames, 5);
        assert_eq!(k.len(), 10);
        assert_eq!(k[0].pixels()[0], 10);
        let k = decision_images(&frames[..15], 5);
        assert_eq!(k.len(), 10, "3 batches -> the later 2");
        assert_eq!(decision_images(&frames[..3], 5).len(), 3);
    }
}
