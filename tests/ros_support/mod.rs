//! Shared by the ROS conformance tests: real peers started and always cleaned up (Drop guards),
//! and clear failures when a peer is missing (scripts/install-test-deps.sh installs them).

#![allow(dead_code)]

use std::io::Read;
use std::net::{TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

/// Frames and checks for the camera_node tests (OpenCV writes the test media).
#[cfg(feature = "camera")]
pub mod camera_frames;

/// Debian's Python, which the ROS 1 tools and genmsg/genpy run on.
pub const DEBIAN_PYTHON: &str = "/usr/bin/python3";

/// Runs `cmd` to its end and returns its output; panics with its stdout and stderr,
/// headed by `what`, if it failed.
pub fn output_ok(cmd: &mut Command, what: &str) -> Output {
    let out = cmd
        .output()
        .unwrap_or_else(|e| panic!("{what} does not start: {e}"));
    assert!(
        out.status.success(),
        "{what}: {}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// Converts the rosbag2 bag `src` into the ROS 1 bag `dst` with PyPI `rosbags-convert` (an
/// independent writer of that format), passing `extra` on; panics with its output on failure.
pub fn rosbags_convert(src: &Path, dst: &Path, extra: &[&str]) {
    output_ok(
        Command::new("rosbags-convert")
            .arg("--src")
            .arg(src)
            .arg("--dst")
            .arg(dst)
            .args(extra),
        "rosbags-convert",
    );
}

/// Panics with an install hint unless `program` is on PATH.
pub fn require(program: &str) {
    let found = Command::new("sh")
        .args(["-c", &format!("command -v {program}")])
        .stdout(Stdio::null())
        .status()
        .map(|s| s.success())
        .unwrap_or(false);
    assert!(
        found,
        "test peer `{program}` is not installed: run scripts/install-test-deps.sh"
    );
}

/// Panics with an install hint unless `program probe...` exits 0.
pub fn require_run(program: &str, probe: &[&str]) {
    let ok = Command::new(program)
        .args(probe)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .map(|s| s.success())
        .unwrap_or(false);
    assert!(
        ok,
        "test peer `{program} {}` is missing or broken: run scripts/install-test-deps.sh",
        probe.join(" ")
    );
}

/// Panics with an install hint unless `python` can import `modules`.
pub fn require_python(python: &str, modules: &[&str]) {
    let code = modules
        .iter()
        .map(|m| format!("import {m}"))
        .collect::<Vec<_>>()
        .join("; ");
    require_run(python, &["-c", &code]);
}

/// The PyPI tools' Python: $RADAE_TEST_PYTHON, else `python3` on PATH.
pub fn pypi_python() -> String {
    std::env::var("RADAE_TEST_PYTHON").unwrap_or_else(|_| "python3".to_string())
}

/// A TCP port on 127.0.0.1 that was free a moment ago.
pub fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("no free port on 127.0.0.1")
}

/// The crate's root (where msg/ lives).
/// A catkin-like install prefix holding cargo-built node binaries: `prefix/.catkin`,
/// `prefix/lib/radae_nav/<node>` for each (name, executable) of `nodes`,
/// `prefix/share/radae_nav/{package.xml,launch_configs,msg}`: what roslaunch needs to find
/// the package after `source install/setup.bash`.
pub fn catkin_prefix(dir: &Path, nodes: &[(&str, &str)]) -> PathBuf {
    let prefix = dir.join("install");
    let lib = prefix.join("lib/radae_nav");
    let share = prefix.join("share/radae_nav");
    std::fs::create_dir_all(&lib).unwrap();
    std::fs::create_dir_all(&share).unwrap();
    std::fs::write(prefix.join(".catkin"), "").unwrap();
    for (name, exe) in nodes {
        std::os::unix::fs::symlink(exe, lib.join(name)).unwrap();
    }
    let src = manifest_dir();
    std::fs::copy(src.join("package.xml"), share.join("package.xml")).unwrap();
    for d in ["launch_configs", "msg"] {
        std::os::unix::fs::symlink(src.join(d), share.join(d)).unwrap();
    }
    prefix
}

/// The Hokuyo emulator `exe` (a UTM-30LX) serving on a pty at `pty`, once it says it is
/// serving; stopped with its process group when the returned peer is dropped.
pub fn hokuyo_emulator_on_pty(exe: &Path, pty: &Path) -> Peer {
    let mut cmd = Command::new(exe);
    cmd.args(["--model", "utm-30lx", "--pty", pty.to_str().unwrap()])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit());
    let mut emulator = Peer::spawn("hokuyo_emulator", &mut cmd);
    {
        use std::io::BufRead;
        let out = emulator.child.as_mut().unwrap().stdout.take().unwrap();
        let mut line = String::new();
        std::io::BufReader::new(out).read_line(&mut line).unwrap();
        assert!(line.starts_with("serving"), "hokuyo_emulator: `{line}`");
    }
    emulator
}

pub fn manifest_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// A child in its own process group, interrupted then killed (the whole group) on drop, so
/// nothing it spawned outlives the test.
pub struct Peer {
    pub child: Option<Child>,
    pub name: String,
}

impl Peer {
    /// Spawns `cmd` in a new process group.
    pub fn spawn(name: &str, cmd: &mut Command) -> Peer {
        use std::os::unix::process::CommandExt;
        let child = cmd.process_group(0).spawn().unwrap_or_else(|e| {
            panic!("cannot start {name}: {e} (run scripts/install-test-deps.sh)")
        });
        Peer {
            child: Some(child),
            name: name.to_string(),
        }
    }

    /// Waits up to `timeout` for exit; returns its output (stdout and stderr must be piped).
    pub fn wait_output(mut self, timeout: Duration) -> Option<Output> {
        let end = Instant::now() + timeout;
        let child = self.child.as_mut()?;
        loop {
            if let Ok(Some(status)) = child.try_wait() {
                let mut out = Vec::new();
                let mut err = Vec::new();
                if let Some(mut s) = child.stdout.take() {
                    let _ = s.read_to_end(&mut out);
                }
                if let Some(mut s) = child.stderr.take() {
                    let _ = s.read_to_end(&mut err);
                }
                self.child = None;
                return Some(Output {
                    status,
                    stdout: out,
                    stderr: err,
                });
            }
            if Instant::now() >= end {
                return None;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    /// Whether it already exited.
    pub fn exited(&mut self) -> bool {
        self.child
            .as_mut()
            .map(|c| matches!(c.try_wait(), Ok(Some(_))))
            .unwrap_or(true)
    }

    /// The process id (also its process group id).
    pub fn pid(&self) -> u32 {
        self.child.as_ref().map(|c| c.id()).unwrap_or(0)
    }
}

fn signal_group(pgid: u32, sig: &str) {
    let _ = Command::new("kill")
        .args([sig, "--", &format!("-{pgid}")])
        .stderr(Stdio::null())
        .status();
}

/// Whether any process of the group is still there (signal 0 only checks).
fn group_alive(pgid: u32) -> bool {
    // SAFETY: kill with signal 0 sends nothing; it only reports whether the group exists.
    unsafe { libc::kill(-(pgid as libc::pid_t), 0) == 0 }
}

impl Drop for Peer {
    fn drop(&mut self) {
        let Some(mut child) = self.child.take() else {
            return;
        };
        let pgid = child.id();
        if matches!(child.try_wait(), Ok(Some(_))) {
            // The leader is gone; make sure nothing of its group lingers.
            signal_group(pgid, "-KILL");
            return;
        }
        signal_group(pgid, "-INT");
        // Wait for the whole group, not just its leader: `rosbag record` is a Python
        // wrapper that exits on SIGINT at once while its `record` child is still closing
        // the bag (writing the index, renaming `.bag.active`). Killing the group when the
        // leader went would cut that short and leave no bag.
        let end = Instant::now() + Duration::from_secs(20);
        let mut reaped = false;
        while Instant::now() < end {
            if !reaped && matches!(child.try_wait(), Ok(Some(_))) {
                reaped = true;
            }
            if reaped && !group_alive(pgid) {
                return;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        signal_group(pgid, "-KILL");
        let _ = child.wait();
    }
}

/// Environment for ROS 1 tools talking to the test's master, all on loopback.
pub fn ros1_env(cmd: &mut Command, port: u16, home: &Path) {
    cmd.env("ROS_MASTER_URI", format!("http://127.0.0.1:{port}"))
        .env("ROS_IP", "127.0.0.1")
        .env("ROS_HOSTNAME", "127.0.0.1")
        .env("ROS_HOME", home)
        .env("ROS_LOG_DIR", home.join("log"))
        .env("PYTHONUNBUFFERED", "1");
}

/// Debian's roscore on 127.0.0.1 and a free port, stopped with its children on drop.
pub struct Roscore {
    pub port: u16,
    pub home: tempfile::TempDir,
    _peer: Peer,
}

impl Roscore {
    /// Starts roscore and waits (up to 30 s) until the master answers.
    pub fn start() -> Roscore {
        require("roscore");
        let home = tempfile::tempdir().expect("temp ROS_HOME");
        let port = free_port();
        let mut cmd = Command::new("roscore");
        cmd.args(["-p", &port.to_string()])
            .stdout(Stdio::null())
            .stderr(Stdio::null());
        ros1_env(&mut cmd, port, home.path());
        let peer = Peer::spawn("roscore", &mut cmd);
        let core = Roscore {
            port,
            home,
            _peer: peer,
        };
        let end = Instant::now() + Duration::from_secs(30);
        loop {
            // The master is up when the parameter server answers (rosout comes a bit later).
            if TcpStream::connect(("127.0.0.1", port)).is_ok()
                && core.tool("rosparam", &["get", "/run_id"]).status.success()
            {
                break;
            }
            assert!(
                Instant::now() < end,
                "roscore did not come up on port {port}"
            );
            std::thread::sleep(Duration::from_millis(300));
        }
        core
    }

    /// A ROS 1 command set up for this master.
    pub fn command(&self, program: &str) -> Command {
        let mut cmd = Command::new(program);
        ros1_env(&mut cmd, self.port, self.home.path());
        cmd
    }

    /// Runs a ROS 1 tool to completion.
    pub fn tool(&self, program: &str, args: &[&str]) -> Output {
        self.command(program)
            .args(args)
            .output()
            .unwrap_or_else(|e| panic!("cannot run {program}: {e}"))
    }

    /// Points this process's own environment at the master (for rosrust in the test).
    pub fn export_env(&self) {
        std::env::set_var("ROS_MASTER_URI", format!("http://127.0.0.1:{}", self.port));
        std::env::set_var("ROS_IP", "127.0.0.1");
        std::env::set_var("ROS_HOSTNAME", "127.0.0.1");
        std::env::set_var("ROS_HOME", self.home.path());
    }
}

/// A network namespace with only a multicast-capable loopback, deleted on drop: DDS
/// discovery multicasts, and it must never reach the host's interfaces.
pub struct Netns {
    pub name: String,
}

impl Netns {
    /// Creates the namespace (needs root and iproute2).
    pub fn create(tag: &str) -> Netns {
        require("ip");
        let name = format!("radae-{tag}-{}", std::process::id());
        let ns = Netns { name: name.clone() };
        let run = |args: &[&str]| {
            let out = Command::new("ip").args(args).output().expect("ip");
            assert!(
                out.status.success(),
                "ip {}: {} (network namespaces need root)",
                args.join(" "),
                String::from_utf8_lossy(&out.stderr)
            );
        };
        run(&["netns", "add", &name]);
        run(&["-n", &name, "link", "set", "lo", "up"]);
        run(&["-n", &name, "link", "set", "lo", "multicast", "on"]);
        run(&["-n", &name, "route", "add", "224.0.0.0/4", "dev", "lo"]);
        ns
    }

    /// `cmd args` to run inside the namespace.
    pub fn command(&self, program: &str) -> Command {
        let mut c = Command::new("ip");
        c.args(["netns", "exec", &self.name, program]);
        c
    }
}

impl Drop for Netns {
    fn drop(&mut self) {
        let _ = Command::new("ip")
            .args(["netns", "del", &self.name])
            .status();
    }
}

/// Whether this process runs inside a network namespace made by [`Netns`] (set by the
/// re-executing parent test).
pub const IN_NETNS: &str = "RADAE_TEST_IN_NETNS";

/// Python classes for our messages made with Debian's genpy (what catkin's
/// message_generation would install), under `out`; put `out` on PYTHONPATH for rostopic and
/// rosmsg to handle radae_nav types.
pub fn genpy_classes(out: &Path) -> PathBuf {
    const GENPY: &str = "/usr/lib/genpy/genmsg_py.py";
    assert!(
        Path::new(GENPY).exists(),
        "{GENPY} is missing: run scripts/install-test-deps.sh"
    );
    let msg_dir = manifest_dir().join("msg");
    let dest = out.join("radae_nav").join("msg");
    std::fs::create_dir_all(&dest).unwrap();
    let mut files: Vec<PathBuf> = std::fs::read_dir(&msg_dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "msg"))
        .collect();
    files.sort();
    let run = |args: Vec<String>| {
        let o = Command::new(DEBIAN_PYTHON)
            .arg(GENPY)
            .args(&args)
            .output()
            .expect("genpy");
        assert!(
            o.status.success(),
            "genpy {args:?}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    };
    let mut args = vec![
        "-p".to_string(),
        "radae_nav".to_string(),
        format!("-Iradae_nav:{}", msg_dir.display()),
        "-Istd_msgs:/usr/share/std_msgs/msg".to_string(),
        "-o".to_string(),
        dest.display().to_string(),
    ];
    args.extend(files.iter().map(|f| f.display().to_string()));
    run(args);
    run(vec![
        "--initpy".into(),
        "-p".into(),
        "radae_nav".into(),
        "-o".into(),
        dest.display().to_string(),
    ]);
    std::fs::write(out.join("radae_nav").join("__init__.py"), "").unwrap();
    out.to_path_buf()
}

/// Runs test `test` of the current test binary again inside a network namespace made for
/// it (`tag`; deleted afterwards), with [`IN_NETNS`] set so the test knows where it is, and
/// asserts that it passed within `timeout`. ROS 2 traffic then never leaves the namespace.
pub fn rerun_in_netns(tag: &str, test: &str, timeout: Duration) {
    rerun_in_netns_with(tag, test, timeout, &[]);
}

/// [`rerun_in_netns`] with extra environment variables for the test inside (e.g. where to
/// leave what it made for the outer test to check).
pub fn rerun_in_netns_with(
    tag: &str,
    test: &str,
    timeout: Duration,
    envs: &[(&str, &std::ffi::OsStr)],
) {
    let ns = Netns::create(tag);
    let exe = std::env::current_exe().unwrap();
    let mut cmd = ns.command(exe.to_str().unwrap());
    cmd.args(["--exact", test, "--nocapture", "--test-threads=1"])
        .env(IN_NETNS, &ns.name)
        .envs(envs.iter().copied());
    let child = Peer::spawn("test in namespace", &mut cmd);
    let out = child.wait_output(timeout).unwrap_or_else(|| {
        panic!(
            "the test inside the namespace did not finish in {} s",
            timeout.as_secs()
        )
    });
    assert!(out.status.success(), "the test inside the namespace failed");
}

/// A peer that prints one JSON object per line on stdout (tests/ros_support/*_peer*.py),
/// read on a thread so the test can wait for given lines while the peer runs.
pub struct JsonLines {
    pub peer: Peer,
    rx: std::sync::mpsc::Receiver<serde_json::Value>,
    /// Every line received so far, in order.
    pub seen: Vec<serde_json::Value>,
}

impl JsonLines {
    /// Spawns `cmd` with stdout piped.
    pub fn spawn(name: &str, cmd: &mut Command) -> JsonLines {
        cmd.stdin(Stdio::null()).stdout(Stdio::piped());
        let mut peer = Peer::spawn(name, cmd);
        let out = peer.child.as_mut().unwrap().stdout.take().unwrap();
        let (tx, rx) = std::sync::mpsc::channel();
        let who = name.to_string();
        std::thread::spawn(move || {
            use std::io::BufRead;
            for line in std::io::BufReader::new(out).lines() {
                let Ok(line) = line else { break };
                match serde_json::from_str(&line) {
                    Ok(v) => {
                        if tx.send(v).is_err() {
                            break;
                        }
                    }
                    Err(_) => eprintln!("{who}: {line}"),
                }
            }
        });
        JsonLines {
            peer,
            rx,
            seen: Vec::new(),
        }
    }

    /// Takes what arrived, waiting at most `wait` for the first line.
    pub fn pump(&mut self, wait: Duration) {
        if let Ok(v) = self.rx.recv_timeout(wait) {
            self.seen.push(v);
        }
        while let Ok(v) = self.rx.try_recv() {
            self.seen.push(v);
        }
    }

    /// Waits up to `timeout` for a line with `event`, panicking with `what` if none comes.
    pub fn wait_event(&mut self, event: &str, timeout: Duration, what: &str) -> serde_json::Value {
        self.wait_until(timeout, what, |seen| {
            seen.iter().rev().find(|v| v["event"] == event).cloned()
        })
    }

    /// Waits up to `timeout` until `done(&seen)` gives a value.
    pub fn wait_until<T>(
        &mut self,
        timeout: Duration,
        what: &str,
        done: impl Fn(&[serde_json::Value]) -> Option<T>,
    ) -> T {
        let end = Instant::now() + timeout;
        loop {
            if let Some(v) = done(&self.seen) {
                return v;
            }
            assert!(
                !self.peer.exited() || self.rx_pending(),
                "{}: exited while waiting for {what}",
                self.peer.name
            );
            assert!(
                Instant::now() < end,
                "{what}: not within {timeout:?} ({} lines from {})",
                self.seen.len(),
                self.peer.name
            );
            self.pump(Duration::from_millis(100));
        }
    }

    fn rx_pending(&mut self) -> bool {
        let before = self.seen.len();
        self.pump(Duration::from_millis(200));
        self.seen.len() > before
    }

    /// The lines with `event`.
    pub fn events(&self, event: &str) -> Vec<&serde_json::Value> {
        self.seen.iter().filter(|v| v["event"] == event).collect()
    }
}

/// Sends SIGINT to one process we started (by its id, not its group) and returns its exit
/// status if it ends within `timeout` (`None`: still running; the drop kills it).
pub fn interrupt(peer: Peer, timeout: Duration) -> Option<std::process::ExitStatus> {
    let pid = peer.pid() as i32;
    // SAFETY: kill(2) on the id of a child this test spawned and still owns.
    unsafe {
        libc::kill(pid, libc::SIGINT);
    }
    peer.wait_output(timeout).map(|o| o.status)
}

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

/// Runs the cyclonedds parameter client (tests/ros_support/param_peer.py) on `ops` against
/// `node` in `mapping` (`enhanced` or `cyclone`); one JSON value per op, or the client's
/// output if it failed (no reply within `timeout_s` seconds per call).
pub fn param_client(
    node: &str,
    mapping: &str,
    timeout_s: u32,
    ops: &serde_json::Value,
) -> Result<Vec<serde_json::Value>, String> {
    let mut cmd = Command::new(pypi_python());
    cmd.arg(manifest_dir().join("tests/ros_support/param_peer.py"))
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

/// The cargo target directory (a test binary is target/<profile>/deps/<name>).
pub fn target_dir() -> PathBuf {
    if let Ok(d) = std::env::var("CARGO_TARGET_DIR") {
        return PathBuf::from(d);
    }
    let exe = std::env::current_exe().unwrap();
    exe.ancestors().nth(3).unwrap().to_path_buf()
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
