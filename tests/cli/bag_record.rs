//! `radae-nav record` against an independent DDS publisher (PyPI cyclonedds), checked with
//! independent readers: PyPI `rosbags` reads the bag directory in full with the values sent,
//! `rosbags-convert` turns it into a ROS 1 bag that rosbags reads back, and a recorder killed
//! with SIGKILL leaves an MCAP that PyPI `mcap` reads up to its last chunk. Our own reader
//! (used by `radae-nav replay`) reads the same bags.
//!
//! DDS multicasts on every interface, so the test re-runs itself inside a network namespace
//! with only loopback, created here and deleted afterwards (also on failure).

use crate::support::*;
use radae_nav::bag::reader::messages;
use radae_nav::ros::msg::radae_nav::NavAction;
use radae_nav::ros::msg::sensor_msgs::Image;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const N: usize = 40;

#[test]
fn record_reads_back_with_rosbags() {
    let py = pypi_python();
    require_python(&py, &["cyclonedds", "rosbags", "mcap", "mcap_ros2"]);
    require("rosbags-convert");
    require("rosbag");
    isolated(
        Isolation::Netns("bag"),
        Duration::from_secs(150),
        &[],
        inside_namespace,
    );
}

fn peer(count: usize, period: f64) -> Peer {
    let mut cmd = Command::new(pypi_python());
    cmd.arg(manifest_dir().join("tests/py/bag_peer.py"))
        .args([count.to_string(), period.to_string(), "20".to_string()])
        .stderr(Stdio::inherit());
    Peer::spawn("cyclonedds publisher", &mut cmd)
}

fn recorder(out: &Path, duration: Option<f64>) -> Peer {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_radae-nav"));
    cmd.args(["record", "--verbose", "--out", out.to_str().unwrap()]);
    if let Some(d) = duration {
        cmd.args(["--duration", &d.to_string()]);
    }
    cmd.stdout(Stdio::piped()).stderr(Stdio::piped());
    Peer::spawn("radae-nav record", &mut cmd)
}

fn check(args: &[&str]) -> serde_json::Value {
    let out = output_ok(
        Command::new(pypi_python())
            .arg(manifest_dir().join("tests/py/bag_check.py"))
            .args(args),
        &format!("bag_check.py {args:?}"),
    );
    serde_json::from_slice(&out.stdout).expect("bag_check.py prints JSON")
}

