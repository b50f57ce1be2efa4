//! An experiment split over processes or machines: `radae-nav experiment ... --shard I/N`
//! runs only its share of the (model, seed) runs and writes a partial output directory;
//! `radae-nav merge OUT PART...` assembles the files the whole experiment writes.
//!
//! A run depends only on its own spec (world, start, model, depth, seed, episodes, method:
//! [`super::runner::RunSpec`]), never on the runs beside it, so the runs of every shard
//! together are the runs of the experiment in one process, and the merged files equal its
//! files but for the timings. Run `i` of [`super::runner::specs`]' order (models in
//! `--models` order, seeds within) belongs to shard `i mod N + 1`, which spreads the
//! slow learners over the shards. Any batch engine can start the shards (a Slurm array,
//! GNU parallel, Kubernetes Jobs: README, "Experiments on many machines"); nothing here
//! schedules.
//!
//! A partial directory holds [`PART_FILE`] (the settings, the world, and its runs in full,
//! each episode's row included: YAML, so NaN probabilities and every float round-trip
//! exactly), and whatever its runs drew themselves: the first seed's RA-DAE figures
//! (filters_layerN.png, classifications.png) and a `--record` bag. Merge copies those.

use super::config::ExperimentConfig;
use super::results::{EpisodeRow, RunResult};
use crate::fsutil::write_atomic;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::path::{Path, PathBuf};
use std::str::FromStr;

/// The file of a partial output directory.
pub const PART_FILE: &str = "part.yaml";
/// The format of [`PART_FILE`]; merge refuses another.
const PART_VERSION: u32 = 1;

/// `--shard I/N`: the I-th of N shares of an experiment's runs (1 <= I <= N).
///
/// ```
/// use radae_nav::experiment::shard::Shard;
/// let s: Shard = "2/3".parse().unwrap();
/// assert!(s.owns(1) && s.owns(4) && !s.owns(0));
/// assert!("0/3".parse::<Shard>().is_err() && "4/3".parse::<Shard>().is_err());
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// I, 1-based.
    pub index: usize,
    /// N.
    pub count: usize,
}

impl Shard {
    /// Whether run `run` (0-based, in [`super::runner::specs`]' order) is this shard's.
    pub fn owns(&self, run: usize) -> bool {
        run % self.count == self.index - 1
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl FromStr for Shard {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || format!("--shard {s:?}: expected I/N with 1 <= I <= N (e.g. 2/8)");
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let index: usize = i.trim().parse().map_err(|_| bad())?;
        let count: usize = n.trim().parse().map_err(|_| bad())?;
        if index == 0 || index > count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }
}

/// One episode as a part keeps it: [`EpisodeRow`] with the probabilities widened to f64,
/// which YAML reads back exactly (an f32 would be read through f64 and rounded twice).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct PartRow {
    episode: usize,
    action: char,
    probs: [f64; 3],
    bumped: bool,
    adaptation: String,
    layer_sizes: Vec<usize>,
    train_ms: f64,
    predict_ms: f64,
    pose: [f64; 3],
    free_moves: Option<u8>,
}

impl From<&EpisodeRow> for PartRow {
    fn from(e: &EpisodeRow) -> Self {
        PartRow {
            episode: e.episode,
            action: e.action,
            probs: e.probs.map(f64::from),
            bumped: e.bumped,
            adaptation: e.adaptation.clone(),
            layer_sizes: e.layer_sizes.clone(),
            train_ms: e.train_ms,
            predict_ms: e.predict_ms,
            pose: e.pose,
            free_moves: e.free_moves,
        }
    }
}

impl From<PartRow> for EpisodeRow {
    fn from(e: PartRow) -> Self {
        EpisodeRow {
            episode: e.episode,
            action: e.action,
            // Exact: every value was an f32.
            probs: e.probs.map(|p| p as f32),
            bumped: e.bumped,
            adaptation: e.adaptation,
            layer_sizes: e.layer_sizes,
            train_ms: e.train_ms,
            predict_ms: e.predict_ms,
            pose: e.pose,
            free_moves: e.free_moves,
        }
    }
}

/// One run of a part: its place among the experiment's runs, its result and its rows.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct PartRun {
    index: usize,
    result: RunResult,
    rows: Vec<PartRow>,
}

