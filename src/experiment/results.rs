//! What an experiment writes: `results.json`, `episodes.csv`, and the printed table.

use crate::nav::metrics::{mean_std, median, WindowMetrics, WINDOW};
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;

/// One episode of one run, a row of `episodes.csv`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeRow {
    /// Episode index.
    pub episode: usize,
    /// Move taken (L, S, R).
    pub action: char,
    /// p_L, p_S, p_R at the decision (NaN where the policy has none).
    pub probs: [f32; 3],
    /// Whether the move ended in a bump.
    pub bumped: bool,
    /// Adaptation taken after training (`increment`, `merge`, `pool`, or empty).
    pub adaptation: String,
    /// Hidden layer sizes after the episode.
    pub layer_sizes: Vec<usize>,
    /// Training time, ms.
    pub train_ms: f64,
    /// Prediction time, ms.
    pub predict_ms: f64,
    /// Robot pose at the end of the episode (after a reverse, the safe pose).
    pub pose: [f64; 3],
    /// How many of L, S, R ground truth said were free at the decision pose
    /// ([`super::probe::move_is_free`]); `None` where there is no ground truth (replay).
    pub free_moves: Option<u8>,
}

/// One model, one seed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunResult {
    /// `radae`, `sdae`, `lr`, `random` or `oracle`.
    pub model: String,
    /// Hidden layers (0 for LR and the reference policies).
    pub layers: usize,
    /// Seed of the run.
    pub seed: u64,
    /// L_NW per window of 25 episodes, percent.
    pub l_nw_windows: Vec<f64>,
    /// L_W per window of 25 episodes, percent.
    pub l_w_windows: Vec<f64>,
    /// Hidden layer sizes after every episode.
    pub layer_sizes: Vec<Vec<usize>>,
    /// Training time per episode, ms.
    pub train_ms: Vec<f64>,
    /// Prediction time per episode, ms.
    pub predict_ms: Vec<f64>,
    /// Ground-truth contacts of the robot with obstacles (the safety layer keeps it at 0).
    pub contacts: u64,
    /// Bumps reported by the safety layer.
    pub bumps: usize,
    /// Adaptations taken: increments, merges, pools.
    pub adaptations: AdaptationCounts,
    /// Reverses that did not end within tolerance of the safe pose.
    pub reverse_failures: usize,
    /// Recovery turns made after bumps in a row (not episodes).
    pub recoveries: usize,
    /// Escape turns (no head above mu1, with the loop's escape on; not episodes).
    #[serde(default)]
    pub escapes: usize,
    /// Escapes made where ground truth said no move was free (a real trap).
    #[serde(default)]
    pub escapes_trapped: usize,
    /// Moves (not aborted) for which the laser's corridor test at the decision pose gave a
    /// verdict on the move taken.
    #[serde(default)]
    pub laser_checked: usize,
    /// Of those, moves whose bump outcome the laser's verdict predicted: how faithful a
    /// teacher the dense labels are.
    #[serde(default)]
    pub laser_agreed: usize,
    /// Distinct 1 m x 1 m cells the robot ended an episode in, over the second half of the
    /// run: low values mean the policy circles in one free spot rather than exploring.
    pub cells_visited_last_half: usize,
    /// Wall-clock seconds the run took.
    pub wall_s: f64,
    /// The heads scored on ground-truth probes as the run went ([`super::probe`]); empty
    /// for the reference policies.
    #[serde(default)]
    pub probe: Vec<super::probe::ProbeScore>,
    /// What went wrong beside the run without stopping it (a recording that failed).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub warnings: Vec<String>,
    /// Per-episode rows (written to episodes.csv, left out of results.json).
    #[serde(skip)]
    pub rows: Vec<EpisodeRow>,
}

impl RunResult {
    /// An empty result for `model` (its depth recorded only if it has hidden layers).
    pub fn empty(model: super::config::Policy, layers: usize, seed: u64) -> Self {
        RunResult {
            model: model.name().into(),
            layers: if model.has_hidden_layers() { layers } else { 0 },
            seed,
            l_nw_windows: vec![],
            l_w_windows: vec![],
            layer_sizes: vec![],
            train_ms: vec![],
            predict_ms: vec![],
            contacts: 0,
            bumps: 0,
            adaptations: AdaptationCounts::default(),
            reverse_failures: 0,
            recoveries: 0,
            escapes: 0,
            escapes_trapped: 0,
            laser_checked: 0,
            laser_agreed: 0,
            cells_visited_last_half: 0,
            wall_s: 0.0,
            probe: vec![],
            warnings: vec![],
            rows: vec![],
        }
    }
}

