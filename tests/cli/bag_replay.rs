//! `radae-nav replay` on a recorded run, from a ROS 2 bag and from a ROS 1 bag.
//!
//! The run is made here: the embedded simulator and safety layer execute random moves, and
//! what radae_nav's nodes publish (camera images standing at each pose, the NavAction of
//! each move, its MoveStatus) is written to a rosbag2 MCAP bag with the recorder's writer.
//! PyPI `rosbags-convert` turns it into a ROS 1 bag (an independent writer of that format).
//! Replaying either gives the same episodes, bumps and metrics.

use crate::support::*;
use radae_nav::action::Action;
use radae_nav::bag::rosbag2::{BagWriter, OfferedQos, TopicInfo};
use radae_nav::experiment::driver::SimDriver;
use radae_nav::experiment::replay::{replay, ReplayOptions};
use radae_nav::experiment::runner::default_safety;
use radae_nav::ros::msg::radae_nav::{MoveStatus, NavAction};
use radae_nav::ros::msg::sensor_msgs::Image;
use radae_nav::ros::msg::to_cdr;
use radae_nav::ros::{convert, Message};
use radae_nav::sim::Simulator;
use rand::{Rng, SeedableRng};
use std::path::Path;
use std::process::Command;

const EPISODES: usize = 60;

fn topic<M: Message>(name: &str) -> TopicInfo {
    TopicInfo::of::<M>(name, OfferedQos::default())
}

/// A random-policy run in the indoor world, as the nodes would publish it. Returns the bumps.
fn write_run(dir: &Path) -> Vec<bool> {
    let sim = Simulator::builtin("indoor", 0, 7).unwrap();
    let mut drv = SimDriver::new(sim, default_safety());
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let mut bag = BagWriter::create(dir).unwrap();
    let img = bag.add_topic(topic::<Image>("/camera/image_raw")).unwrap();
    let act = bag.add_topic(topic::<NavAction>("/radae/action")).unwrap();
    let st = bag
        .add_topic(topic::<MoveStatus>("/safety/move_status"))
        .unwrap();
    let mut t: u64 = 1_700_000_000_000_000_000;
    let mut bumps = Vec::new();
    for ep in 0..EPISODES as u32 {
        for _ in 0..5 {
            let mut frame = drv.sim.render_rgb(128, 96);
            frame.stamp = t as f64 * 1e-9;
            let m = convert::image_to_msg(&frame, "camera");
            bag.write(img, t, t, &to_cdr(&m).unwrap()).unwrap();
            t += 100_000_000;
        }
        let action = Action::ALL[rng.random_range(0..3)];
        let a = NavAction {
            episode: ep,
            r#move: action.index() as u8,
            rule: NavAction::RULE_RANDOM_ALL,
            probabilities: [0.5; 3],
            ..Default::default()
        };
        bag.write(act, t, t, &to_cdr(&a).unwrap()).unwrap();
        let out = drv.execute(action);
        t += 1_000_000_000;
        let status = |s| MoveStatus {
            episode: ep,
            r#move: action.index() as u8,
            status: s,
            ..Default::default()
        };
        if out.bumped {
            let m = status(MoveStatus::STATUS_BUMPED);
            bag.write(st, t, t, &to_cdr(&m).unwrap()).unwrap();
            t += 500_000_000;
            let m = status(MoveStatus::STATUS_REVERSE_FINISHED);
            bag.write(st, t, t, &to_cdr(&m).unwrap()).unwrap();
        } else {
            let m = status(MoveStatus::STATUS_COMPLETED);
            bag.write(st, t, t, &to_cdr(&m).unwrap()).unwrap();
        }
        t += 100_000_000;
        bumps.push(out.bumped);
        // As the experiment (and radae_node) do: three bumps in a row call for a turn around.
        if bumps.len() >= 3 && bumps[bumps.len() - 3..].iter().all(|&b| b) {
            drv.recover(std::f64::consts::PI);
            t += 2_000_000_000;
        }
    }
    bag.finish().unwrap();
    bumps
}

/// `bag` compressed by Debian's `rosbag compress FLAG` into `dir`; checks with `rosbag info`
/// that its chunks are compressed as asked.
fn rosbag_compress(bag: &Path, flag: &str, dir: &Path) -> std::path::PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    output_ok(
        Command::new("rosbag")
            .args(["compress", "-q", flag, "--output-dir"])
            .arg(dir)
            .arg(bag),
        "rosbag compress",
    );
    let packed = dir.join(bag.file_name().unwrap());
    let info = output_ok(
        Command::new("rosbag").arg("info").arg(&packed),
        "rosbag info",
    );
    let info = String::from_utf8_lossy(&info.stdout);
    let compression = flag.trim_start_matches('-');
    assert!(
        info.lines()
            .any(|l| l.starts_with("compression:") && l.contains(compression)),
        "{info}"
    );
    packed
}