/// The contents of [`PART_FILE`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Part {
    version: u32,
    shard: Shard,
    /// The experiment's settings (`jobs` set to 0: it changes no result).
    config: ExperimentConfig,
    /// The world's map (JSON), so that merge draws the trajectories on any machine.
    world: String,
    /// Runs of the whole experiment.
    total_runs: usize,
    runs: Vec<PartRun>,
}

/// The settings as a part records them: without the thread count.
fn comparable(cfg: &ExperimentConfig) -> ExperimentConfig {
    ExperimentConfig {
        jobs: 0,
        ..cfg.clone()
    }
}

/// Writes `out/part.yaml` for `shard`'s `runs` (those [`Shard::owns`], in order) of an
/// experiment of `total_runs` runs.
pub fn write_part(
    out: &Path,
    cfg: &ExperimentConfig,
    world: &crate::sim::World,
    shard: Shard,
    total_runs: usize,
    runs: &[RunResult],
) -> Result<PathBuf, String> {
    let indices = (0..total_runs).filter(|&i| shard.owns(i));
    let part = Part {
        version: PART_VERSION,
        shard,
        config: comparable(cfg),
        world: world.to_json(),
        total_runs,
        runs: indices
            .zip(runs)
            .map(|(index, r)| PartRun {
                index,
                result: r.clone(),
                rows: r.rows.iter().map(PartRow::from).collect(),
            })
            .collect(),
    };
    let text = serde_yaml_ng::to_string(&part).map_err(|e| e.to_string())?;
    let path = out.join(PART_FILE);
    std::fs::create_dir_all(out)
        .and_then(|()| write_atomic(&path, text.as_bytes()))
        .map_err(|e| format!("writing {}: {e}", path.display()))?;
    Ok(path)
}

/// Parts read back: the experiment's settings, its world and every run, in order.
#[derive(Debug)]
pub struct Assembled {
    /// The experiment's settings (as the parts recorded them).
    pub config: ExperimentConfig,
    /// The world.
    pub world: crate::sim::World,
    /// Every run of the experiment, in [`super::runner::specs`]' order, rows included.
    pub runs: Vec<RunResult>,
}

fn read_part(dir: &Path) -> Result<Part, String> {
    let path = dir.join(PART_FILE);
    let text = std::fs::read_to_string(&path).map_err(|e| {
        format!(
            "{}: {e} (not the output of `radae-nav experiment --shard I/N`?)",
            path.display()
        )
    })?;
    let part: Part =
        serde_yaml_ng::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
    if part.version != PART_VERSION {
        return Err(format!(
            "{}: format {} (this radae-nav reads {PART_VERSION})",
            path.display(),
            part.version
        ));
    }
    Ok(part)
}

/// Reads the partial directories `parts` and checks that they are the N shards of one
/// experiment, each once.
pub fn assemble(parts: &[PathBuf]) -> Result<Assembled, String> {
    let Some(first_dir) = parts.first() else {
        return Err("merge: no partial directory given".into());
    };
    let first = read_part(first_dir)?;
    let n = first.shard.count;
    let mut seen: Vec<Option<&Path>> = vec![None; n];
    let mut runs: Vec<Option<RunResult>> = vec![None; first.total_runs];
    let mut rest = Vec::new();
    for dir in &parts[1..] {
        rest.push((dir, read_part(dir)?));
    }
    for (dir, part) in std::iter::once((first_dir, first.clone())).chain(rest) {
        let what = dir.display();
        if part.config != first.config || part.world != first.world {
            return Err(format!(
                "{what}: another experiment than {} (its settings or world differ)",
                first_dir.display()
            ));
        }
        if part.shard.count != n || part.total_runs != first.total_runs {
            return Err(format!(
                "{what}: shard {} of another split than {} (shard {})",
                part.shard,
                first_dir.display(),
                first.shard
            ));
        }
        let slot = &mut seen[part.shard.index - 1];
        if let Some(other) = slot {
            return Err(format!(
                "{what}: shard {} given twice (also {})",
                part.shard,
                other.display()
            ));
        }
        *slot = Some(dir.as_path());
        for r in part.runs {
            if r.index >= runs.len() || !part.shard.owns(r.index) {
                return Err(format!(
                    "{what}: run {} is not shard {}'s",
                    r.index, part.shard
                ));
            }
            let mut result = r.result;
            result.rows = r.rows.into_iter().map(EpisodeRow::from).collect();
            runs[r.index] = Some(result);
        }
    }
    let missing: Vec<String> = (1..=n)
        .filter(|i| seen[i - 1].is_none())
        .map(|i| format!("{i}/{n}"))
        .collect();
    if !missing.is_empty() {
        return Err(format!("merge: missing shard {}", missing.join(", ")));
    }
    let runs = runs
        .into_iter()
        .enumerate()
        .map(|(i, r)| r.ok_or_else(|| format!("merge: run {i} is in no part")))
        .collect::<Result<Vec<_>, _>>()?;
    let world = crate::sim::World::from_json_str(&first.world).map_err(|e| e.to_string())?;
    Ok(Assembled {
        config: first.config,
        world,
        runs,
    })
}