/// How often each adaptation was taken in a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct AdaptationCounts {
    /// Increment(Delta) steps.
    pub increment: usize,
    /// Merge(Delta) steps.
    pub merge: usize,
    /// Pool steps.
    pub pool: usize,
}

impl AdaptationCounts {
    /// Counts the adaptation an episode's training took, if any.
    pub fn add(&mut self, a: Option<crate::learn::Adaptation>) {
        use crate::learn::Adaptation;
        match a {
            Some(Adaptation::Pool) => self.pool += 1,
            Some(Adaptation::Increment { .. }) => self.increment += 1,
            Some(Adaptation::Merge { .. }) => self.merge += 1,
            None => {}
        }
    }
}

/// Table 1's figures for one model and depth, over its seeds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SummaryRow {
    /// Model name.
    pub model: String,
    /// Hidden layers.
    pub layers: usize,
    /// Number of runs (seeds).
    pub runs: usize,
    /// Mean of L_NW over the windows of the last 250 episodes (all seeds pooled), percent.
    pub l_nw_last250_mean: f64,
    /// Standard deviation of the same windows.
    pub l_nw_last250_std: f64,
    /// Mean of L_W over the same windows, percent.
    pub l_w_last250_mean: f64,
    /// Standard deviation of L_W.
    pub l_w_last250_std: f64,
    /// Mean L_NW over episodes 100-250 (the paper's early phase), percent.
    pub l_nw_100_250_mean: f64,
    /// Median training time per episode, ms.
    pub train_ms_median: f64,
    /// Median prediction time per episode, ms.
    pub predict_ms_median: f64,
    /// Ground-truth contacts summed over the runs.
    pub contacts: u64,
    /// Mean over the runs of [`RunResult::cells_visited_last_half`].
    pub cells_visited_mean: f64,
    /// Percent of the last 250 episodes that bumped with no move free by ground truth: the
    /// bumps no policy could have avoided from where it stood (NaN without ground truth).
    #[serde(default = "nan")]
    pub trapped_bumps_last250_pct: f64,
    /// Mean over the runs of the heads' mean AUC on the ground-truth probes at the end of
    /// the run ([`super::probe`]); NaN (null) for the reference policies.
    #[serde(default = "nan")]
    pub probe_auc_final_mean: f64,
    /// `(seed, L_NW %)` of each run over the same last-250 windows, in run order: the
    /// pooled mean hides how far apart seeds land (some circle bump-free, others do not).
    #[serde(default)]
    pub l_nw_last250_by_seed: Vec<(u64, f64)>,
    /// Escape turns per run (mean).
    #[serde(default)]
    pub escapes_mean: f64,
    /// % of the escapes made where ground truth said no move was free (NaN: none).
    #[serde(default)]
    pub escapes_trapped_pct: f64,
    /// % of the moves whose bump outcome the laser's corridor test predicted.
    #[serde(default)]
    pub laser_agreement_pct: f64,
}

fn nan() -> f64 {
    f64::NAN
}

/// The whole of `results.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Results {
    /// World name.
    pub world: String,
    /// Start location index (1-based, as Table 1's two tables).
    pub start: usize,
    /// Episodes per run.
    pub episodes: usize,
    /// The navigation loop's settings every run used (eq. 5's mu1 and mu2, batch size,
    /// `trap_bumps`).
    #[serde(default)]
    pub nav: crate::nav::NavConfig,
    /// The method ([`crate::method`]): `paper` or `dense`.
    #[serde(default = "crate::method::Method::paper")]
    pub method: crate::method::Method,
    /// Training settings given on the command line over the method's.
    #[serde(default)]
    pub tuning: crate::method::Tuning,
    /// Every learner's hyperparameters as run (model name, parameters).
    #[serde(default)]
    pub learners: Vec<(String, crate::learn::config::LearnerConfig)>,
    /// Every run.
    pub runs: Vec<RunResult>,
    /// Per model and depth.
    pub summary: Vec<SummaryRow>,
}

