//! hokuyo_node end to end on ROS 1: Debian's roscore on a free loopback port, the
//! `hokuyo_emulator` binary (UTM-30LX) on a free loopback TCP port, `hokuyo_node` with
//! `_ip_address:=127.0.0.1 _ip_port:=PORT`, and `rostopic echo` as the independent client.
//! Checks a full UTM-30LX scan (1081 ranges, -2.356..2.356 rad) in `laser_frame_id`, the
//! /diagnostics status with the device identity, and that after the emulator is killed and
//! restarted scans resume without restarting the node.
//!
//! Fails (does not skip) when roscore or rostopic are missing.

use crate::support::*;
use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

/// Starts the emulator on 127.0.0.1:`port` and waits for its ready line.
fn emulator(port: u16) -> Peer {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_hokuyo_emulator"));
    cmd.args(["--model", "utm-30lx", "--tcp", &format!("127.0.0.1:{port}")])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit());
    let mut peer = Peer::spawn("hokuyo_emulator", &mut cmd);
    let out = peer.child.as_mut().unwrap().stdout.take().unwrap();
    let mut line = String::new();
    BufReader::new(out).read_line(&mut line).unwrap();
    assert!(
        line.starts_with("listening on"),
        "hokuyo_emulator did not come up on port {port}: `{line}`"
    );
    peer
}

/// `rostopic echo -n 1 topic`, or a clear failure after `timeout`.
fn echo_one(core: &Roscore, topic: &str, timeout: Duration) -> String {
    let mut cmd = core.command("rostopic");
    cmd.args(["echo", "-n", "1", topic])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    let out = Peer::spawn("rostopic echo", &mut cmd)
        .wait_output(timeout)
        .unwrap_or_else(|| panic!("no message on {topic} within {timeout:?}"));
    assert!(
        out.status.success(),
        "rostopic echo {topic}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// The value of the first `key: value` line (YAML from rostopic), trimmed: genpy pads
/// `nsecs` to nine columns.
fn field<'a>(yaml: &'a str, key: &str) -> &'a str {
    yaml.lines()
        .find_map(|l| l.trim_start().strip_prefix(&format!("{key}:")))
        .map(str::trim)
        .filter(|v| !v.is_empty())
        .unwrap_or_else(|| panic!("no `{key}` in\n{}", &yaml[..yaml.len().min(2000)]))
}

/// Checks one echoed scan; returns its stamp in seconds.
fn check_scan(yaml: &str) -> f64 {
    let ranges = field(yaml, "ranges");
    let n = ranges
        .trim_matches(|c| c == '[' || c == ']')
        .split(',')
        .count();
    assert_eq!(n, 1081, "UTM-30LX scans have 1081 ranges");
    let amin: f64 = field(yaml, "angle_min").parse().unwrap();
    let amax: f64 = field(yaml, "angle_max").parse().unwrap();
    assert!((amin + 2.356).abs() < 2e-3, "angle_min {amin}");
    assert!((amax - 2.356).abs() < 2e-3, "angle_max {amax}");
    assert_eq!(
        field(yaml, "frame_id").trim_matches(['"', '\'']),
        "test_laser"
    );
    let secs: f64 = field(yaml, "secs").parse().unwrap();
    let nsecs: f64 = field(yaml, "nsecs").parse().unwrap();
    secs + nsecs * 1e-9
}

fn wall() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap()
        .as_secs_f64()
}

#[test]
fn hokuyo_node_publishes_and_survives_a_device_restart() {
    require("roscore");
    require("rostopic");
    let core = Roscore::start();
    let port = free_port();
    let emu = emulator(port);

    let mut cmd = core.command(env!("CARGO_BIN_EXE_hokuyo_node"));
    cmd.args([
        "__name:=hokuyo_node",
        "_ip_address:=127.0.0.1",
        &format!("_ip_port:={port}"),
        "_laser_frame_id:=test_laser",
    ])
    .env("ROS_VERSION", "1")
    .stdin(Stdio::null())
    .stdout(Stdio::null())
    .stderr(Stdio::inherit());
    let mut node = Peer::spawn("hokuyo_node", &mut cmd);

    let yaml = echo_one(&core, "/scan", Duration::from_secs(30));
    check_scan(&yaml);

    let diag = echo_one(&core, "/diagnostics", Duration::from_secs(15));
    assert!(diag.contains("hokuyo_node: Hokuyo laser"), "{diag}");
    assert!(
        diag.contains("UTM-30LX"),
        "device identity missing:\n{diag}"
    );
    assert!(diag.contains("scans_dropped"), "{diag}");
    assert!(diag.contains("scans_corrupted"), "{diag}");

    // The device goes away: the node stays up.
    drop(emu);
    std::thread::sleep(Duration::from_millis(1500));
    assert!(
        !node.exited(),
        "hokuyo_node exited when the device went away"
    );
    let diag = echo_one(&core, "/diagnostics", Duration::from_secs(15));
    assert!(
        diag.contains("Disconnected") || diag.contains("Connecting"),
        "diagnostics should report the lost device:\n{diag}"
    );

    // The device returns on the same port: scans resume without a restart.
    let restarted = wall();
    let t0 = Instant::now();
    let _emu = emulator(port);
    let yaml = echo_one(&core, "/scan", Duration::from_secs(20));
    let stamp = check_scan(&yaml);
    assert!(
        stamp > restarted - 0.5,
        "scan stamped {stamp} is from before the restart at {restarted}"
    );
    eprintln!(
        "scans resumed {:?} after the emulator restart",
        t0.elapsed()
    );
    assert!(!node.exited(), "hokuyo_node exited");
}