/// Copies what the parts' runs drew or recorded themselves (filters_layerN.png,
/// classifications.png, `bag_*` directories) into `out`.
pub fn copy_run_files(parts: &[PathBuf], out: &Path) -> std::io::Result<Vec<PathBuf>> {
    let mut copied = Vec::new();
    let out_real = std::fs::canonicalize(out)?;
    for dir in parts {
        if std::fs::canonicalize(dir)? == out_real {
            continue;
        }
        for e in std::fs::read_dir(dir)? {
            let e = e?;
            let name = e.file_name();
            let s = name.to_string_lossy();
            let figure = (s.starts_with("filters_layer") && s.ends_with(".png"))
                || s == super::classifications::FILE_NAME;
            let bag = s.starts_with("bag_") && e.file_type()?.is_dir();
            if figure {
                std::fs::copy(e.path(), out.join(&name))?;
            } else if bag {
                copy_dir(&e.path(), &out.join(&name))?;
            } else {
                continue;
            }
            copied.push(out.join(&name));
        }
    }
    Ok(copied)
}

fn copy_dir(from: &Path, to: &Path) -> std::io::Result<()> {
    std::fs::create_dir_all(to)?;
    for e in std::fs::read_dir(from)? {
        let e = e?;
        if e.file_type()?.is_dir() {
            copy_dir(&e.path(), &to.join(e.file_name()))?;
        } else {
            std::fs::copy(e.path(), to.join(e.file_name()))?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_split_the_runs_once_each() {
        let shards: Vec<Shard> = ["1/3", "2/3", "3/3"]
            .iter()
            .map(|s| s.parse().unwrap())
            .collect();
        for run in 0..10 {
            assert_eq!(shards.iter().filter(|s| s.owns(run)).count(), 1, "{run}");
        }
        for bad in ["", "1", "a/3", "1/0", "0/1", "3/2", "1/x"] {
            assert!(bad.parse::<Shard>().is_err(), "{bad:?}");
        }
        assert_eq!(" 2 / 4".parse::<Shard>().unwrap().to_string(), "2/4");
    }

    #[test]
    fn a_row_survives_the_part_file_bit_for_bit() {
        let row = EpisodeRow {
            episode: 3,
            action: 'L',
            probs: [0.1 + f32::EPSILON, f32::NAN, 1.0 / 3.0],
            bumped: true,
            adaptation: "merge".into(),
            layer_sizes: vec![64, 48, 32],
            train_ms: 1.0 / 7.0,
            predict_ms: 0.25,
            pose: [f64::NAN, -1.0 / 3.0, 1e-300],
            free_moves: None,
        };
        let text = serde_yaml_ng::to_string(&PartRow::from(&row)).unwrap();
        let back: EpisodeRow = serde_yaml_ng::from_str::<PartRow>(&text).unwrap().into();
        assert_eq!(back.probs[0].to_bits(), row.probs[0].to_bits());
        assert!(back.probs[1].is_nan() && back.pose[0].is_nan());
        assert_eq!(back.probs[2].to_bits(), row.probs[2].to_bits());
        assert_eq!(
            (back.train_ms, back.pose[1], back.pose[2]),
            (row.train_ms, row.pose[1], row.pose[2])
        );
        assert_eq!((back.action, back.free_moves), ('L', None));
    }
}