/// Windows of the whole run (rebuilt from the stored percentages).
fn window_metrics(r: &RunResult) -> Vec<WindowMetrics> {
    r.l_nw_windows
        .iter()
        .zip(&r.l_w_windows)
        .enumerate()
        .map(|(j, (&l_nw, &l_w))| WindowMetrics {
            start: j * WINDOW,
            l_nw,
            l_w,
        })
        .collect()
}

/// 100 n / d, NaN for d = 0.
fn pct(n: usize, d: usize) -> f64 {
    if d == 0 {
        f64::NAN
    } else {
        100.0 * n as f64 / d as f64
    }
}

/// Summarises the runs per (model, layers), in the order models first appear.
pub fn summarize(runs: &[RunResult], episodes: usize) -> Vec<SummaryRow> {
    let mut keys: Vec<(String, usize)> = Vec::new();
    for r in runs {
        let k = (r.model.clone(), r.layers);
        if !keys.contains(&k) {
            keys.push(k);
        }
    }
    keys.into_iter()
        .map(|(model, layers)| {
            let sel: Vec<&RunResult> = runs
                .iter()
                .filter(|r| r.model == model && r.layers == layers)
                .collect();
            // Windows of all seeds pooled: mean +- std as in Table 1.
            let mut nw = Vec::new();
            let mut lw = Vec::new();
            let mut early = Vec::new();
            // Table 1's span: the last 250 episodes (windows starting there, and rows).
            let from = episodes.saturating_sub(250);
            let mut by_seed = Vec::new();
            for r in &sel {
                let w = window_metrics(r);
                let n0 = nw.len();
                for x in w.iter().filter(|x| x.start >= from) {
                    nw.push(x.l_nw);
                    lw.push(x.l_w);
                }
                by_seed.push((r.seed, mean_std(&nw[n0..]).0));
                for x in w.iter().filter(|x| x.start >= 100 && x.start < 250) {
                    early.push(x.l_nw);
                }
            }
            let (m_nw, s_nw) = mean_std(&nw);
            let (m_w, s_w) = mean_std(&lw);
            let train: Vec<f64> = sel
                .iter()
                .flat_map(|r| r.train_ms.iter().copied())
                .collect();
            let pred: Vec<f64> = sel
                .iter()
                .flat_map(|r| r.predict_ms.iter().copied())
                .collect();
            SummaryRow {
                model,
                layers,
                runs: sel.len(),
                l_nw_last250_mean: m_nw,
                l_nw_last250_std: s_nw,
                l_w_last250_mean: m_w,
                l_w_last250_std: s_w,
                l_nw_100_250_mean: mean_std(&early).0,
                train_ms_median: median(&train),
                predict_ms_median: median(&pred),
                contacts: sel.iter().map(|r| r.contacts).sum(),
                cells_visited_mean: sel
                    .iter()
                    .map(|r| r.cells_visited_last_half as f64)
                    .sum::<f64>()
                    / sel.len() as f64,
                trapped_bumps_last250_pct: {
                    let last: Vec<&EpisodeRow> =
                        sel.iter().flat_map(|r| r.rows.iter().skip(from)).collect();
                    if last.is_empty() || last.iter().any(|e| e.free_moves.is_none()) {
                        f64::NAN
                    } else {
                        let n = last
                            .iter()
                            .filter(|e| e.bumped && e.free_moves == Some(0))
                            .count();
                        100.0 * n as f64 / last.len() as f64
                    }
                },
                probe_auc_final_mean: {
                    let v: Vec<f64> = sel
                        .iter()
                        .filter_map(|r| r.probe.last().map(|p| p.mean_auc()))
                        .collect();
                    if v.is_empty() {
                        f64::NAN
                    } else {
                        mean_std(&v).0
                    }
                },
                l_nw_last250_by_seed: by_seed,
                escapes_mean: sel.iter().map(|r| r.escapes as f64).sum::<f64>() / sel.len() as f64,
                escapes_trapped_pct: pct(
                    sel.iter().map(|r| r.escapes_trapped).sum(),
                    sel.iter().map(|r| r.escapes).sum(),
                ),
                laser_agreement_pct: pct(
                    sel.iter().map(|r| r.laser_agreed).sum(),
                    sel.iter().map(|r| r.laser_checked).sum(),
                ),
            }
        })
        .collect()
}

