//! Foxglove's own reader on our bags: its MIT npm libraries (@mcap/core, @mcap/nodejs,
//! @mcap/support, @foxglove/rosmsg, @foxglove/rosmsg2-serialization, exact versions pinned
//! in tests/js/package.json and package-lock.json) are installed by `npm ci` into a fresh
//! temporary folder (npm's cache keeps repeats fast) and decode EVERY message of
//!
//! - a bag from `radae-nav experiment --record` (all 13 channels, our own types included):
//!   each NavAction's probabilities equal the run's (results.json), each LaserScan's ranges
//!   and each Image's pixels equal what our reader reads from the same bag;
//! - a `radae-nav record` bag of an independent publisher (PyPI cyclonedds, in a network
//!   namespace made for it): the NavAction probabilities and LaserScan ranges it sent.
//!
//! tests/js/foxglove_decode.mjs decodes as Foxglove's parseChannel does (schema text parsed
//! by @foxglove/rosmsg, CDR read by rosmsg2-serialization) and fails on any message that
//! does not decode or is not read to its last byte. A copy of a bag whose NavAction schema
//! says float64 where the messages hold float32 must fail it.

use crate::support::*;
use radae_nav::bag::reader::{messages, BagMessage};
use radae_nav::ros::msg::radae_nav::MoveLabels;
use radae_nav::ros::msg::sensor_msgs::{Image, LaserScan};
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

/// Foxglove's libraries installed from tests/js into a temporary folder, with the decoder.
fn foxglove_reader() -> tempfile::TempDir {
    require_run("node", &["--version"]);
    require_run("npm", &["--version"]);
    let dir = tempfile::Builder::new()
        .prefix("radae-foxglove-")
        .tempdir()
        .unwrap();
    for f in ["package.json", "package-lock.json", "foxglove_decode.mjs"] {
        std::fs::copy(manifest_dir().join("tests/js").join(f), dir.path().join(f)).unwrap();
    }
    // `npm ci`: exactly the lockfile's versions (and integrity hashes), or an error.
    // --ignore-scripts: nothing of them runs at install time (protobufjs has a postinstall).
    output_ok(
        Command::new("npm")
            .args([
                "ci",
                "--ignore-scripts",
                "--prefer-offline",
                "--no-audit",
                "--no-fund",
            ])
            .current_dir(dir.path()),
        "npm ci (tests/js)",
    );
    dir
}

/// Runs the decoder on `mcap`: every message line and the summary. `Err` holds its stderr
/// when it failed.
fn foxglove_decode(
    js: &Path,
    mcap: &Path,
    fallbacks: &[&str],
) -> Result<(Vec<Value>, Value), String> {
    let out = Command::new("node")
        .arg(js.join("foxglove_decode.mjs"))
        .arg(mcap)
        .args(fallbacks)
        .stderr(Stdio::piped())
        .output()
        .expect("node");
    if !out.status.success() {
        return Err(String::from_utf8_lossy(&out.stderr).into_owned());
    }
    let mut lines: Vec<Value> = out
        .stdout
        .split(|&b| b == b'\n')
        .filter(|l| !l.is_empty())
        .map(|l| serde_json::from_slice(l).expect("a JSON line"))
        .collect();
    let summary = lines.pop().expect("a summary line")["summary"].clone();
    assert!(summary.is_object(), "the last line is the summary");
    Ok((lines, summary))
}

/// A JSON number or the decoder's "NaN"/"Infinity"/"-Infinity" as the f32 it was.
fn f32_of(v: &Value) -> f32 {
    match v {
        Value::Number(n) => n.as_f64().unwrap() as f32,
        Value::String(s) if s == "NaN" => f32::NAN,
        Value::String(s) if s == "Infinity" => f32::INFINITY,
        Value::String(s) if s == "-Infinity" => f32::NEG_INFINITY,
        _ => panic!("not a float: {v}"),
    }
}

fn f32s(v: &Value) -> Vec<f32> {
    v.as_array()
        .unwrap_or_else(|| panic!("not an array: {v}"))
        .iter()
        .map(f32_of)
        .collect()
}

fn same_bits(a: &[f32], b: &[f32]) -> bool {
    a.len() == b.len()
        && a.iter()
            .zip(b)
            .all(|(x, y)| x.to_bits() == y.to_bits() || (x.is_nan() && y.is_nan()))
}

/// The decoded messages of `topic`, in the reader's (log time) order.
fn on<'a>(lines: &'a [Value], topic: &str) -> Vec<&'a Value> {
    lines.iter().filter(|l| l["topic"] == topic).collect()
}

fn counts_of(lines: &[Value]) -> BTreeMap<String, usize> {
    let mut c = BTreeMap::new();
    for l in lines {
        *c.entry(l["topic"].as_str().unwrap().to_string())
            .or_default() += 1;
    }
    c
}

