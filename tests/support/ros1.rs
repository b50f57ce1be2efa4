//! ROS 1 peers: roscore on 127.0.0.1 and a free port, a catkin-like install prefix, genpy
//! classes of our messages, the Hokuyo emulator on a pty, rosbags-convert.

use super::*;
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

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
