//! Writes an experiment's results: results.json, episodes.csv and the PNG figures.

use super::plots::{
    color_name, line_chart, map_panels, Chart, MapOutline, MapPanel, Series, Track,
};
use super::results::{episodes_csv, Results, RunResult};
use crate::fsutil::write_atomic;
use crate::sim::World;
use std::io;
use std::ops::Range;
use std::path::Path;

/// Mean over the runs of `(model, layers)` of a per-window series.
fn mean_windows(runs: &[&RunResult], f: impl Fn(&RunResult) -> &Vec<f64>) -> Vec<f64> {
    let n = runs.iter().map(|r| f(r).len()).min().unwrap_or(0);
    (0..n)
        .map(|j| runs.iter().map(|r| f(r)[j]).sum::<f64>() / runs.len() as f64)
        .collect()
}

fn groups(res: &Results) -> Vec<(String, Vec<&RunResult>)> {
    let mut g: Vec<(String, Vec<&RunResult>)> = Vec::new();
    for r in &res.runs {
        let key = if r.layers > 0 {
            format!("{}-{}", r.model, r.layers)
        } else {
            r.model.clone()
        };
        match g.iter_mut().find(|(k, _)| *k == key) {
            Some((_, v)) => v.push(r),
            None => g.push((key, vec![r])),
        }
    }
    g
}

/// Writes everything into `dir` (created if needed), each file atomically.
pub fn write_all(dir: &Path, res: &Results) -> io::Result<()> {
    std::fs::create_dir_all(dir)?;
    let json = serde_json::to_vec_pretty(res).map_err(io::Error::other)?;
    write_atomic(&dir.join("results.json"), &json)?;
    write_atomic(&dir.join("episodes.csv"), episodes_csv(res).as_bytes())?;
    let groups = groups(res);
    let w = crate::nav::metrics::WINDOW as f64;

    // Collisions: L_NW per window (x at the window's end), mean over seeds.
    let series: Vec<Series> = groups
        .iter()
        .enumerate()
        .map(|(i, (k, runs))| Series {
            label: format!("{k} L_NW"),
            points: mean_windows(runs, |r| &r.l_nw_windows)
                .into_iter()
                .enumerate()
                .map(|(j, y)| ((j as f64 + 1.0) * w, y))
                .collect(),
            color: i,
            dashed: false,
        })
        .collect();
    line_chart(
        &dir.join("collisions.png"),
        &Chart {
            title: &format!(
                "Collisions per 25 episodes, {} (mean over seeds)",
                res.world
            ),
            x_label: "episode",
            y_label: "L_NW (% of episodes that bumped)",
        },
        &series,
    )?;

    // Growth: neurons per hidden layer per episode, first seed of each adaptive model.
    let mut growth = Vec::new();
    for (i, (k, runs)) in groups.iter().enumerate() {
        let r = runs[0];
        let layers = r.layer_sizes.iter().map(|s| s.len()).max().unwrap_or(0);
        for l in 0..layers {
            growth.push(Series {
                label: format!("{k} layer {} (seed {})", l + 1, r.seed),
                points: r
                    .layer_sizes
                    .iter()
                    .enumerate()
                    .filter_map(|(e, s)| s.get(l).map(|&n| (e as f64, n as f64)))
                    .collect(),
                color: i * 3 + l,
                dashed: l > 0,
            });
        }
    }
    line_chart(
        &dir.join("growth.png"),
        &Chart {
            title: "Network size per hidden layer",
            x_label: "episode",
            y_label: "neurons",
        },
        &growth,
    )?;

    // Time: training and prediction ms per episode, mean over seeds, smoothed per window.
    let mut time = Vec::new();
    for (i, (k, runs)) in groups.iter().enumerate() {
        if matches!(runs[0].model.as_str(), "random" | "oracle") {
            continue; // reference policies do no learning work
        }
        for (what, dashed) in [("train", false), ("predict", true)] {
            let pick = |r: &RunResult| -> Vec<f64> {
                let v = if what == "train" {
                    &r.train_ms
                } else {
                    &r.predict_ms
                };
                v.chunks(crate::nav::metrics::WINDOW)
                    .map(|c| c.iter().sum::<f64>() / c.len() as f64)
                    .collect()
            };
            let per: Vec<Vec<f64>> = runs.iter().map(|r| pick(r)).collect();
            let n = per.iter().map(|v| v.len()).min().unwrap_or(0);
            time.push(Series {
                label: format!("{k} {what} ms"),
                points: (0..n)
                    .map(|j| {
                        (
                            (j as f64 + 0.5) * w,
                            per.iter().map(|v| v[j]).sum::<f64>() / per.len() as f64,
                        )
                    })
                    .collect(),
                color: i,
                dashed,
            });
        }
    }
    line_chart(
        &dir.join("time.png"),
        &Chart {
            title: "Training and prediction time per episode (mean per 25 episodes)",
            x_label: "episode",
            y_label: "milliseconds",
        },
        &time,
    )?;
    Ok(())
}

