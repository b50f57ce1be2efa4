//! ROS 2 peers: the genuine Jazzy venv, its `ros2` CLI and rclpy, the colcon install trees,
//! the cyclonedds parameter client.

use super::*;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// (successful, reason) of each result of a set_parameters(_atomically) reply from
/// [`param_client`].
pub fn set_results(v: &serde_json::Value) -> Vec<(bool, String)> {
    v["results"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| {
            (
                r["successful"].as_bool().unwrap(),
                r["reason"].as_str().unwrap().to_string(),
            )
        })
        .collect()
}

/// Runs the cyclonedds parameter client (tests/support/param_peer.py) on `ops` against
/// `node` in `mapping` (`enhanced` or `cyclone`); one JSON value per op, or the client's
/// output if it failed (no reply within `timeout_s` seconds per call).
pub fn param_client(
    node: &str,
    mapping: &str,
    timeout_s: u32,
    ops: &serde_json::Value,
) -> Result<Vec<serde_json::Value>, String> {
    let mut cmd = Command::new(pypi_python());
    cmd.arg(manifest_dir().join("tests/support/param_peer.py"))
        .args([node, &timeout_s.to_string(), &ops.to_string(), mapping])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    let out = Peer::spawn("cyclonedds parameter client", &mut cmd)
        .wait_output(Duration::from_secs(u64::from(timeout_s) * 4 + 30))
        .expect("the parameter client did not finish");
    let text = String::from_utf8_lossy(&out.stdout);
    if !out.status.success() {
        return Err(format!(
            "parameter client failed: {}{}",
            text,
            String::from_utf8_lossy(&out.stderr)
        ));
    }
    Ok(text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{e}: {l}")))
        .collect())
}

/// The genuine ROS 2 Jazzy venv: rclpy 7.1.6 over rcl and rmw_fastrtps_cpp, the `ros2`
/// command line and the rosidl generators, installed by tests/ros2_venv.sh from the vendored
/// ros2-cli folder the test machine provides (../shared/vendor/ros2-cli):
/// $RADAE_ROS2_VENV, default /opt/radae_nav/ros2-jazzy. Missing, it fails the test under CI
/// ($CI set) and otherwise returns None after saying loudly that the test is skipped.
pub fn ros2_venv() -> Option<PathBuf> {
    let venv = PathBuf::from(
        std::env::var("RADAE_ROS2_VENV").unwrap_or_else(|_| "/opt/radae_nav/ros2-jazzy".into()),
    );
    if venv.join("bin/ros2").exists() && venv.join("bin/python").exists() {
        return Some(venv);
    }
    let msg = format!(
        "the genuine ROS 2 venv is missing at {} (tests/ros2_venv.sh installs it from \
         ../shared/vendor/ros2-cli)",
        venv.display()
    );
    assert!(std::env::var_os("CI").is_none(), "{msg}");
    eprintln!("SKIPPED: {msg}");
    None
}