/// The paper's Table 1 row for RA-DAE with `layers` hidden layers at start location
/// `start`: (L_NW mean, std, L_W mean, std, training seconds).
pub fn paper_row(layers: usize, start: usize) -> Option<(f64, f64, f64, f64, f64)> {
    match (layers, start) {
        (1, 1) => Some((27.6, 6.38, 16.78, 4.44, 0.307)),
        (3, 1) => Some((21.6, 5.64, 15.09, 3.44, 0.497)),
        (1, 2) => Some((31.0, 11.40, 17.11, 4.91, 0.326)),
        (3, 2) => Some((26.6, 10.54, 15.64, 4.61, 0.441)),
        _ => None,
    }
}

/// RA-DAE under `--method paper` as last measured on this project's 2-core machine, for
/// the table of a run of either method: 5 seeds (1-5) x 500 episodes, `radae-nav
/// experiment --method paper --world W [--layers 1] [--start 2]` (README, Results,
/// "`--method paper`", where every column is explained). Re-measure and update both
/// together.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeasuredRow {
    /// World.
    pub world: &'static str,
    /// Start location (1-based).
    pub start: usize,
    /// Hidden layers.
    pub layers: usize,
    /// L_NW over the last 250 episodes' windows: mean, std (%).
    pub l_nw: (f64, f64),
    /// L_W over the same windows: mean, std (%).
    pub l_w: (f64, f64),
    /// L_NW over episodes 100-250 (%).
    pub l_nw_100_250: f64,
    /// Median training ms per episode.
    pub train_ms: f64,
    /// Distinct 1 m cells visited in a run's second half (mean over seeds).
    pub cells: f64,
    /// The heads' mean probe AUC at the end.
    pub auc: f64,
    /// % of the last 250 episodes that bumped with no move free.
    pub trapped: f64,
}

/// The measured `paper` rows of RA-DAE ([`MeasuredRow`]; README, Results).
pub const PAPER_METHOD_MEASURED: [MeasuredRow; 6] = [
    MeasuredRow {
        world: "indoor",
        start: 1,
        layers: 3,
        l_nw: (28.0, 21.9),
        l_w: (11.2, 8.9),
        l_nw_100_250: 31.3,
        train_ms: 35.9,
        cells: 48.4,
        auc: 0.57,
        trapped: 15.3,
    },
    MeasuredRow {
        world: "indoor",
        start: 1,
        layers: 1,
        l_nw: (38.3, 13.4),
        l_w: (16.1, 7.6),
        l_nw_100_250: 43.7,
        train_ms: 26.5,
        cells: 64.0,
        auc: 0.56,
        trapped: 16.6,
    },
    MeasuredRow {
        world: "indoor",
        start: 2,
        layers: 3,
        l_nw: (21.4, 16.5),
        l_w: (5.7, 8.6),
        l_nw_100_250: 30.5,
        train_ms: 22.3,
        cells: 35.8,
        auc: 0.55,
        trapped: 15.1,
    },
    MeasuredRow {
        world: "indoor",
        start: 2,
        layers: 1,
        l_nw: (31.8, 12.9),
        l_w: (12.5, 8.8),
        l_nw_100_250: 32.4,
        train_ms: 32.1,
        cells: 46.4,
        auc: 0.54,
        trapped: 20.6,
    },
    MeasuredRow {
        world: "office",
        start: 1,
        layers: 3,
        l_nw: (30.4, 8.0),
        l_w: (4.0, 4.9),
        l_nw_100_250: 31.6,
        train_ms: 20.5,
        cells: 22.6,
        auc: 0.78,
        trapped: 26.3,
    },
    MeasuredRow {
        world: "outdoor",
        start: 1,
        layers: 3,
        l_nw: (12.6, 19.4),
        l_w: (4.9, 7.1),
        l_nw_100_250: 12.1,
        train_ms: 23.5,
        cells: 29.2,
        auc: 0.55,
        trapped: 5.0,
    },
];

