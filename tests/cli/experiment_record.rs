//! `radae-nav experiment --record`: one run written as a rosbag2 MCAP bag, read back by
//! independent readers (PyPI `rosbags` in full, PyPI `mcap` for the summary and indexes
//! Foxglove uses), and replayed by `radae-nav replay` with the same model and seed: the
//! replay must give the run's probabilities bit for bit, since both drive the same learner
//! with the same frames. The bag converted to ROS 1 by PyPI `rosbags-convert` is listed by
//! Debian's `rosbag info` with our types' md5sums and replays to the same probabilities.

use crate::support::*;
use radae_nav::experiment::config::{ExperimentConfig, Policy};
use radae_nav::experiment::replay::{replay, ReplayOptions};
use radae_nav::experiment::results::RunResult;
use radae_nav::ros::msg::radae_nav::{
    BumpEvent, EpisodeResult, MoveCommand, MoveLabels, MoveStatus, NavAction,
};
use radae_nav::ros::msg::sensor_msgs;
use radae_nav::ros::Message;
use serde_json::Value;
use std::process::Command;

const EPISODES: usize = 60;

fn same_f32(a: f32, b: f32) -> bool {
    a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
}

/// Asserts that `replayed` made the decisions of `run` with the same probabilities.
fn assert_same_run(run: &RunResult, replayed: &RunResult, what: &str) {
    assert_eq!(replayed.rows.len(), run.rows.len(), "{what}: episodes");
    for (a, b) in run.rows.iter().zip(&replayed.rows) {
        assert_eq!(
            (a.episode, a.action, a.bumped),
            (b.episode, b.action, b.bumped),
            "{what}"
        );
        assert!(
            a.probs.iter().zip(&b.probs).all(|(x, y)| same_f32(*x, *y)),
            "{what}, episode {}: run {:?}, replay {:?}",
            a.episode,
            a.probs,
            b.probs
        );
        assert_eq!(
            a.layer_sizes, b.layer_sizes,
            "{what}, episode {}",
            a.episode
        );
    }
    assert_eq!(replayed.l_nw_windows, run.l_nw_windows, "{what}");
    assert_eq!(replayed.l_w_windows, run.l_w_windows, "{what}");
}

fn md5<M: Message>() -> String {
    <M::Ros1 as rosrust::Message>::md5sum()
}

