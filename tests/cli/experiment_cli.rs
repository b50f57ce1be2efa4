//! `radae-nav experiment` end to end: a short run of every policy writes every file, the
//! same seed gives the same results.json (timings aside), and bad maps and flags fail with
//! an error that names the problem. `radae-nav filters` draws a checkpoint's filters.

use serde_json::Value;
use std::path::Path;
use std::process::{Command, Output};

fn radae_nav(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_radae-nav"))
        .args(args)
        .output()
        .expect("radae-nav runs")
}

fn experiment(out: &Path, extra: &[&str]) -> Output {
    let mut args = vec![
        "experiment",
        "--world",
        "indoor",
        "--models",
        "radae,sdae,lr,random,oracle",
        "--episodes",
        "60",
        "--seeds",
        "7",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    radae_nav(&args)
}

/// results.json without what depends on the machine's speed.
fn without_timings(mut v: Value) -> Value {
    for run in v["runs"].as_array_mut().unwrap() {
        let r = run.as_object_mut().unwrap();
        for k in ["train_ms", "predict_ms", "wall_s"] {
            assert!(r.remove(k).is_some(), "run lacks {k}");
        }
    }
    for row in v["summary"].as_array_mut().unwrap() {
        let r = row.as_object_mut().unwrap();
        r.remove("train_ms_median");
        r.remove("predict_ms_median");
    }
    v
}

/// `radae-nav experiment --quiet --out OUT` with `base` then `extra`, which must succeed:
/// its results.json and its output.
fn succeed(out: &Path, base: &[&str], extra: &[&str]) -> (Value, Output) {
    let mut args = vec!["experiment", "--quiet", "--out", out.to_str().unwrap()];
    args.extend_from_slice(base);
    args.extend_from_slice(extra);
    let o = radae_nav(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    (read_json(&out.join("results.json")), o)
}

fn read_json(p: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

#[test]
fn short_experiment_writes_everything_and_is_deterministic() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    let out = experiment(&a, &["--jobs", "2"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let table = String::from_utf8_lossy(&out.stdout);
    for word in [
        "L_NW %", "radae", "sdae", "lr", "random", "oracle", "paper", "AUC",
    ] {
        assert!(table.contains(word), "table lacks {word}:\n{table}");
    }
    // The default is the dense method, named first; the paper's figures and the `paper`
    // method's last measured row stand beside it.
    assert!(
        table.starts_with("--method dense: world indoor start 1, 60 episodes"),
        "{table}"
    );
    assert!(
        table.contains("paper (RA-DAE, MORSE simulation, start 1)")
            && table.contains("--method paper, RA-DAE, as last measured here")
            && table.contains("28.0 +- 21.90"),
        "{table}"
    );
    for f in [
        "results.json",
        "episodes.csv",
        "collisions.png",
        "growth.png",
        "time.png",
        "trajectories.png",
    ] {
        let p = a.join(f);
        let len = std::fs::metadata(&p)
            .unwrap_or_else(|e| panic!("{f}: {e}"))
            .len();
        assert!(len > 100, "{f} is {len} bytes");
    }
    for png in [
        "collisions.png",
        "growth.png",
        "time.png",
        "trajectories.png",
    ] {
        let bytes = std::fs::read(a.join(png)).unwrap();
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{png} is a PNG");
    }

    // The first seed's RA-DAE filters, one grid per hidden layer (3), each a grey PNG of
    // whole 130 x 60 tiles (128 x 58 + gap) of at most 6 x 3 (18 units per layer).
    for l in 1..=3 {
        let p = a.join(format!("filters_layer{l}.png"));
        let (w, h) = png_size(&p);
        assert!(
            (w - 2) % 130 == 0 && (h - 2) % 60 == 0 && (1..=6).contains(&((w - 2) / 130)),
            "{}: {w} x {h}",
            p.display()
        );
        assert!(
            (1..=3).contains(&((h - 2) / 60)),
            "{}: {w} x {h}",
            p.display()
        );
    }
    assert!(!a.join("filters_layer4.png").exists());
    // The paper's classifications figure: 4 rows of 6 frames (L, S, R, bumped), RGB.
    let (w, h) = rgb_png_size(&a.join("classifications.png"));
    assert_eq!(
        (w, h),
        radae_nav::experiment::classifications::SIZE,
        "classifications.png"
    );

    let res = read_json(&a.join("results.json"));
    assert_eq!(res["world"], "indoor");
    assert_eq!(res["episodes"], 60);
    let runs = res["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 5);
    for run in runs {
        let model = run["model"].as_str().unwrap();
        // 60 episodes: two full windows of 25.
        assert_eq!(run["l_nw_windows"].as_array().unwrap().len(), 2, "{model}");
        assert_eq!(run["l_w_windows"].as_array().unwrap().len(), 2, "{model}");
        assert_eq!(run["train_ms"].as_array().unwrap().len(), 60, "{model}");
        assert_eq!(run["predict_ms"].as_array().unwrap().len(), 60, "{model}");
        assert_eq!(run["layer_sizes"].as_array().unwrap().len(), 60, "{model}");
        assert_eq!(run["contacts"], 0, "{model}: the safety layer let it touch");
        // L_NW in percent of a window is a multiple of 4 (one bump = 4 %).
        let bumps = run["bumps"].as_u64().unwrap();
        let in_windows: f64 = run["l_nw_windows"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap() / 4.0)
            .sum();
        assert!(in_windows <= bumps as f64 + 1e-9, "{model}");
        let probes = run["probe"].as_array().unwrap();
        match model {
            "radae" | "sdae" => {
                assert_eq!(run["layers"], 3);
                assert_eq!(run["layer_sizes"][0].as_array().unwrap().len(), 3);
                // Scored after 50 episodes and at the end.
                assert_eq!(probes.len(), 2, "{model}");
            }
            "lr" => assert_eq!(probes.len(), 2),
            _ => assert!(probes.is_empty(), "{model} has no heads to probe"),
        }
        for p in probes {
            for auc in p["auc"].as_array().unwrap() {
                let auc = auc.as_f64().unwrap();
                assert!((0.0..=1.0).contains(&auc), "{model}: AUC {auc}");
            }
        }
    }
    let summary = res["summary"].as_array().unwrap();
    assert_eq!(summary.len(), 5);
    for s in summary {
        for k in [
            "l_nw_last250_mean",
            "l_nw_last250_std",
            "l_w_last250_mean",
            "l_w_last250_std",
            "train_ms_median",
            "predict_ms_median",
        ] {
            assert!(s[k].is_number(), "summary lacks {k}: {s}");
        }
    }
    // One row per episode per run, plus the header.
    let csv = std::fs::read_to_string(a.join("episodes.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 5 * 60);

    // Same seed, other thread count: the same results.
    let out = experiment(&b, &["--jobs", "1"]);
    assert!(out.status.success());
    assert_eq!(
        without_timings(res),
        without_timings(read_json(&b.join("results.json")))
    );
    // The figures of the first seed's RA-DAE depend on the seed only, too.
    for f in (1..=3)
        .map(|l| format!("filters_layer{l}.png"))
        .chain(["classifications.png".to_string()])
    {
        assert!(
            std::fs::read(a.join(&f)).unwrap() == std::fs::read(b.join(&f)).unwrap(),
            "{f} differs between --jobs 2 and 1"
        );
    }
}

#[test]
fn bad_maps_and_flags_name_the_problem() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let o = out.to_str().unwrap();
    let bad_map = dir.path().join("bad.json");
    std::fs::write(&bad_map, r#"{"name": "x"}"#).unwrap();
    let not_json = dir.path().join("not.json");
    std::fs::write(&not_json, "walls: [").unwrap();
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (
            vec!["--world", bad_map.to_str().unwrap()],
            "bad.json: missing field `floor`",
        ),
        (vec!["--world", not_json.to_str().unwrap()], "not.json"),
        (
            vec!["--world", "/no/such/map.json"],
            "cannot read map file /no/such/map.json",
        ),
        (vec!["--models", "radae,foo"], "foo"),
        (vec!["--episodes", "10"], "--episodes"),
        (vec!["--layers", "0"], "layers"),
        (vec!["--seeds", "1,x"], "seeds"),
        (vec!["--start", "9"], "start"),
        (vec!["--mu1", "0.9", "--mu2", "0.5"], "navigation settings"),
        (
            vec!["--method", "best"],
            "invalid value 'best' for '--method",
        ),
        (
            vec!["--selection", "max"],
            "invalid value 'max' for '--selection",
        ),
        (
            vec!["--supervision", "gps"],
            "invalid value 'gps' for '--supervision",
        ),
        (vec!["--learning-rate=-1"], "learning_rate"),
        (
            vec!["--pool-source", "b_x"],
            "invalid value 'b_x' for '--pool-source",
        ),
        (vec!["--iterations", "0"], "iterations"),
        (vec!["--no-such-flag"], "--no-such-flag"),
    ];
    for (args, needle) in cases {
        let mut all = vec!["experiment", "--quiet", "--out", o];
        all.extend_from_slice(&args);
        let r = radae_nav(&all);
        let err = String::from_utf8_lossy(&r.stderr);
        assert!(!r.status.success(), "{args:?} succeeded");
        assert!(
            err.contains(needle),
            "{args:?}: error does not name {needle:?}: {err}"
        );
        assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
    }
    assert!(
        !out.join("results.json").exists(),
        "a failed run wrote results"
    );
}

#[test]
fn loop_settings_reach_the_runs_and_results_json() {
    let dir = tempfile::tempdir().unwrap();
    // The paper's loop (its settings are what this checks), not the default.
    let run = |name: &str, extra: &[&str]| {
        let base = [
            "--models",
            "random",
            "--episodes",
            "100",
            "--seeds",
            "1,2",
            "--method",
            "paper",
        ];
        succeed(&dir.path().join(name), &base, extra)
    };
    let recoveries = |v: &Value| -> u64 {
        v["runs"]
            .as_array()
            .unwrap()
            .iter()
            .map(|r| r["recoveries"].as_u64().unwrap())
            .sum()
    };
    let (default, o) = run("default", &[]);
    assert_eq!(default["nav"]["trap_bumps"], 3);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("method paper: supervision bump, escape off, selection eq5"),
        "{text}"
    );
    assert!(
        recoveries(&default) > 0,
        "random moves get trapped in 200 episodes"
    );
    let (never, o) = run("never", &["--trap-bumps", "0", "--mu1", "0.5"]);
    assert_eq!(never["nav"]["trap_bumps"], 0);
    assert!((never["nav"]["selection"]["mu1"].as_f64().unwrap() - 0.5).abs() < 1e-6);
    assert_eq!(
        recoveries(&never),
        0,
        "no recovery turns with --trap-bumps 0"
    );
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("method paper with overrides"), "{text}");
    assert!(text.contains("mu1 0.5"), "{text}");
}

/// The dense preset's settings reach results.json, single flags override them, and a run
/// repeats itself with each preset.
#[test]
fn presets_reach_results_json_and_repeat() {
    let dir = tempfile::tempdir().unwrap();
    let run = |name: &str, extra: &[&str]| {
        let base = ["--models", "radae,lr", "--episodes", "40", "--seeds", "3"];
        succeed(&dir.path().join(name), &base, extra).0
    };
    let dense = run("dense", &["--method", "dense"]);
    assert_eq!(dense["method"], "dense");
    let nav = &dense["nav"];
    assert_eq!(
        (&nav["supervision"], &nav["escape"], &nav["selection_mode"]),
        (
            &Value::from("laser"),
            &Value::from(true),
            &Value::from("greedy")
        )
    );
    let learners = dense["learners"].as_array().unwrap();
    let radae = &learners[0];
    assert_eq!(radae[0], "radae");
    assert!((radae[1]["learning_rate"].as_f64().unwrap() - 0.05).abs() < 1e-6);
    assert!((radae[1]["lambda"].as_f64().unwrap() - 1.0 / 7424.0).abs() < 1e-9);
    assert_eq!(radae[1]["denoise_steps"], 0);
    assert_eq!(radae[1]["controller"]["v2"], 2.0);
    assert_eq!(radae[1]["controller"]["size_cost"], 6.0);
    assert_eq!(radae[1]["replay_steps"], 2);
    assert_eq!(radae[1]["replay_images"], 32);
    assert!((radae[1]["replay_rate"].as_f64().unwrap() - 0.5).abs() < 1e-6);
    assert_eq!(
        learners[1][1]["replay_steps"], 0,
        "LR keeps no pool to replay"
    );
    assert!((learners[1][1]["learning_rate"].as_f64().unwrap() - 0.001).abs() < 1e-9);
    let checked: u64 = dense["runs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["laser_checked"].as_u64().unwrap())
        .sum();
    assert!(checked > 40, "the laser judged the moves of both learners");
    assert_eq!(
        without_timings(dense),
        without_timings(run("dense_again", &["--method", "dense", "--jobs", "1"])),
        "a dense run repeats itself"
    );
    assert_eq!(run("default", &[])["method"], "dense", "dense by default");
    let paper = run("paper", &["--method", "paper"]);
    assert_eq!(paper["method"], "paper");
    assert_eq!(paper["nav"]["supervision"], "bump");
    assert!((paper["learners"][0][1]["learning_rate"].as_f64().unwrap() - 0.01).abs() < 1e-6);
    assert_eq!(
        without_timings(paper),
        without_timings(run("paper_again", &["--method", "paper", "--jobs", "1"])),
        "a paper run repeats itself"
    );
    let o = run(
        "override",
        &[
            "--method",
            "dense",
            "--selection",
            "eq5",
            "--learning-rate",
            "0.02",
            "--iterations",
            "2",
            "--pool-batches",
            "7",
            "--pool-source",
            "r",
            "--finetune-batches",
            "3",
            "--replay-steps",
            "1",
            "--replay-rate",
            "0.25",
            "--replay-images",
            "8",
            "--hidden-scale",
            "2",
            "--max-layer",
            "200",
        ],
    );
    let p = &o["learners"][0][1];
    assert_eq!(
        p["hidden"],
        serde_json::json!([128, 96, 64]),
        "--hidden-scale 2"
    );
    assert_eq!(p["max_layer"], 200);
    assert_eq!(
        (
            &p["iterations"],
            &p["pool_batches"],
            &p["pool_source"],
            &p["finetune_batches"],
            &p["replay_steps"],
            &p["replay_images"],
            &p["replay_rate"]
        ),
        (
            &serde_json::json!(2),
            &serde_json::json!(7),
            &serde_json::json!("replay"),
            &serde_json::json!(3),
            &serde_json::json!(1),
            &serde_json::json!(8),
            &serde_json::json!(0.25)
        )
    );
    assert_eq!(o["nav"]["selection_mode"], "eq5");
    assert_eq!(o["nav"]["supervision"], "laser");
    assert!((o["learners"][0][1]["learning_rate"].as_f64().unwrap() - 0.02).abs() < 1e-6);
}

#[test]
fn a_filter_figure_that_cannot_be_written_is_a_warning() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    // A directory where the first grid should go: creating the file fails.
    std::fs::create_dir_all(out.join("filters_layer1.png")).unwrap();
    let o = out.to_str().unwrap();
    let r = radae_nav(&[
        "experiment",
        "--models",
        "radae,lr",
        "--layers",
        "1",
        "--episodes",
        "25",
        "--seeds",
        "3,4",
        "--quiet",
        "--out",
        o,
    ]);
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(r.status.success(), "{err}");
    assert!(
        err.contains("warning: radae seed 3: no filter figure")
            && err.contains("filters_layer1.png"),
        "{err}"
    );
    // Only the first seed's RA-DAE draws its filters.
    assert_eq!(err.matches("no filter figure").count(), 1, "{err}");
    assert!(out.join("results.json").is_file());
}

/// Width and height of an 8-bit RGB PNG (panics if `p` is not one).
fn rgb_png_size(p: &Path) -> (u32, u32) {
    let file = std::fs::File::open(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    let reader = png::Decoder::new(std::io::BufReader::new(file))
        .read_info()
        .unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    assert_eq!(
        reader.info().color_type,
        png::ColorType::Rgb,
        "{}",
        p.display()
    );
    (reader.info().width, reader.info().height)
}

/// episodes.csv without its timing columns (train_ms, predict_ms).
fn csv_without_timings(p: &Path) -> String {
    let text = std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let keep: Vec<usize> = (0..header.len())
        .filter(|&i| !matches!(header[i], "train_ms" | "predict_ms"))
        .collect();
    assert_eq!(keep.len(), header.len() - 2, "{header:?}");
    std::iter::once(header.join(","))
        .chain(lines.map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            keep.iter().map(|&i| f[i]).collect::<Vec<_>>().join(",")
        }))
        .collect::<Vec<_>>()
        .join("\n")
}

/// `--shard 1/3`, `2/3`, `3/3` merged equal the experiment run in one process: results.json
/// (timings aside), episodes.csv (timing columns aside), and every figure drawn from the
/// runs' data or by the first seed's RA-DAE. Bad splits are refused by name.
#[test]
fn sharded_runs_merge_into_the_unsharded_experiment() {
    let dir = tempfile::tempdir().unwrap();
    let base = ["--models", "radae,lr", "--episodes", "30", "--seeds", "5,6"];
    let whole = dir.path().join("whole");
    let (expected, _) = succeed(&whole, &base, &["--jobs", "2"]);
    let mut parts = Vec::new();
    for i in 1..=3 {
        let part = dir.path().join(format!("part{i}"));
        let shard = format!("{i}/3");
        let mut args = vec!["experiment", "--quiet", "--out", part.to_str().unwrap()];
        args.extend_from_slice(&base);
        args.extend_from_slice(&["--jobs", "1", "--shard", &shard]);
        let o = radae_nav(&args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let text = String::from_utf8_lossy(&o.stdout);
        assert!(text.contains(&format!("shard {shard}: ")), "{text}");
        assert!(part.join("part.yaml").is_file());
        assert!(
            !part.join("results.json").exists(),
            "a part is not a result"
        );
        parts.push(part);
    }
    // 4 runs over 3 shards: shard 1 has runs 0 and 3 (radae seed 5, lr seed 6).
    assert!(parts[0].join("classifications.png").is_file());
    assert!(!parts[1].join("classifications.png").exists());
    let merged = dir.path().join("merged");
    let p: Vec<&str> = parts.iter().rev().map(|p| p.to_str().unwrap()).collect();
    let mut args = vec!["merge", merged.to_str().unwrap()];
    args.extend_from_slice(&p);
    let o = radae_nav(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).contains("--method dense"));
    assert_eq!(
        without_timings(read_json(&merged.join("results.json"))),
        without_timings(expected),
        "merged results.json"
    );
    assert_eq!(
        csv_without_timings(&merged.join("episodes.csv")),
        csv_without_timings(&whole.join("episodes.csv")),
        "merged episodes.csv"
    );
    // Figures of the runs' data (time.png shows timings) and those the run drew itself.
    for f in [
        "collisions.png",
        "growth.png",
        "trajectories.png",
        "classifications.png",
        "filters_layer1.png",
        "filters_layer3.png",
    ] {
        assert!(
            std::fs::read(merged.join(f)).unwrap() == std::fs::read(whole.join(f)).unwrap(),
            "{f} differs between the merged and the unsharded experiment"
        );
    }
    assert!(merged.join("time.png").is_file());

    // A missing, repeated or foreign shard, and a bad --shard, are refused by name.
    let foreign = dir.path().join("foreign");
    let mut args = vec!["experiment", "--quiet", "--out", foreign.to_str().unwrap()];
    args.extend_from_slice(&["--models", "lr", "--episodes", "25", "--seeds", "5,6"]);
    args.extend_from_slice(&["--shard", "3/3"]);
    assert!(radae_nav(&args).status.success());
    let out = dir.path().join("bad").to_str().unwrap().to_string();
    let (a, b) = (p[2], p[1]);
    let f = foreign.to_str().unwrap();
    for (parts, says) in [
        (vec![a, b], "missing shard 3/3"),
        (vec![a, b, b], "shard 2/3 given twice"),
        (vec![a, b, f], "another experiment"),
        (vec![a, out.as_str()], "part.yaml"),
    ] {
        let mut args = vec!["merge", out.as_str()];
        args.extend_from_slice(&parts);
        let o = radae_nav(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{parts:?} merged");
        assert!(err.contains(says), "{parts:?}: {err}");
    }
    for bad in ["0/3", "4/3", "x"] {
        let o = radae_nav(&["experiment", "--quiet", "--shard", bad, "--out", &out]);
        assert!(!o.status.success(), "--shard {bad}");
        assert!(String::from_utf8_lossy(&o.stderr).contains("--shard"));
    }
}

/// Width and height of a grey 8-bit PNG (panics if `p` is not one).
fn png_size(p: &Path) -> (u32, u32) {
    let file = std::fs::File::open(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    let mut reader = png::Decoder::new(std::io::BufReader::new(file))
        .read_info()
        .unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    assert_eq!(reader.info().color_type, png::ColorType::Grayscale);
    let mut buf = vec![0; reader.output_buffer_size()];
    let frame = reader.next_frame(&mut buf).unwrap();
    (frame.width, frame.height)
}

#[test]
fn filters_draws_a_checkpoint_and_names_a_bad_one() {
    use radae_nav::learn::{checkpoint, model::Model};
    let dir = tempfile::tempdir().unwrap();
    let ckpt = dir.path().join("radae.ckpt");
    checkpoint::save(&Model::radae(2, 4).unwrap(), &ckpt).unwrap();
    let out = dir.path().join("filters");
    let r = radae_nav(&[
        "filters",
        ckpt.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    // Two hidden layers of 64 and 48 units: 18 tiles each, 6 x 3.
    for l in 1..=2 {
        let p = out.join(format!("filters_layer{l}.png"));
        assert_eq!(png_size(&p), (6 * 130 + 2, 3 * 60 + 2));
        assert!(String::from_utf8_lossy(&r.stdout).contains(&format!("filters_layer{l}.png")));
    }
    assert!(!out.join("filters_layer3.png").exists());

    // Logistic regression has no hidden layer: nothing written, and it says so.
    let lr = dir.path().join("lr.ckpt");
    checkpoint::save(&Model::lr(1), &lr).unwrap();
    let lr_out = dir.path().join("lr_filters");
    let r = radae_nav(&[
        "filters",
        lr.to_str().unwrap(),
        "--out",
        lr_out.to_str().unwrap(),
    ]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert!(String::from_utf8_lossy(&r.stdout).contains("no hidden layers"));
    assert!(!lr_out.exists());

    // A missing file and a corrupt one fail with the path and the reason.
    let corrupt = dir.path().join("corrupt.ckpt");
    let mut bytes = std::fs::read(&ckpt).unwrap();
    let mid = bytes.len() / 2;
    bytes[mid] ^= 0xFF;
    std::fs::write(&corrupt, bytes).unwrap();
    let missing = dir.path().join("missing.ckpt");
    for (path, needle) in [(&missing, "missing.ckpt"), (&corrupt, "corrupt")] {
        let r = radae_nav(&[
            "filters",
            path.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]);
        let err = String::from_utf8_lossy(&r.stderr);
        assert!(!r.status.success(), "{} succeeded", path.display());
        assert!(
            err.contains(needle),
            "error does not name {needle:?}: {err}"
        );
        assert!(!err.contains("panicked"), "{err}");
    }
}
