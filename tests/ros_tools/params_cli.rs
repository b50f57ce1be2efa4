//! Every parameter declared, as ROS's own tools see it.
//!
//! ROS 2: safety_node, radae_node and sim_node in a network namespace this test creates,
//! against the genuine `ros2 param list/get/describe/set/dump` of ROS 2 Jazzy (rclpy over
//! rmw_fastrtps_cpp; the venv tests/ros2_venv.sh installs from the vendored ros2-cli, see
//! `support::ros2_venv`): every field of each node's settings listed with the value in
//! effect (a double given as 0.45 reads back 0.45), described with its range, read-only ones
//! refused with a reason, live ones applied, an unknown override named in a warning, and
//! `ros2 param dump` given back with `--params-file` starting the same settings.
//!
//! ROS 1: `rosparam get` on safety_node's private parameters reads the values in effect,
//! defaults included (Debian's roscore on loopback).

use crate::support::*;
use radae_nav::ros::nodes::{radae::RADAE_PARAMS, safety::SAFETY_PARAMS, sim::SIM_PARAMS};
use radae_nav::ros::params::ParamSpec;
use std::path::{Path, PathBuf};
use std::process::{Output, Stdio};
use std::time::{Duration, Instant};

#[test]
fn ros2_param_cli_sees_every_parameter() {
    if ros2_venv().is_none() {
        return;
    }
    isolated(
        Isolation::Netns("params-cli"),
        Duration::from_secs(420),
        &[],
        inside_namespace,
    );
}