fn inside_namespace() {
    let tmp = tempfile::tempdir().unwrap();

    // 1. A whole recording: recorder first, the publisher waits until it is matched; when
    //    the publisher is done, SIGINT ends the recording and the bag is finished.
    let bag = tmp.path().join("run");
    let rec = recorder(&bag, None);
    let publisher = peer(N, 0.05);
    assert!(
        publisher
            .wait_output(Duration::from_secs(40))
            .is_some_and(|o| o.status.success()),
        "the publisher failed"
    );
    let status = Command::new("kill")
        .args(["-INT", &rec.pid().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    let out = rec
        .wait_output(Duration::from_secs(20))
        .expect("recorder did not stop on SIGINT");
    let stdout = String::from_utf8_lossy(&out.stdout);
    eprintln!("{stdout}{}", String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "radae-nav record failed");
    assert!(stdout.contains("/radae/action"), "{stdout}");

    let meta = std::fs::read_to_string(bag.join("metadata.yaml")).unwrap();
    assert!(meta.contains("version: 9") && meta.contains("storage_identifier: mcap"));
    assert!(bag.join("run_0.mcap").exists());
    let seen = check(&["rosbags", bag.to_str().unwrap(), &N.to_string()]);
    eprintln!("rosbags: {seen}");
    assert_eq!(seen["actions"], N);
    // std_msgs/String is not one of our types: recorded all the same (raw CDR, named type,
    // std_msgs' own one-line schema), and rosbags decodes it.
    assert_eq!(seen["chatter"], N, "{seen}");

    // Our reader gives the same values.
    let msgs: Vec<_> = messages(&bag)
        .unwrap()
        .collect::<Result<_, _>>()
        .expect("a finished bag reads without error");
    let acts: Vec<NavAction> = msgs
        .iter()
        .filter(|m| m.is::<NavAction>())
        .map(|m| m.decode().unwrap())
        .collect();
    assert_eq!(acts.len(), N);
    assert_eq!(acts[7].episode, 7);
    assert_eq!(acts[7].probabilities, [0.07, 0.5, 0.93]);
    let img: Image = msgs
        .iter()
        .find(|m| m.is::<Image>())
        .unwrap()
        .decode()
        .unwrap();
    let chatter: Vec<_> = msgs.iter().filter(|m| m.topic == "/chatter").collect();
    assert_eq!(chatter.len(), N);
    assert_eq!(chatter[0].type_name, "std_msgs/String");
    // CDR string: length 8 ("hello 0" + NUL) after the 4-byte encapsulation header.
    assert_eq!(
        &chatter[0].data[..],
        b"\x00\x01\x00\x00\x08\x00\x00\x00hello 0\x00"
    );
    assert_eq!(
        (img.width, img.height, img.data.len()),
        (32, 24, 32 * 24 * 3)
    );

    // 2. rosbags-convert to a ROS 1 bag, read by rosbags and by our ROS 1 reader.
    let ros1 = tmp.path().join("run.bag");
    // Only our own types are compared in the ROS 1 bag.
    rosbags_convert(&bag, &ros1, &["--exclude-topic", "/chatter"]);
    let seen = check(&["ros1", ros1.to_str().unwrap(), &N.to_string()]);
    eprintln!("rosbags (ROS 1): {seen}");
    // Debian's `rosbag info` lists it with the md5sums rosrust (and genmsg) give our types.
    let info = Command::new("rosbag")
        .args(["info", ros1.to_str().unwrap()])
        .env("ROS_HOME", tmp.path())
        .output()
        .expect("rosbag info");
    let info = String::from_utf8_lossy(&info.stdout);
    eprintln!("{info}");
    for t in ["radae_nav/NavAction", "sensor_msgs/Image"] {
        let md5 = radae_nav::ros::msg::catalog()
            .into_iter()
            .find(|i| i.type_name == t)
            .unwrap()
            .ros1_md5sum;
        assert!(
            info.lines()
                .any(|l| l.contains(t) && l.contains(&format!("[{md5}]"))),
            "{t} [{md5}] not in:\n{info}"
        );
    }
    assert!(info.contains("40 msgs"), "{info}");
    let acts1: Vec<NavAction> = messages(&ros1)
        .unwrap()
        .map(|m| m.unwrap())
        .filter(|m| m.is::<NavAction>())
        .map(|m| m.decode().unwrap())
        .collect();
    assert_eq!(acts1.len(), N);
    assert_eq!(acts1[7].probabilities, acts[7].probabilities);
    assert_eq!(acts1[7].header, acts[7].header);

    // 3. SIGKILL mid-recording: the MCAP is readable up to its last chunk.
    let bag2 = tmp.path().join("killed");
    let mut rec = recorder(&bag2, None);
    let publisher2 = peer(400, 0.02);
    let t0 = Instant::now();
    let mcap = bag2.join("killed_0.mcap");
    // Wait for recorded data to reach the file, then kill without warning.
    while Instant::now() < t0 + Duration::from_secs(20)
        && std::fs::metadata(&mcap).map_or(0, |m| m.len()) < 200_000
    {
        std::thread::sleep(Duration::from_millis(50));
    }
    std::thread::sleep(Duration::from_millis(700));
    rec.child.as_mut().unwrap().kill().unwrap(); // SIGKILL
    let _ = rec.child.as_mut().unwrap().wait();
    drop(publisher2);
    let cut = check(&["truncated", mcap.to_str().unwrap()]);
    eprintln!("mcap (truncated): {cut}");
    let eps: Vec<u64> = cut["episodes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e.as_u64().unwrap())
        .collect();
    assert!(
        eps.len() >= 10,
        "only {} messages survived: {cut}",
        eps.len()
    );
    assert!(
        eps.iter().enumerate().all(|(i, &e)| e == i as u64),
        "the surviving messages are the first ones, in order: {eps:?}"
    );
    // Our reader: a prefix of the messages too, then an error about the cut.
    let ours: Vec<_> = messages(&bag2).unwrap().collect();
    let ok: Vec<u32> = ours
        .iter()
        .filter_map(|m| m.as_ref().ok())
        .filter(|m| m.is::<NavAction>())
        .map(|m| m.decode::<NavAction>().unwrap().episode)
        .collect();
    eprintln!("ours (truncated): {} actions", ok.len());
    assert!(ok.len() >= 10 && ok.iter().enumerate().all(|(i, &e)| e == i as u32));
    assert!(ours.last().unwrap().is_err(), "a cut file ends in an error");
    // metadata.yaml was written at the start (and at intervals), atomically.
    assert!(std::fs::read_to_string(bag2.join("metadata.yaml"))
        .unwrap()
        .contains("rosbag2_bagfile_information"));

    // 4. --duration with nothing to record: stops on time, leaving a valid empty bag.
    let bag3 = tmp.path().join("empty");
    let t0 = Instant::now();
    let out = recorder(&bag3, Some(2.0))
        .wait_output(Duration::from_secs(20))
        .expect("recorder did not stop after --duration");
    assert!(out.status.success());
    assert!(t0.elapsed() >= Duration::from_secs(2));
    let empty = check(&["truncated", bag3.join("empty_0.mcap").to_str().unwrap()]);
    assert_eq!(empty["error"], serde_json::Value::Null, "{empty}");
    assert!(std::fs::read_to_string(bag3.join("metadata.yaml"))
        .unwrap()
        .contains("message_count: 0"));
}