/// The world's walls and obstacles as [`map_panels`] draws them.
pub fn outline(world: &World) -> MapOutline {
    MapOutline {
        segments: world
            .segments
            .iter()
            .map(|s| ((s.a.x, s.a.y), (s.b.x, s.b.y)))
            .collect(),
        circles: world
            .circles
            .iter()
            .map(|c| ((c.c.x, c.c.y), c.r))
            .collect(),
    }
}

/// The early and late stretches of episodes trajectories.png draws for a run of `n`:
/// the paper's figure compares episodes 50-100 with 350-400 of 400, so `span` =
/// min(50, n / 4) episodes from episode `span` on, and the last `span`.
pub fn trajectory_windows(n: usize) -> (Range<usize>, Range<usize>) {
    if n == 0 {
        return (0..0, 0..0);
    }
    let span = (n / 4).clamp(1, 50);
    (span..(2 * span).min(n), n.saturating_sub(span)..n)
}

/// Palette colours of trajectories.png's early and late tracks.
const EARLY_COLOR: usize = 0;
const LATE_COLOR: usize = 2;

/// Writes trajectories.png into `dir`: for the first seed of every policy, the robot's
/// path over the map in an early and a late stretch ([`trajectory_windows`]), the poses it
/// bumped from as crosses (the paper's trajectory figure). Runs without poses (a replay)
/// are left out; with none, no file is written.
pub fn write_trajectories(dir: &Path, res: &Results, world: &World) -> io::Result<()> {
    let (early, late) = trajectory_windows(res.episodes);
    let mut panels = Vec::new();
    for (k, runs) in groups(res) {
        let r = runs[0];
        if r.rows.iter().all(|row| !row.pose[0].is_finite()) {
            continue;
        }
        let mut tracks = Vec::new();
        let mut counts = Vec::new();
        for (w, color) in [(&early, EARLY_COLOR), (&late, LATE_COLOR)] {
            // From the pose the window's first move started at: the previous episode's end.
            let from = w.start.saturating_sub(1);
            let rows = r.rows.get(from..w.end.min(r.rows.len())).unwrap_or(&[]);
            let bumps: Vec<(f64, f64)> = rows
                .iter()
                .filter(|row| row.bumped && row.episode >= w.start)
                .map(|row| (row.pose[0], row.pose[1]))
                .collect();
            counts.push(bumps.len());
            tracks.push(Track {
                points: rows.iter().map(|row| (row.pose[0], row.pose[1])).collect(),
                bumps,
                color,
            });
        }
        panels.push(MapPanel {
            title: format!(
                "{k} seed {}: {} then {} bumps",
                r.seed, counts[0], counts[1]
            ),
            tracks,
        });
    }
    if panels.is_empty() {
        return Ok(());
    }
    map_panels(
        &dir.join("trajectories.png"),
        &format!(
            "Trajectories in {}: episodes {}-{} {}, {}-{} {}, bumps red crosses",
            res.world,
            early.start,
            early.end,
            color_name(EARLY_COLOR),
            late.start,
            late.end,
            color_name(LATE_COLOR)
        ),
        &outline(world),
        &panels,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trajectory_windows_follow_the_paper() {
        assert_eq!(trajectory_windows(500), (50..100, 450..500));
        assert_eq!(trajectory_windows(400), (50..100, 350..400));
        assert_eq!(trajectory_windows(60), (15..30, 45..60));
        assert_eq!(trajectory_windows(2), (1..2, 1..2));
        assert_eq!(trajectory_windows(0), (0..0, 0..0));
    }
}