#[test]
fn a_recorded_run_reads_back_and_replays_to_the_same_probabilities() {
    let py = pypi_python();
    require_python(&py, &["rosbags", "mcap"]);
    require("rosbags-convert");
    require("rosbag");
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("exp");
    // The paper's method: its bags replay bit for bit with `--method paper`, whatever the
    // default (the dense method's replay is the test below).
    let paper = radae_nav::method::Method::Paper;
    let cfg = ExperimentConfig {
        models: vec![Policy::Radae, Policy::Random],
        episodes: EPISODES,
        seeds: vec![2],
        jobs: 2,
        record: Some("radae".parse().unwrap()),
        method: paper,
        nav: paper.nav(),
        ..Default::default()
    };
    let res = radae_nav::experiment::run(&cfg, &out, false).unwrap();
    let run = res.runs.iter().find(|r| r.model == "radae").unwrap();
    let bag = out.join("bag_radae_seed2");
    assert!(bag.join("metadata.yaml").is_file(), "{}", bag.display());
    assert!(bag.join("bag_radae_seed2_0.mcap").is_file());
    assert!(!out.join(".partial").exists(), "the work directory is gone");
    assert!(
        !out.join("bag_random_seed2").exists(),
        "only the run asked for"
    );

    // Replayed with the same learner and seed: the same decisions' probabilities.
    let opts = ReplayOptions {
        model: Policy::Radae,
        layers: 3,
        seed: 2,
        method: paper,
        ..Default::default()
    };
    let rep = replay(&bag, &opts).unwrap();
    assert_eq!(rep.counts.2, 0, "nothing undecodable");
    assert_same_run(run, &rep.results.runs[0], "replay of the MCAP bag");
    assert_eq!(
        rep.recorded_l_w_windows, run.l_w_windows,
        "L_W from the probabilities in the bag"
    );
    assert!(run.recoveries > 0 || run.bumps > 0, "a run with events");

    // PyPI rosbags and mcap read all of it.
    let o = output_ok(
        Command::new(&py)
            .arg(manifest_dir().join("tests/py/experiment_bag_check.py"))
            .arg(&bag),
        "rosbags / mcap",
    );
    let v: Value = serde_json::from_slice(&o.stdout).unwrap();
    let count = |t: &str| v["counts"][t].as_u64().unwrap_or(0) as usize;
    assert_eq!(count("/radae/action"), EPISODES);
    assert_eq!(count("/radae/episode"), EPISODES);
    assert_eq!(count("/radae/bump"), run.bumps);
    assert!(
        count("/radae/move_labels") > EPISODES,
        "the laser's verdict with the learning frames and every decision"
    );
    assert_eq!(
        count("/radae/move_command"),
        EPISODES + run.recoveries,
        "every move and recovery turn"
    );
    assert_eq!(count("/tf_static"), 1);
    let diags = count("/diagnostics");
    assert!(
        diags > 0 && diags.abs_diff(count("/scan") / 10) <= 1,
        "{diags} ground-truth messages at 1 Hz"
    );
    assert_eq!(
        v["contacts"],
        serde_json::json!([run.contacts]),
        "ground truth in the bag"
    );
    assert_eq!(run.contacts, 0);
    let frames = count("/camera/image_raw");
    assert!(frames > 10 * EPISODES, "{frames} frames at 10 Hz");
    for t in ["/scan", "/odom", "/tf", "/camera/camera_info"] {
        assert_eq!(count(t), frames, "{t} at the camera's 10 Hz");
    }
    assert_eq!(
        v["images"],
        serde_json::json!([[128, 96, "rgb8", "camera"]])
    );
    assert_eq!(v["scan_beams"], serde_json::json!([1081]));
    assert_eq!(v["log_time_monotonic"], true);
    assert_eq!(v["stamps_match"], true, "header stamps are the log times");
    let eps: Vec<bool> = v["episodes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e[2].as_bool().unwrap())
        .collect();
    let bumped: Vec<bool> = run.rows.iter().map(|r| r.bumped).collect();
    assert_eq!(eps, bumped, "EpisodeResult.collided");
    for (a, row) in v["actions"].as_array().unwrap().iter().zip(&run.rows) {
        assert_eq!(a[0].as_u64().unwrap() as usize, row.episode);
        for (p, want) in a[3].as_array().unwrap().iter().zip(row.probs) {
            match p.as_f64() {
                Some(p) => assert_eq!(p as f32, want, "episode {}", row.episode),
                None => assert!(want.is_nan()),
            }
        }
    }
    let statics = v["static"].as_array().unwrap();
    assert!(statics
        .iter()
        .any(|t| t[1] == "laser" && (t[2].as_f64().unwrap() - 0.2).abs() < 1e-9));
    assert_eq!(v["mcap"]["profile"], "ros2");
    assert_eq!(v["mcap"]["channels"], 13, "with /radae/move_labels");
    assert!(v["mcap"]["chunk_indexes"].as_u64().unwrap() > 0);
    let total: usize = v["counts"]
        .as_object()
        .unwrap()
        .values()
        .map(|c| c.as_u64().unwrap() as usize)
        .sum();
    assert_eq!(v["mcap"]["message_count"].as_u64().unwrap() as usize, total);

    // As a ROS 1 bag: Debian's rosbag lists it with our md5sums, and it replays the same.
    let ros1 = dir.path().join("run.bag");
    rosbags_convert(&bag, &ros1, &[]);
    let o = output_ok(
        Command::new("rosbag").args(["info", ros1.to_str().unwrap()]),
        "rosbag info",
    );
    let info = String::from_utf8_lossy(&o.stdout);
    for (ty, sum) in [
        ("radae_nav/NavAction", md5::<NavAction>()),
        ("radae_nav/MoveCommand", md5::<MoveCommand>()),
        ("radae_nav/MoveStatus", md5::<MoveStatus>()),
        ("radae_nav/BumpEvent", md5::<BumpEvent>()),
        ("radae_nav/EpisodeResult", md5::<EpisodeResult>()),
        ("radae_nav/MoveLabels", md5::<MoveLabels>()),
        ("sensor_msgs/Image", md5::<sensor_msgs::Image>()),
        ("sensor_msgs/LaserScan", md5::<sensor_msgs::LaserScan>()),
    ] {
        assert!(
            info.lines().any(|l| l.contains(ty) && l.contains(&sum)),
            "{ty} [{sum}] not in rosbag info:\n{info}"
        );
    }
    let line = info
        .lines()
        .find(|l| l.contains("/radae/action"))
        .unwrap_or_else(|| panic!("no /radae/action in rosbag info:\n{info}"));
    assert!(line.contains(&format!("{EPISODES} msgs")), "{line}");
    let rep1 = replay(&ros1, &opts).unwrap();
    assert_same_run(run, &rep1.results.runs[0], "replay of the ROS 1 bag");
}

#[test]
fn the_command_records_the_first_episodes_of_the_run_named() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("exp");
    let run = |extra: &[&str]| {
        let mut args = vec![
            "experiment",
            "--models",
            "random,oracle",
            "--episodes",
            "50",
            "--seeds",
            "3,4",
            "--quiet",
            "--out",
            out.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        Command::new(env!("CARGO_BIN_EXE_radae-nav"))
            .args(&args)
            .output()
            .unwrap()
    };
    let o = run(&["--record", "oracle:4", "--record-episodes", "25"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("recorded oracle seed 4 in"), "{stdout}");
    let bag = out.join("bag_oracle_seed4");
    let (eps, _, warning) = radae_nav::experiment::replay::read_episodes(&bag, None, 5).unwrap();
    assert!(warning.is_none(), "{warning:?}");
    assert_eq!(eps.len(), 25, "the first 25 episodes");
    assert!(eps.iter().enumerate().all(|(i, e)| e.episode as usize == i));
    // Recording again replaces the bag.
    let o = run(&["--record", "oracle:4", "--record-episodes", "30"]);
    assert!(o.status.success());
    let (eps, _, _) = radae_nav::experiment::replay::read_episodes(&bag, None, 5).unwrap();
    assert_eq!(eps.len(), 30);

    // A recording that cannot be written ends the recording, not the run: results.json is
    // written, the run says why in its warnings, and the command says so on stderr.
    let blocked = dir.path().join("blocked");
    std::fs::create_dir_all(&blocked).unwrap();
    std::fs::write(
        blocked.join(".partial"),
        "a file where the work directory would go",
    )
    .unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_radae-nav"))
        .args([
            "experiment",
            "--models",
            "random",
            "--episodes",
            "25",
            "--seeds",
            "3",
        ])
        .args([
            "--quiet",
            "--record",
            "random",
            "--out",
            blocked.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("warning: random seed 3: no recording"),
        "{err}"
    );
    let v: Value =
        serde_json::from_str(&std::fs::read_to_string(blocked.join("results.json")).unwrap())
            .unwrap();
    assert!(
        v["runs"][0]["warnings"][0]
            .as_str()
            .is_some_and(|w| w.contains("no recording")),
        "{}",
        v["runs"][0]
    );
    assert!(!blocked.join("bag_random_seed3").exists());

    // A run the experiment does not make, or a malformed one, is refused before anything runs.
    for (flag, says) in [
        ("radae:3", "not among --models"),
        ("oracle:9", "seed 9: not among --seeds"),
        ("oracle:x", "not a number"),
    ] {
        let o = run(&["--record", flag]);
        assert!(!o.status.success(), "--record {flag} accepted");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(says), "--record {flag}: {err}");
    }
}

/// The dense method: every decision's laser labels are in the bag (radae_nav/MoveLabels,
/// one per decision), escapes are recovery commands, and a replay with the method's
/// learner and loop reads the labels back and repeats the run bit for bit. Without the
/// labels (the paper's loop) the same bag replays to other probabilities: the labels
/// are what the learner learnt from.
#[test]
fn a_dense_run_replays_from_its_recorded_labels() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("exp");
    let method = radae_nav::method::Method::Dense;
    let cfg = ExperimentConfig {
        models: vec![Policy::Radae],
        episodes: EPISODES,
        seeds: vec![3],
        jobs: 1,
        record: Some("radae".parse().unwrap()),
        method,
        nav: method.nav(),
        ..Default::default()
    };
    let res = radae_nav::experiment::run(&cfg, &out, false).unwrap();
    let run = &res.runs[0];
    assert_eq!(res.method, method);
    assert!(
        run.laser_checked > EPISODES / 2,
        "the laser judged the moves"
    );
    let bag = out.join("bag_radae_seed3");
    let opts = ReplayOptions {
        model: Policy::Radae,
        layers: 3,
        seed: 3,
        method,
        ..Default::default()
    };
    let rep = replay(&bag, &opts).unwrap();
    assert_eq!(rep.counts.2, 0, "nothing undecodable");
    let labelled = rep.episodes.iter().filter(|e| e.labels.is_some()).count();
    assert_eq!(labelled, EPISODES, "one MoveLabels per decision");
    assert_same_run(run, &rep.results.runs[0], "replay of a dense run");
    let paper = ReplayOptions {
        method: radae_nav::method::Method::Paper,
        ..opts
    };
    let other = replay(&bag, &paper).unwrap();
    assert!(
        run.rows
            .iter()
            .zip(&other.results.runs[0].rows)
            .any(|(a, b)| a.probs != b.probs),
        "the paper's learner on the same frames learns something else"
    );
}