/// One of our nodes on ROS 2 (Fast DDS's service mapping), its log in `dir/NAME.log`.
fn start(dir: &Path, exe: &str, name: &str, args: &[&str]) -> Peer {
    let log = std::fs::File::create(dir.join(format!("{name}.log"))).unwrap();
    let mut cmd = ros2_node_command(exe, name, None, &[]);
    cmd.env("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
        .args(args)
        .stdout(Stdio::null())
        .stderr(log);
    Peer::spawn(name, &mut cmd)
}

/// The three nodes; each `args` entry is (node, extra --ros-args).
fn start_all(dir: &Path, args: &[(&str, Vec<String>)]) -> Vec<Peer> {
    args.iter()
        .map(|(name, extra)| {
            let exe = match *name {
                "safety_node" => env!("CARGO_BIN_EXE_safety_node"),
                "radae_node" => env!("CARGO_BIN_EXE_radae_node"),
                _ => env!("CARGO_BIN_EXE_sim_node"),
            };
            let extra: Vec<&str> = extra.iter().map(String::as_str).collect();
            start(dir, exe, name, &extra)
        })
        .collect()
}

/// `ros2 param VERB ...` (`args` starts with "param") of the genuine venv through
/// `support::ros2_param`: retried when ros2param's wait for the node timed out, 60 s at
/// most a call (`--no-daemon` is always passed).
fn ros2(venv: &Path, dir: &Path, args: &[&str]) -> Output {
    assert_eq!(args[0], "param", "{args:?}");
    let rest: Vec<&str> = args[2..]
        .iter()
        .copied()
        .filter(|a| *a != "--no-daemon")
        .collect();
    ros2_param(venv, &[], dir, args[1], &rest)
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// `ros2 param list NODE` once it lists `probe` (discovery and the node's declarations
/// take a few seconds), within 60 s.
fn list_when_up(venv: &Path, dir: &Path, node: &str, probe: &str) -> Vec<String> {
    let end = Instant::now() + Duration::from_secs(60);
    loop {
        let o = ros2(venv, dir, &["param", "list", node, "--no-daemon"]);
        let names: Vec<String> = String::from_utf8_lossy(&o.stdout)
            .lines()
            .map(|l| l.trim().to_string())
            .filter(|l| !l.is_empty() && !l.ends_with(':'))
            .collect();
        if names.iter().any(|n| n == probe) {
            return names;
        }
        assert!(
            Instant::now() < end,
            "{node} never listed {probe}: {names:?}"
        );
        std::thread::sleep(Duration::from_secs(1));
    }
}

/// Asserts that `listed` holds every name of `specs` and use_sim_time.
fn lists_all(node: &str, listed: &[String], specs: &[ParamSpec]) {
    for s in specs {
        assert!(
            listed.iter().any(|n| n == s.name),
            "{node} does not list {}: {listed:?}",
            s.name
        );
    }
    assert!(listed.iter().any(|n| n == "use_sim_time"), "{listed:?}");
}

/// `ros2 param get NODE NAME`'s line.
fn get(venv: &Path, dir: &Path, node: &str, name: &str) -> String {
    let o = ros2(venv, dir, &["param", "get", node, name, "--no-daemon"]);
    text(&o).trim().to_string()
}

/// `ros2 param set NODE NAME VALUE`, whatever its answer.
fn set(venv: &Path, dir: &Path, node: &str, name: &str, value: &str) -> Output {
    ros2(
        venv,
        dir,
        &["param", "set", node, name, value, "--no-daemon"],
    )
}

/// `ros2 param dump NODE` into `dir/FILE`; the YAML text.
fn dump(venv: &Path, dir: &Path, node: &str, file: &str) -> String {
    let o = ros2(venv, dir, &["param", "dump", node, "--no-daemon"]);
    assert!(o.status.success(), "dump {node}: {}", text(&o));
    let yaml = String::from_utf8_lossy(&o.stdout).into_owned();
    std::fs::write(dir.join(file), &yaml).unwrap();
    yaml
}

fn stop_all(peers: Vec<Peer>) {
    for p in peers {
        let name = format!("{}", p.pid());
        let status = interrupt(p, Duration::from_secs(15))
            .unwrap_or_else(|| panic!("node {name} did not stop on SIGINT"));
        assert!(status.success(), "node {name} exit: {status}");
    }
}

fn log(dir: &Path, name: &str) -> String {
    std::fs::read_to_string(dir.join(format!("{name}.log"))).unwrap_or_default()
}

fn inside_namespace() {
    let venv: PathBuf = ros2_venv().expect("the venv was there outside");
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let s = |v: &[&str]| v.iter().map(|x| x.to_string()).collect::<Vec<_>>();
    let first = [
        (
            "safety_node",
            s(&["-p", "stop_distance:=0.45", "-p", "nonexistent_param:=3"]),
        ),
        ("radae_node", s(&["-p", "seed:=7"])),
        (
            "sim_node",
            s(&[
                "-p",
                "image_width:=64",
                "-p",
                "image_height:=48",
                "-p",
                "sim_speed:=2",
            ]),
        ),
    ];
    let peers = start_all(dir, &first);

    // list: every field of each node's settings, use_sim_time, and not the unknown one.
    let safety = list_when_up(&venv, dir, "/safety_node", "stop_distance");
    lists_all("safety_node", &safety, SAFETY_PARAMS);
    assert!(
        !safety.iter().any(|n| n == "nonexistent_param"),
        "{safety:?}"
    );
    let radae = list_when_up(&venv, dir, "/radae_node", "selection.mu1");
    lists_all("radae_node", &radae, RADAE_PARAMS);
    let sim = list_when_up(&venv, dir, "/sim_node", "sim_speed");
    lists_all("sim_node", &sim, SIM_PARAMS);

    // get: the value given, or the default, exactly; an integer given for a double is the
    // double the node uses.
    let t = Instant::now();
    assert_eq!(
        get(&venv, dir, "/safety_node", "stop_distance"),
        "Double value is: 0.45"
    );
    assert_eq!(
        get(&venv, dir, "/safety_node", "robot_radius"),
        "Double value is: 0.25"
    );
    assert_eq!(
        get(&venv, dir, "/radae_node", "selection.mu1"),
        "Double value is: 0.45"
    );
    assert_eq!(
        get(&venv, dir, "/radae_node", "selection.mu2"),
        "Double value is: 0.95"
    );
    assert_eq!(
        get(&venv, dir, "/radae_node", "layers"),
        "Integer value is: 3"
    );
    assert_eq!(
        get(&venv, dir, "/radae_node", "seed"),
        "Integer value is: 7"
    );
    assert_eq!(
        get(&venv, dir, "/radae_node", "method"),
        format!(
            "String value is: {}",
            radae_nav::method::Method::default().name()
        )
    );
    assert_eq!(
        get(&venv, dir, "/sim_node", "sim_speed"),
        "Double value is: 2.0"
    );
    assert_eq!(
        get(&venv, dir, "/sim_node", "image_width"),
        "Integer value is: 64"
    );
    println!("9 gets: {:.1?}", t.elapsed());

    // describe: the description, the range, read-only or live.
    let d = text(&ros2(
        &venv,
        dir,
        &[
            "param",
            "describe",
            "/radae_node",
            "selection.mu1",
            "--no-daemon",
        ],
    ));
    assert!(d.contains("Type: double"), "{d}");
    assert!(d.contains("Description: Eq. 5's mu1"), "{d}");
    assert!(
        d.contains("Min value: 0.0") && d.contains("Max value: 1.0"),
        "{d}"
    );
    assert!(
        !d.contains("Read only: true"),
        "a live parameter is read-only: {d}"
    );
    let d = text(&ros2(
        &venv,
        dir,
        &[
            "param",
            "describe",
            "/safety_node",
            "min_consecutive_beams",
            "--no-daemon",
        ],
    ));
    assert!(
        d.contains("Type: integer") && d.contains("Read only: true"),
        "{d}"
    );
    assert!(d.contains("Min value: 1"), "{d}");
    assert!(d.contains("Description: In-path beams"), "{d}");

    // set: refused with a reason on a read-only parameter; applied on a live one.
    let o = set(&venv, dir, "/safety_node", "stop_distance", "0.5");
    let t = text(&o);
    assert!(
        t.contains("Setting parameter failed") && t.contains("read-only"),
        "{t}"
    );
    assert_eq!(
        get(&venv, dir, "/safety_node", "stop_distance"),
        "Double value is: 0.45"
    );
    let o = set(&venv, dir, "/radae_node", "selection.mu1", "0.3");
    assert!(
        text(&o).contains("Set parameter successful"),
        "{}",
        text(&o)
    );
    assert_eq!(
        get(&venv, dir, "/radae_node", "selection.mu1"),
        "Double value is: 0.3"
    );
    let o = set(&venv, dir, "/radae_node", "selection.mu1", "1.5");
    assert!(
        text(&o).contains("Setting parameter failed"),
        "{}",
        text(&o)
    );

    // The unknown override is named in safety_node's log.
    let l = log(dir, "safety_node");
    assert!(
        l.contains("unknown parameter(s) ignored: nonexistent_param"),
        "safety_node's log:\n{l}"
    );

    // dump, restart with the dump as --params-file, dump again: the same settings.
    let names = ["safety_node", "radae_node", "sim_node"];
    let dumps: Vec<String> = names
        .iter()
        .map(|n| dump(&venv, dir, &format!("/{n}"), &format!("{n}.yaml")))
        .collect();
    assert!(dumps[0].contains("stop_distance: 0.45"), "{}", dumps[0]);
    assert!(!dumps[0].contains("nonexistent_param"), "{}", dumps[0]);
    assert!(dumps[1].contains("mu1: 0.3"), "{}", dumps[1]);
    stop_all(peers);
    let again: Vec<(&str, Vec<String>)> = names
        .iter()
        .map(|n| {
            let f = dir.join(format!("{n}.yaml")).display().to_string();
            (*n, vec!["--params-file".to_string(), f])
        })
        .collect();
    let peers = start_all(dir, &again);
    list_when_up(&venv, dir, "/safety_node", "stop_distance");
    list_when_up(&venv, dir, "/radae_node", "selection.mu1");
    list_when_up(&venv, dir, "/sim_node", "sim_speed");
    for (n, first) in names.iter().zip(&dumps) {
        let second = dump(&venv, dir, &format!("/{n}"), &format!("{n}.again.yaml"));
        assert_eq!(
            &second, first,
            "{n}: the dump changed through --params-file"
        );
        assert!(
            !log(dir, n).contains("unknown parameter"),
            "{n} found an unknown parameter in its own dump:\n{}",
            log(dir, n)
        );
    }
    stop_all(peers);
}

/// ROS 1: the values in effect are on the parameter server under the node's name.
#[test]
fn ros1_rosparam_reads_the_values_in_effect() {
    let core = Roscore::start();
    let dir = tempfile::tempdir().unwrap();
    let logf = dir.path().join("safety.log");
    let mut cmd = core.command(env!("CARGO_BIN_EXE_safety_node"));
    cmd.env("ROS_VERSION", "1")
        .args(["_stop_distance:=0.45", "_nonexistent_param:=3"])
        .stdin(Stdio::null())
        .stdout(std::fs::File::create(&logf).unwrap())
        .stderr(std::fs::File::create(dir.path().join("safety.err")).unwrap());
    let node = Peer::spawn("safety_node", &mut cmd);
    let get = |name: &str| {
        let o = core.tool("rosparam", &["get", name]);
        String::from_utf8_lossy(&o.stdout).trim().to_string()
    };
    let end = Instant::now() + Duration::from_secs(30);
    while get("/safety_node/watchdog_timeout").is_empty() {
        assert!(Instant::now() < end, "safety_node wrote no parameter");
        std::thread::sleep(Duration::from_millis(300));
    }
    assert_eq!(get("/safety_node/stop_distance"), "0.45");
    // 3 scan periods, exactly as the node computes them (0.07500000000000001).
    let watchdog = radae_nav::safety::SafetyConfig::default().watchdog_timeout;
    assert_eq!(get("/safety_node/watchdog_timeout"), format!("{watchdog}"));
    assert_eq!(get("/safety_node/laser_pose/x"), "0.2");
    assert_eq!(get("/safety_node/min_consecutive_beams"), "3");
    assert_eq!(get("/safety_node/diagnostics_period"), "1.0");
    let end = Instant::now() + Duration::from_secs(10);
    loop {
        let l = std::fs::read_to_string(&logf).unwrap_or_default()
            + &std::fs::read_to_string(dir.path().join("safety.err")).unwrap_or_default();
        if l.contains("unknown parameter(s) ignored: nonexistent_param") {
            break;
        }
        assert!(
            Instant::now() < end,
            "no warning for the unknown parameter:\n{l}"
        );
        std::thread::sleep(Duration::from_millis(300));
    }
    let status = interrupt(node, Duration::from_secs(15)).expect("safety_node stops");
    assert!(status.success(), "safety_node exit: {status}");
}

/// ROS 1: the values a node writes back to `~name` are deleted as it exits unless they were
/// given, so a restart with another method gets that method's presets, not the last run's
/// values read back as overrides (rosrun and roslaunch leave the private namespace as is).
#[test]
fn ros1_restart_with_another_method_gets_its_presets() {
    use radae_nav::method::Method;
    use radae_nav::ros::nodes::radae::RadaeParams;
    let core = Roscore::start();
    let dir = tempfile::tempdir().unwrap();
    let get = |name: &str| {
        let o = core.tool("rosparam", &["get", name]);
        String::from_utf8_lossy(&o.stdout).trim().to_string()
    };
    let preset = |m: Method, name: &str| match serde_json::to_value(RadaeParams::for_method(m))
        .unwrap()[name]
        .clone()
    {
        serde_json::Value::String(s) => s,
        v => v.to_string(),
    };
    for name in ["supervision", "escape"] {
        assert_ne!(
            preset(Method::Paper, name),
            preset(Method::Dense, name),
            "{name}"
        );
    }
    for method in ["paper", "dense"] {
        let mut cmd = core.command(env!("CARGO_BIN_EXE_radae_node"));
        cmd.env("ROS_VERSION", "1")
            .arg(format!("_method:={method}"))
            .stdin(Stdio::null())
            .stdout(std::fs::File::create(dir.path().join(format!("{method}.log"))).unwrap())
            .stderr(std::fs::File::create(dir.path().join(format!("{method}.err"))).unwrap());
        let node = Peer::spawn("radae_node", &mut cmd);
        let end = Instant::now() + Duration::from_secs(60);
        while get("/radae_node/supervision").is_empty() {
            assert!(
                Instant::now() < end,
                "radae_node ({method}) wrote no parameter"
            );
            std::thread::sleep(Duration::from_millis(300));
        }
        let m = if method == "paper" {
            Method::Paper
        } else {
            Method::Dense
        };
        for name in ["supervision", "escape"] {
            assert_eq!(
                get(&format!("/radae_node/{name}")),
                preset(m, name),
                "{method}: {name}"
            );
        }
        let status = interrupt(node, Duration::from_secs(15)).expect("radae_node stops");
        assert!(status.success(), "radae_node ({method}) exit: {status}");
        // What was given stays; what the node wrote back is gone.
        assert_eq!(get("/radae_node/method"), method);
        assert_eq!(get("/radae_node/supervision"), "", "{method}: left behind");
    }
}