fn ours_of(bag: &Path) -> Vec<BagMessage> {
    messages(bag)
        .unwrap()
        .collect::<Result<_, _>>()
        .expect("our reader reads the bag")
}

/// Every decoded message was read to its last byte but padding to a 4-byte boundary (the
/// decoder checks that too); `padded`: the topics that may have some.
fn assert_read_whole(lines: &[Value], padded: &[&str]) {
    for l in lines {
        let pad = l["padding"].as_u64().unwrap();
        let may = padded.contains(&l["topic"].as_str().unwrap());
        assert!(
            pad == 0 || (may && pad < 4),
            "{} read short: {l}",
            l["topic"]
        );
    }
}

/// A copy of `src` with the schema of `type_name` edited by `edit`, same messages.
fn with_schema_edited(src: &Path, dst: &Path, type_name: &str, edit: impl Fn(&str) -> String) {
    use std::borrow::Cow;
    let bytes = std::fs::read(src).unwrap();
    let mut w = mcap::WriteOptions::new()
        .profile("ros2")
        .compression(None)
        .create(std::io::BufWriter::new(std::fs::File::create(dst).unwrap()))
        .unwrap();
    let mut ids: BTreeMap<u16, u16> = BTreeMap::new();
    let mut edited = false;
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let id = match ids.get(&m.channel.id) {
            Some(id) => *id,
            None => {
                let schema = m.channel.schema.as_ref().map(|s| {
                    let text = String::from_utf8_lossy(&s.data).into_owned();
                    let data = if s.name == type_name {
                        edited = true;
                        edit(&text)
                    } else {
                        text
                    };
                    w.add_schema(&s.name, &s.encoding, data.as_bytes()).unwrap()
                });
                let id = w
                    .add_channel(
                        schema.unwrap_or(0),
                        &m.channel.topic,
                        &m.channel.message_encoding,
                        &m.channel.metadata,
                    )
                    .unwrap();
                ids.insert(m.channel.id, id);
                id
            }
        };
        let header = mcap::records::MessageHeader {
            channel_id: id,
            sequence: m.sequence,
            log_time: m.log_time,
            publish_time: m.publish_time,
        };
        let data: Cow<[u8]> = m.data;
        w.write_to_known_channel(&header, &data).unwrap();
    }
    w.finish().unwrap();
    assert!(edited, "no schema {type_name} in {}", src.display());
}

/// A broken schema (NavAction's probabilities said to be float64) makes the decoder fail.
fn assert_broken_schema_fails(js: &Path, mcap: &Path, fallbacks: &[&str], scratch: &Path) {
    let broken = scratch.join("broken.mcap");
    with_schema_edited(mcap, &broken, "radae_nav/msg/NavAction", |t| {
        assert!(t.contains("float32[3] probabilities"), "{t}");
        t.replacen("float32[3] probabilities", "float64[3] probabilities", 1)
    });
    let err = foxglove_decode(js, &broken, fallbacks)
        .expect_err("a NavAction schema saying float64 decoded without an error");
    assert!(err.contains("/radae/action"), "{err}");
    eprintln!("broken schema, as it should: {}", err.trim());
}