/// The printed table: like the paper's Table 1, with the paper's RA-DAE figures beside and
/// RA-DAE's last measured `--method paper` row ([`PAPER_METHOD_MEASURED`]).
pub fn table(res: &Results) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "--method {}: world {} start {}, {} episodes; L_NW and L_W: mean +- std over the windows of the last 250 episodes",
        res.method, res.world, res.start, res.episodes
    );
    write_settings(&mut s, res);
    write_rows(&mut s, res);
    write_notes(&mut s, res);
    write_paper_rows(&mut s, res);
    write_measured_paper_method(&mut s, res);
    s
}

/// The method, its navigation settings and each learner's hyperparameters.
fn write_settings(s: &mut String, res: &Results) {
    let n = &res.nav;
    let _ = writeln!(
        s,
        "method {}{}: supervision {}, escape {}, selection {}, mu1 {} mu2 {} batch {} trap_bumps {}",
        res.method,
        if res.nav != res.method.nav() || res.tuning != Default::default() {
            " with overrides"
        } else {
            ""
        },
        n.supervision.name(),
        if n.escape { "on" } else { "off" },
        n.selection_mode.name(),
        n.selection.mu1,
        n.selection.mu2,
        n.batch_size,
        n.trap_bumps
    );
    for (m, p) in &res.learners {
        let _ = writeln!(
            s,
            "  {m}: hidden {}{}, learning rate {}, lambda {:.3e}, denoise steps {}, V2 {}, size cost {}, iterations {}, pool {} x B_{}, fine-tune {}, replay {} x {} images at {}",
            slashed(&p.hidden),
            if p.kind == crate::learn::config::ModelKind::Radae {
                format!(" (cap {})", p.max_layer)
            } else {
                String::new()
            },
            p.learning_rate,
            p.lambda,
            p.denoise_steps,
            p.controller.v2,
            p.controller.size_cost,
            p.iterations,
            p.pool_batches,
            p.pool_source.name(),
            p.finetune_batches,
            p.replay_steps,
            p.replay_images,
            p.replay_rate.unwrap_or(p.learning_rate)
        );
    }
}

/// Layer sizes as `64/48/32` (empty without hidden layers).
fn slashed(sizes: &[usize]) -> String {
    sizes
        .iter()
        .map(|h| h.to_string())
        .collect::<Vec<_>>()
        .join("/")
}

/// The header and one row per model of the summary.
fn write_rows(s: &mut String, res: &Results) {
    let _ = writeln!(
        s,
        "{:<8} {:>6} {:>4} {:>16} {:>16} {:>10} {:>11} {:>10} {:>8} {:>6} {:>5} {:>7}",
        "model",
        "layers",
        "runs",
        "L_NW %",
        "L_W %",
        "L_NW 100-250",
        "train ms",
        "predict ms",
        "contacts",
        "cells",
        "AUC",
        "trapped"
    );
    for r in &res.summary {
        let _ = writeln!(
            s,
            "{:<8} {:>6} {:>4} {:>7.1} +- {:>5.2} {:>7.2} +- {:>5.2} {:>12.1} {:>11.2} {:>10.3} {:>8} {:>6.1} {:>5} {:>7}",
            r.model,
            r.layers,
            r.runs,
            r.l_nw_last250_mean,
            r.l_nw_last250_std,
            r.l_w_last250_mean,
            r.l_w_last250_std,
            r.l_nw_100_250_mean,
            r.train_ms_median,
            r.predict_ms_median,
            r.contacts,
            r.cells_visited_mean,
            if r.probe_auc_final_mean.is_finite() {
                format!("{:.2}", r.probe_auc_final_mean)
            } else {
                "-".into()
            },
            if r.trapped_bumps_last250_pct.is_finite() {
                format!("{:.1}", r.trapped_bumps_last250_pct)
            } else {
                "-".into()
            }
        );
    }
}