#[test]
fn replay_ros2_and_ros1_bags() {
    require("rosbags-convert");
    require_python(DEBIAN_PYTHON, &["rosbag", "roslz4"]);
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    let bumps = write_run(&dir);
    let n_bumps = bumps.iter().filter(|&&b| b).count();
    assert!(n_bumps > 3 && n_bumps < EPISODES, "{n_bumps} bumps");

    let opts = ReplayOptions {
        layers: 1,
        ..Default::default()
    };
    let r2 = replay(&dir, &opts).unwrap();
    assert_eq!(r2.episodes.len(), EPISODES);
    assert_eq!(
        r2.episodes.iter().map(|e| e.bumped).collect::<Vec<_>>(),
        bumps
    );
    assert!(r2.episodes.iter().all(|e| e.images.len() == 5));
    let run = &r2.results.runs[0];
    assert_eq!(run.bumps, n_bumps);
    assert_eq!(run.l_nw_windows.len(), EPISODES / 25);
    let first: usize = bumps[..25].iter().filter(|&&b| b).count();
    assert_eq!(run.l_nw_windows[0], first as f64 * 4.0);
    // The recorded run's L_W: every bump weighs its recorded p = 0.5.
    assert!((r2.recorded_l_w_windows[0] - first as f64 * 2.0).abs() < 1e-9);
    assert!(run.layer_sizes.last().is_some_and(|s| s.len() == 1));
    assert_eq!(r2.counts.1 as usize, EPISODES * 5, "every image used");

    // The same run as a ROS 1 bag (rosbags-convert), replayed: the same figures.
    let ros1 = tmp.path().join("run.bag");
    rosbags_convert(&dir, &ros1, &[]);
    let r1 = replay(&ros1, &opts).unwrap();
    assert_eq!(r1.episodes, r2.episodes);
    assert_eq!(r1.results.runs[0].l_nw_windows, run.l_nw_windows);
    assert_eq!(r1.results.runs[0].l_w_windows, run.l_w_windows);
    assert_eq!(r1.results.runs[0].layer_sizes, run.layer_sizes);

    // Robots record with `rosbag record --lz4` or `--bz2`: the same bag compressed by
    // Debian's rosbag replays to the same episodes.
    for (flag, compression) in [("--lz4", "lz4"), ("--bz2", "bz2")] {
        let packed = rosbag_compress(&ros1, flag, &tmp.path().join(compression));
        assert_eq!(
            replay(&packed, &opts).unwrap().episodes,
            r2.episodes,
            "{compression}"
        );
    }

    // The command prints the windows and the experiment's table.
    let out = Command::new(env!("CARGO_BIN_EXE_radae-nav"))
        .args([
            "replay",
            ros1.to_str().unwrap(),
            "--layers",
            "1",
            "--model",
            "lr",
        ])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    eprintln!("{text}");
    assert!(
        text.contains(&format!("{EPISODES} episodes, {n_bumps} bumps")),
        "{text}"
    );
    assert!(text.contains("L_NW %") && text.contains("lr"), "{text}");
    let bad = Command::new(env!("CARGO_BIN_EXE_radae-nav"))
        .args(["replay", tmp.path().join("nothing").to_str().unwrap()])
        .output()
        .unwrap();
    assert!(!bad.status.success());
}

/// Our ROS 1 reader on bags written by Debian's `rosbag` (the reference ROS 1 writer): many
/// chunks, connection records inside them and in the index; bz2 and lz4 chunks, written by
/// rosbag itself and by `rosbag compress`, read message for message as the plain bag.
#[test]
fn reads_bags_written_by_debian_rosbag() {
    require_python(DEBIAN_PYTHON, &["rosbag", "genpy", "roslz4"]);
    let tmp = tempfile::tempdir().unwrap();
    let classes = genpy_classes(&tmp.path().join("py"));
    let write = |name: &str, compression: &str| {
        let path = tmp.path().join(name);
        output_ok(
            Command::new(DEBIAN_PYTHON)
                .arg(manifest_dir().join("tests/py/ros1_bag_write.py"))
                .args([path.to_str().unwrap(), "50", compression])
                .env("PYTHONPATH", &classes),
            "ros1_bag_write.py",
        );
        path
    };
    let plain = write("plain.bag", "none");
    let msgs: Vec<_> = radae_nav::bag::reader::messages(&plain)
        .unwrap()
        .collect::<Result<_, _>>()
        .unwrap();
    assert_eq!(msgs.len(), 51);
    let acts: Vec<NavAction> = msgs
        .iter()
        .filter(|m| m.is::<NavAction>())
        .map(|m| m.decode().unwrap())
        .collect();
    assert_eq!(acts.len(), 50);
    for (i, a) in acts.iter().enumerate() {
        assert_eq!((a.episode as usize, a.r#move as usize), (i, i % 3));
        // Python computes in double and rounds once to float32.
        let p = i as f64 / 100.0;
        assert_eq!(a.probabilities, [p as f32, 0.5, (1.0 - p) as f32]);
        assert_eq!(
            (a.header.stamp.sec as usize, a.header.stamp.nanosec),
            (i, 500)
        );
        assert_eq!(a.header.frame_id, "base_link");
    }
    assert_eq!(msgs[0].time_ns, 1_000_000_000_000);
    assert!(msgs
        .iter()
        .any(|m| m.topic == "/chatter" && m.type_name == "std_msgs/String"));

    let read = |p: &Path| -> Vec<_> {
        radae_nav::bag::reader::messages(p)
            .unwrap()
            .collect::<Result<_, _>>()
            .unwrap_or_else(|e| panic!("{}: {e}", p.display()))
    };
    for compression in ["bz2", "lz4"] {
        let written = write(&format!("{compression}.bag"), compression);
        assert_eq!(read(&written), msgs, "written with {compression}");
        let packed = rosbag_compress(
            &plain,
            &format!("--{compression}"),
            &tmp.path().join(compression),
        );
        assert_eq!(read(&packed), msgs, "rosbag compress --{compression}");
    }
}