#[test]
fn foxglove_decodes_every_message_of_an_experiment_bag() {
    let js = foxglove_reader();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("exp");
    // Short and cheap: one learner run of 25 episodes, every one recorded.
    output_ok(
        Command::new(env!("CARGO_BIN_EXE_radae-nav")).args([
            "experiment",
            "--models",
            "radae",
            "--episodes",
            "25",
            "--seeds",
            "2",
            "--jobs",
            "1",
            "--record",
            "radae",
            "--quiet",
            "--out",
            out.to_str().unwrap(),
        ]),
        "radae-nav experiment --record",
    );
    // episodes.csv: model,layers,seed,episode,action,p_l,p_s,p_r,... (f32 printed exactly).
    let csv = std::fs::read_to_string(out.join("episodes.csv")).unwrap();
    let rows: Vec<(u64, String, Vec<f32>)> = csv
        .lines()
        .skip(1)
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            let p = f[5..8].iter().map(|p| p.parse::<f32>().unwrap()).collect();
            (f[3].parse().unwrap(), f[4].to_string(), p)
        })
        .collect();
    assert_eq!(rows.len(), 25);
    let bag = out.join("bag_radae_seed2");
    let mcap = bag.join("bag_radae_seed2_0.mcap");

    let (lines, summary) = foxglove_decode(js.path(), &mcap, &[]).unwrap_or_else(|e| panic!("{e}"));
    eprintln!(
        "foxglove: {} messages, channels {}",
        lines.len(),
        summary["channels"]
    );
    assert_eq!(summary["profile"], "ros2");
    assert_eq!(summary["channels"].as_array().unwrap().len(), 13);
    assert!(
        summary["channels"]
            .as_array()
            .unwrap()
            .iter()
            .all(|c| c["schema_encoding"] == "ros2msg" && c["message_encoding"] == "cdr"),
        "every channel has its ros2msg schema: {}",
        summary["channels"]
    );
    // RustDDS's CDR has no end padding.
    assert_read_whole(&lines, &[]);

    // The same messages as our reader, topic by topic.
    let ours = ours_of(&bag);
    let mut our_counts: BTreeMap<String, usize> = BTreeMap::new();
    for m in &ours {
        *our_counts.entry(m.topic.clone()).or_default() += 1;
    }
    assert_eq!(counts_of(&lines), our_counts);
    assert_eq!(
        summary["message_count"].as_u64().unwrap() as usize,
        ours.len()
    );

    // NavAction: the run's decisions and probabilities, bit for bit.
    let acts = on(&lines, "/radae/action");
    assert_eq!(acts.len(), rows.len());
    for (a, (episode, action, want)) in acts.iter().zip(&rows) {
        let m = &a["msg"];
        assert_eq!(a["schema"], "radae_nav/msg/NavAction");
        assert_eq!(m["episode"], *episode);
        let letter = ["L", "S", "R"][m["move"].as_u64().unwrap() as usize];
        assert_eq!(letter, action, "{m}");
        assert!(
            same_bits(&f32s(&m["probabilities"]), want),
            "episode {episode}: foxglove {}, run {want:?}",
            m["probabilities"]
        );
    }

    // MoveLabels (the dense labels): Foxglove reads the verdicts our reader reads.
    let labels: Vec<MoveLabels> = ours
        .iter()
        .filter(|m| m.is::<MoveLabels>())
        .map(|m| m.decode::<MoveLabels>().unwrap())
        .collect();
    let fox = on(&lines, "/radae/move_labels");
    assert!(!labels.is_empty(), "the run recorded its labels");
    assert_eq!(fox.len(), labels.len());
    for (f, l) in fox.iter().zip(&labels) {
        assert_eq!(f["msg"]["free"], Value::from(l.free.to_vec()), "{f}");
    }

    // LaserScan: every range of every scan as our reader reads it, bit for bit.
    let scans: Vec<LaserScan> = ours
        .iter()
        .filter(|m| m.is::<LaserScan>())
        .map(|m| m.decode().unwrap())
        .collect();
    let fox_scans = on(&lines, "/scan");
    assert_eq!(fox_scans.len(), scans.len());
    assert!(scans.len() > 100, "{} scans", scans.len());
    for (f, s) in fox_scans.iter().zip(&scans) {
        let m = &f["msg"];
        assert!(same_bits(&f32s(&m["ranges"]), &s.ranges), "ranges differ");
        assert_eq!(m["header"]["stamp"]["sec"], s.header.stamp.sec);
        assert_eq!(m["header"]["stamp"]["nanosec"], s.header.stamp.nanosec);
        assert_eq!(f32_of(&m["angle_increment"]), s.angle_increment);
        assert_eq!(f32_of(&m["range_max"]), s.range_max);
    }
    assert_eq!(scans[0].ranges.len(), 1081);

    // Images: size, encoding and pixels (CRC-32 of the data).
    let images: Vec<Image> = ours
        .iter()
        .filter(|m| m.is::<Image>())
        .map(|m| m.decode().unwrap())
        .collect();
    let fox_images = on(&lines, "/camera/image_raw");
    assert_eq!(fox_images.len(), images.len());
    for (f, i) in fox_images.iter().zip(&images) {
        let m = &f["msg"];
        assert_eq!(
            (&m["width"], &m["height"], &m["encoding"], &m["step"]),
            (
                &Value::from(i.width),
                &Value::from(i.height),
                &Value::from(i.encoding.as_str()),
                &Value::from(i.step)
            )
        );
        assert_eq!(m["data"]["len"], i.data.len());
        assert_eq!(
            m["data"]["crc32"],
            crc32fast::hash(&i.data),
            "pixels differ"
        );
    }

    assert_broken_schema_fails(js.path(), &mcap, &[], dir.path());
}

const OUT_ENV: &str = "RADAE_TEST_BAG_OUT";
const N: usize = 30;
const BEAMS: usize = 181;