/// Per-seed L_NW, escapes, the laser labels' agreement, and what the columns mean.
fn write_notes(s: &mut String, res: &Results) {
    for r in res.summary.iter().filter(|r| r.runs > 1) {
        let seeds: Vec<String> = r
            .l_nw_last250_by_seed
            .iter()
            .map(|(seed, v)| format!("{seed}: {v:.1}"))
            .collect();
        if !seeds.is_empty() {
            // Reference policies and LR have no hidden layers to name.
            let name = match r.layers {
                0 => r.model.clone(),
                n => format!("{} ({n})", r.model),
            };
            let _ = writeln!(s, "L_NW % by seed, {name}: {}", seeds.join(", "));
        }
    }
    for r in res.summary.iter().filter(|r| r.escapes_mean > 0.0) {
        let _ = writeln!(
            s,
            "escapes, {}: {:.1} per run, {:.0} % where no move was free",
            r.model, r.escapes_mean, r.escapes_trapped_pct
        );
    }
    if let Some(r) = res
        .summary
        .iter()
        .find(|r| r.laser_agreement_pct.is_finite() && res.nav.supervision.name() == "laser")
    {
        let _ = writeln!(
            s,
            "laser labels: the corridor test predicted the bump outcome of {:.1} % of the moves ({})",
            r.laser_agreement_pct, r.model
        );
    }
    let _ = writeln!(
        s,
        "cells: distinct 1 m cells visited in the second half of a run (exploration); AUC: the\n\
         heads' mean area under the ROC curve on ground-truth probe poses at the end (0.5 = chance);\n\
         trapped: % of the last 250 episodes that bumped with no move free (no policy avoids them)"
    );
}

/// The paper's RA-DAE rows for this start, in the table's columns.
fn write_paper_rows(s: &mut String, res: &Results) {
    let _ = writeln!(s, "paper (RA-DAE, MORSE simulation, start {}):", res.start);
    for layers in [1, 3] {
        if let Some((a, b, c, d, t)) = paper_row(layers, res.start) {
            let _ =
                writeln!(
                s,
                "{:<8} {:>6} {:>4} {:>7.1} +- {:>5.2} {:>7.2} +- {:>5.2} {:>12} {:>11.0} {:>10}",
                "paper", layers, "", a, b, c, d, "", t * 1000.0, ""
            );
        }
    }
}

/// RA-DAE's last measured `--method paper` rows for this world and start, if measured.
fn write_measured_paper_method(s: &mut String, res: &Results) {
    let rows: Vec<&MeasuredRow> = PAPER_METHOD_MEASURED
        .iter()
        .filter(|m| m.world == res.world && m.start == res.start)
        .collect();
    if rows.is_empty() {
        return;
    }
    let _ = writeln!(
        s,
        "--method paper, RA-DAE, as last measured here (5 seeds x 500 episodes; README, Results):"
    );
    for m in rows {
        let _ = writeln!(
            s,
            "{:<8} {:>6} {:>4} {:>7.1} +- {:>5.2} {:>7.2} +- {:>5.2} {:>12.1} {:>11.2} {:>10} {:>8} {:>6.1} {:>5.2} {:>7.1}",
            "radae", m.layers, 5, m.l_nw.0, m.l_nw.1, m.l_w.0, m.l_w.1, m.l_nw_100_250,
            m.train_ms, "", 0, m.cells, m.auc, m.trapped
        );
    }
}

