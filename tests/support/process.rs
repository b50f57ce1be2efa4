//! Processes the tests start: peers always cleaned up (Drop guards), their output read, and
//! clear failures when a peer is missing (scripts/install-test-deps.sh installs them).

use std::io::Read;
use std::net::TcpListener;
use std::path::PathBuf;
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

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

/// A peer that prints one JSON object per line on stdout (tests/support/*_peer*.py),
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
        self.try_wait_until(timeout, what, done).unwrap_or_else(|| {
            panic!(
                "{what}: not within {timeout:?} ({} lines from {}, the last: {})",
                self.seen.len(),
                self.peer.name,
                self.seen
                    .last()
                    .map_or("none".to_string(), |v| v.to_string())
            )
        })
    }

    /// [`JsonLines::wait_until`], giving `None` when `timeout` passes (the peer exiting is
    /// still a failure).
    pub fn try_wait_until<T>(
        &mut self,
        timeout: Duration,
        what: &str,
        done: impl Fn(&[serde_json::Value]) -> Option<T>,
    ) -> Option<T> {
        let end = Instant::now() + timeout;
        loop {
            if let Some(v) = done(&self.seen) {
                return Some(v);
            }
            assert!(
                !self.peer.exited() || self.rx_pending(),
                "{}: exited while waiting for {what}",
                self.peer.name
            );
            if Instant::now() >= end {
                return None;
            }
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

/// The cargo target directory (a test binary is target/<profile>/deps/<name>).
pub fn target_dir() -> PathBuf {
    if let Ok(d) = std::env::var("CARGO_TARGET_DIR") {
        return PathBuf::from(d);
    }
    let exe = std::env::current_exe().unwrap();
    exe.ancestors().nth(3).unwrap().to_path_buf()
}