/// `program` (e.g. `ros2`, `python`) of the venv, with the environment a sourced ROS 2
/// Jazzy shell has: AMENT_PREFIX_PATH (the wheels' share/ and ament index, after the
/// `overlays`, e.g. a colcon install tree with our messages), PATH, PYTHONPATH and
/// LD_LIBRARY_PATH of the overlays, RMW_IMPLEMENTATION=rmw_fastrtps_cpp, and logs under
/// `log_dir`. Run it inside a network namespace ([`Netns`], [`rerun_in_netns`]).
pub fn ros2_command(venv: &Path, program: &str, overlays: &[&Path], log_dir: &Path) -> Command {
    let join = |paths: Vec<PathBuf>| std::env::join_paths(paths).unwrap();
    let mut prefixes: Vec<PathBuf> = overlays.iter().map(|p| p.to_path_buf()).collect();
    prefixes.push(venv.to_path_buf());
    let mut path = vec![venv.join("bin")];
    path.extend(std::env::split_paths(
        &std::env::var_os("PATH").unwrap_or_default(),
    ));
    let py: Vec<PathBuf> = overlays
        .iter()
        .map(|p| p.join("lib/python3.11/site-packages"))
        .collect();
    let ld: Vec<PathBuf> = overlays.iter().map(|p| p.join("lib")).collect();
    let mut c = Command::new(venv.join("bin").join(program));
    c.env("AMENT_PREFIX_PATH", join(prefixes))
        .env("PATH", join(path))
        .env("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
        .env("ROS_LOG_DIR", log_dir)
        .env("ROS_HOME", log_dir)
        .env("PYTHONUNBUFFERED", "1")
        .env_remove("ROS_VERSION")
        .env_remove("PYTHONPATH");
    if !py.is_empty() {
        c.env("PYTHONPATH", join(py))
            .env("LD_LIBRARY_PATH", join(ld));
    }
    c
}

/// A node binary of this build on ROS 2 as `__node:=NAME`, with `params_file` (a file of
/// launch_configs/ros2, e.g. `sim_node.yaml`) when given and each of `params` as `-p`;
/// stdin closed. The caller adds arguments and output and spawns it.
pub fn ros2_node_command(
    exe: &str,
    name: &str,
    params_file: Option<&str>,
    params: &[&str],
) -> Command {
    let mut cmd = Command::new(exe);
    cmd.env("ROS_VERSION", "2")
        .args(["--ros-args", "-r", &format!("__node:={name}")])
        .stdin(Stdio::null());
    if let Some(f) = params_file {
        cmd.arg("--params-file")
            .arg(manifest_dir().join("launch_configs/ros2").join(f));
    }
    for p in params {
        cmd.args(["-p", p]);
    }
    cmd
}

/// [`ros2_node_command`] spawned with `params` and its output (stdout and stderr) in
/// `log`; OpenCV's own logging (camera_node) is kept to errors.
pub fn ros2_node_logged(exe: &str, name: &str, params: &[String], log: &Path) -> Peer {
    let params: Vec<&str> = params.iter().map(String::as_str).collect();
    let mut cmd = ros2_node_command(exe, name, None, &params);
    let file = std::fs::File::create(log).unwrap();
    cmd.env("OPENCV_LOG_LEVEL", "ERROR")
        .stdout(file.try_clone().unwrap())
        .stderr(file);
    Peer::spawn(name, &mut cmd)
}

/// [`ros2_node_command`] spawned: its stderr into `log` (or the test's stderr without one),
/// stdout discarded.
pub fn ros2_node(
    exe: &str,
    name: &str,
    params_file: Option<&str>,
    params: &[&str],
    log: Option<&Path>,
) -> Peer {
    let mut cmd = ros2_node_command(exe, name, params_file, params);
    cmd.stdout(Stdio::null());
    match log {
        Some(l) => cmd.stderr(std::fs::File::create(l).unwrap()),
        None => cmd.stderr(Stdio::inherit()),
    };
    Peer::spawn(name, &mut cmd)
}

/// Colcon install bases (each holding `radae_nav/`): ROS 2, and ROS 1 when asked for.
pub struct ColconInstalls {
    pub ros2: PathBuf,
    pub ros1: Option<PathBuf>,
}

/// The install trees scripts/test.sh built before the tests ($RADAE_ROS2_INSTALL, and
/// $RADAE_ROS1_INSTALL when `with_ros1`), or ones tests/colcon_build.sh builds now into
/// target/NAME (no `colcon test`; ROS 2 only unless `with_ros1`) with cargo `features`,
/// which must be the ones the running tests were built with so the binaries the build
/// leaves in the shared target directory are the ones the next `cargo test` expects.
pub fn colcon_installs(name: &str, features: &str, with_ros1: bool) -> ColconInstalls {
    let r2 = std::env::var("RADAE_ROS2_INSTALL").ok();
    let r1 = std::env::var("RADAE_ROS1_INSTALL").ok();
    match (r2, r1) {
        (Some(r2), Some(r1)) if with_ros1 => {
            return ColconInstalls {
                ros2: r2.into(),
                ros1: Some(r1.into()),
            }
        }
        (Some(r2), _) if !with_ros1 => {
            return ColconInstalls {
                ros2: r2.into(),
                ros1: None,
            }
        }
        _ => {}
    }
    let base = target_dir().join(name);
    let _ = std::fs::remove_dir_all(&base);
    let mut cmd = Command::new("bash");
    cmd.arg(manifest_dir().join("tests/colcon_build.sh"))
        .env("CARGO_TARGET_DIR", target_dir())
        .env("RADAE_CARGO_FEATURES", features)
        .env("RADAE_COLCON_NO_TEST", "1");
    let installs = if with_ros1 {
        let (ros2, ros1) = (base.join("ros2"), base.join("ros1"));
        cmd.env("RADAE_COLCON_ROS2_INSTALL", &ros2)
            .env("RADAE_COLCON_ROS1_INSTALL", &ros1);
        ColconInstalls {
            ros2,
            ros1: Some(ros1),
        }
    } else {
        cmd.env("RADAE_COLCON_ROS2_INSTALL", &base)
            .env("RADAE_COLCON_ROS2_ONLY", "1");
        ColconInstalls {
            ros2: base,
            ros1: None,
        }
    };
    let t = Instant::now();
    output_ok(&mut cmd, "tests/colcon_build.sh (install trees)");
    eprintln!("colcon install trees in {:?}", t.elapsed());
    installs
}

/// `ros2 param VERB ARGS` of the venv (the real CLI over rclpy, Fast DDS's request/reply
/// mapping), `--no-daemon`, with `overlays` (e.g. a colcon install tree), HOME and logs
/// under `dir`; printed, and returned with its exit status. Each call is a new DDS
/// participant, and ros2param waits a fixed time for the node's parameter services: on a
/// loaded machine discovery can take longer, which it reports as "... timed out" (or "Node
/// not found" for `list`); such an answer is retried (3 tries). `--timeout 10` is passed
/// where the verb takes it (all but list); each call is limited to 60 s.
pub fn ros2_param(
    venv: &Path,
    overlays: &[&Path],
    dir: &Path,
    verb: &str,
    args: &[&str],
) -> Output {
    for attempt in 1..=3 {
        let mut cmd = ros2_command(venv, "ros2", overlays, &dir.join("cli_log"));
        cmd.args(["param", verb, "--no-daemon"]);
        if matches!(
            verb,
            "get" | "set" | "describe" | "dump" | "load" | "delete"
        ) {
            cmd.args(["--timeout", "10"]);
        }
        cmd.args(args)
            .env("HOME", dir.join("home"))
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        let what = format!("ros2 param {verb} {}", args.join(" "));
        let out = Peer::spawn(&what, &mut cmd)
            .wait_output(Duration::from_secs(60))
            .unwrap_or_else(|| panic!("{what} did not end within 60 s"));
        let text = format!(
            "{}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
        println!("$ {what}\n{text}");
        let no_answer = text.contains("timed out") || text.contains("Node not found");
        if attempt < 3 && no_answer {
            eprintln!("{what}: no answer (attempt {attempt}); again");
            continue;
        }
        return out;
    }
    unreachable!()
}