#[test]
fn foxglove_decodes_every_message_of_a_recorded_bag() {
    require_python(&pypi_python(), &["cyclonedds"]);
    let js = foxglove_reader();
    let dir = tempfile::tempdir().unwrap();
    let out = [(OUT_ENV, dir.path().as_os_str())];
    let netns = Isolation::Netns("foxglove");
    if isolated(
        netns,
        Duration::from_secs(120),
        &out,
        record_inside_namespace,
    ) == Side::Inside
    {
        return;
    }
    let bag = dir.path().join("run");
    let mcap = bag.join("run_0.mcap");
    // std_msgs/String is not one of our types, but `radae-nav record` knows std_msgs'
    // one-field wrappers: every channel decodes from the bag's own schemas.
    let (lines, summary) = foxglove_decode(js.path(), &mcap, &[]).unwrap_or_else(|e| panic!("{e}"));
    eprintln!("foxglove: {} messages, {}", lines.len(), summary["counts"]);
    // cyclonedds pads its samples to 4 bytes.
    assert_read_whole(
        &lines,
        &["/chatter", "/camera/image_raw", "/radae/action", "/scan"],
    );
    let counts = counts_of(&lines);
    for t in ["/radae/action", "/camera/image_raw", "/chatter", "/scan"] {
        assert_eq!(counts.get(t), Some(&N), "{t}: {counts:?}");
    }
    assert_eq!(counts.len(), 4, "{counts:?}");
    for c in summary["channels"].as_array().unwrap() {
        assert_eq!(c["empty_schema"], false, "{c}");
        assert_eq!(c["schema_encoding"], "ros2msg", "{c}");
    }

    // What bag_peer.py published.
    for (i, a) in on(&lines, "/radae/action").iter().enumerate() {
        let m = &a["msg"];
        assert_eq!(m["episode"], i);
        assert_eq!(m["move"], i % 3);
        assert_eq!(m["header"]["stamp"]["sec"], i);
        assert_eq!(m["header"]["frame_id"], "base_link");
        let want = [
            (i as f64 / 100.0) as f32,
            0.5,
            (1.0 - i as f64 / 100.0) as f32,
        ];
        assert!(
            same_bits(&f32s(&m["probabilities"]), &want),
            "{i}: {}",
            m["probabilities"]
        );
    }
    for (i, s) in on(&lines, "/scan").iter().enumerate() {
        let m = &s["msg"];
        assert_eq!(m["header"]["stamp"]["sec"], i);
        assert_eq!(m["header"]["frame_id"], "laser");
        let mut want: Vec<f32> = (0..BEAMS)
            .map(|k| (0.5 + 0.01 * ((i + k) % 100) as f64) as f32)
            .collect();
        want[0] = f32::INFINITY;
        want[1] = f32::NAN;
        assert!(same_bits(&f32s(&m["ranges"]), &want), "scan {i} ranges");
        let intensities: Vec<f32> = (0..BEAMS).map(|k| k as f32).collect();
        assert!(same_bits(&f32s(&m["intensities"]), &intensities));
        assert_eq!(f32_of(&m["range_max"]), 30.0);
    }
    for (i, c) in on(&lines, "/chatter").iter().enumerate() {
        assert_eq!(c["msg"]["data"], format!("hello {i}"));
    }
    for (i, im) in on(&lines, "/camera/image_raw").iter().enumerate() {
        let data: Vec<u8> = (0..32 * 24 * 3).map(|k| ((i + k) % 256) as u8).collect();
        assert_eq!(
            im["msg"]["data"]["crc32"],
            crc32fast::hash(&data),
            "image {i}"
        );
    }

    assert_broken_schema_fails(js.path(), &mcap, &[], dir.path());
}

/// Inside the namespace: bag_peer.py publishes N of each (scans too) to `radae-nav record`,
/// which SIGINT ends; the bag is left in $RADAE_TEST_BAG_OUT/run for the outer test.
fn record_inside_namespace() {
    let bag = PathBuf::from(std::env::var(OUT_ENV).unwrap()).join("run");
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_radae-nav"));
    cmd.args(["record", "--out", bag.to_str().unwrap()])
        .stdout(Stdio::null())
        .stderr(Stdio::inherit());
    let rec = Peer::spawn("radae-nav record", &mut cmd);
    let mut cmd = Command::new(pypi_python());
    cmd.arg(manifest_dir().join("tests/py/bag_peer.py"))
        .args([&N.to_string(), "0.05", "20", "scan"])
        .stderr(Stdio::inherit());
    let publisher = Peer::spawn("cyclonedds publisher", &mut cmd);
    assert!(
        publisher
            .wait_output(Duration::from_secs(40))
            .is_some_and(|o| o.status.success()),
        "the publisher failed"
    );
    let status = interrupt(rec, Duration::from_secs(20)).expect("recorder did not stop");
    assert!(status.success(), "radae-nav record failed: {status}");
    assert!(bag.join("run_0.mcap").is_file());
}