/// `episodes.csv`: one row per episode of every run.
pub fn episodes_csv(res: &Results) -> String {
    let mut s = String::from(
        "model,layers,seed,episode,action,p_l,p_s,p_r,bumped,adaptation,layer_sizes,train_ms,predict_ms,x,y,theta,free_moves\n",
    );
    for r in &res.runs {
        for e in &r.rows {
            let _ = writeln!(
                s,
                "{},{},{},{},{},{},{},{},{},{},{},{:.4},{:.4},{:.3},{:.3},{:.4},{}",
                r.model,
                r.layers,
                r.seed,
                e.episode,
                e.action,
                e.probs[0],
                e.probs[1],
                e.probs[2],
                e.bumped as u8,
                e.adaptation,
                slashed(&e.layer_sizes),
                e.train_ms,
                e.predict_ms,
                e.pose[0],
                e.pose[1],
                e.pose[2],
                e.free_moves.map_or(String::new(), |n| n.to_string())
            );
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(model: &str, seed: u64, nw: Vec<f64>) -> RunResult {
        let kind: super::super::config::Policy = model.parse().unwrap();
        RunResult {
            l_w_windows: nw.iter().map(|x| x / 2.0).collect(),
            l_nw_windows: nw,
            train_ms: vec![1.0, 2.0, 3.0],
            predict_ms: vec![0.1],
            ..RunResult::empty(kind, 3, seed)
        }
    }

    #[test]
    fn summary_pools_the_last_windows_of_all_seeds() {
        // 20 windows = 500 episodes; the last 10 windows of each seed count.
        let a: Vec<f64> = (0..20).map(|j| if j >= 10 { 20.0 } else { 80.0 }).collect();
        let b: Vec<f64> = (0..20).map(|j| if j >= 10 { 40.0 } else { 80.0 }).collect();
        let s = summarize(&[run("radae", 1, a), run("radae", 2, b)], 500);
        assert_eq!(s.len(), 1);
        assert_eq!(s[0].runs, 2);
        assert!((s[0].l_nw_last250_mean - 30.0).abs() < 1e-12);
        assert!((s[0].l_nw_last250_std - 10.0).abs() < 1e-12);
        assert!((s[0].l_w_last250_mean - 15.0).abs() < 1e-12);
        // Windows starting at 100..250 are windows 4..9: all 80.
        assert_eq!(s[0].l_nw_100_250_mean, 80.0);
        assert_eq!(s[0].train_ms_median, 2.0);
        let res = Results {
            nav: Default::default(),
            method: Default::default(),
            tuning: Default::default(),
            learners: vec![],
            world: "indoor".into(),
            start: 1,
            episodes: 500,
            runs: vec![],
            summary: s,
        };
        assert_eq!(
            res.summary[0].l_nw_last250_by_seed,
            vec![(1, 20.0), (2, 40.0)]
        );
        let t = table(&res);
        assert!(t.contains("radae") && t.contains("21.6"), "{t}");
        assert!(
            t.contains("L_NW % by seed, radae (3): 1: 20.0, 2: 40.0"),
            "{t}"
        );
    }

    fn row(episode: usize, bumped: bool, free_moves: Option<u8>) -> EpisodeRow {
        EpisodeRow {
            episode,
            action: 'S',
            probs: [f32::NAN; 3],
            bumped,
            adaptation: String::new(),
            layer_sizes: vec![],
            train_ms: 0.0,
            predict_ms: 0.0,
            pose: [0.0; 3],
            free_moves,
        }
    }

    #[test]
    fn trapped_counts_bumps_with_no_free_move_in_the_last_250_episodes() {
        // 300 episodes: the first 50 do not count. Of the last 250, episodes 50..60 bumped
        // with no free move (10), 60..70 bumped with a free one (not trapped), 70..80 had no
        // free move and did not bump (not a bump). 10 / 250 = 4 %.
        let rows: Vec<EpisodeRow> = (0..300)
            .map(|i| match i {
                0..50 => row(i, true, Some(0)),
                50..60 => row(i, true, Some(0)),
                60..70 => row(i, true, Some(2)),
                70..80 => row(i, false, Some(0)),
                _ => row(i, false, Some(3)),
            })
            .collect();
        let mut r = run("oracle", 1, vec![0.0; 12]);
        r.rows = rows.clone();
        let s = summarize(&[r], 300);
        assert!(
            (s[0].trapped_bumps_last250_pct - 4.0).abs() < 1e-12,
            "{s:?}"
        );
        // Without ground truth (replay) the figure is unknown, not zero.
        let mut r = run("radae", 1, vec![0.0; 12]);
        r.rows = rows
            .into_iter()
            .map(|e| EpisodeRow {
                free_moves: None,
                ..e
            })
            .collect();
        assert!(summarize(&[r], 300)[0].trapped_bumps_last250_pct.is_nan());
        // The CSV carries the count, empty where unknown.
        let csv = episodes_csv(&Results {
            nav: Default::default(),
            method: Default::default(),
            tuning: Default::default(),
            learners: vec![],
            world: "w".into(),
            start: 1,
            episodes: 1,
            runs: vec![RunResult {
                rows: vec![row(0, true, Some(0)), row(1, false, None)],
                ..run("oracle", 1, vec![])
            }],
            summary: vec![],
        });
        let lines: Vec<&str> = csv.lines().collect();
        assert!(lines[0].ends_with(",free_moves"), "{}", lines[0]);
        assert!(lines[1].ends_with(",0") && lines[2].ends_with(','), "{csv}");
    }
}
