//! One way to give a test a process of its own, and with it a network namespace of its own:
//! the test binary re-runs just that test in a child process. A test needs it when it starts
//! an in-process ROS 1 node (rosrust allows one per process, and reads its master from the
//! environment) or when it speaks DDS (ROS 2), whose discovery multicasts and must never
//! reach the host's interfaces.

use super::*;
use std::ffi::OsStr;
use std::process::Command;
use std::sync::RwLock;
use std::time::Duration;

/// A network namespace with only a multicast-capable loopback, deleted on drop: DDS
/// discovery multicasts, and it must never reach the host's interfaces.
pub struct Netns {
    pub name: String,
}

impl Netns {
    /// Creates the namespace (needs root and iproute2); `tag` and the pid name it.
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

    /// `program` to run inside the namespace.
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

/// Set in the re-run of a test by [`isolated`]: the namespace's name, or `process`.
pub const ISOLATED: &str = "RADAE_TEST_ISOLATED";

/// Where [`isolated`] runs a test's body.
#[derive(Clone, Copy, Debug)]
pub enum Isolation {
    /// A child process of the test binary, on the host's network (ROS 1 on 127.0.0.1).
    Process,
    /// A child process in a network namespace made for it and named after the tag, with
    /// only loopback: ROS 2 traffic never leaves it.
    Netns(&'static str),
}

/// Which side of the re-run [`isolated`] returned on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Side {
    /// The process cargo started: the re-run passed.
    Outside,
    /// The re-run: `body` ran (and returned).
    Inside,
}

/// Whether this process is the re-run of a test made by [`isolated`].
pub fn inside() -> bool {
    std::env::var_os(ISOLATED).is_some()
}

/// The isolated tests of one binary share the machine (a read guard each), but a test that
/// measures delivery rates or timing has it to itself (the write guard): on 2 cores a second
/// test beside it starves its nodes.
static MACHINE: RwLock<()> = RwLock::new(());

/// Runs `body` in a process of its own, as `how` says, beside the binary's other isolated
/// tests. In the process cargo started, this re-runs the calling test alone (`--exact`, by
/// the full name the harness gives the test's thread) with `envs` set, asserts it passed
/// within `timeout` and returns [`Side::Outside`], so the caller can then check what the
/// re-run left (in a directory passed in `envs`). In the re-run it calls `body` and returns
/// [`Side::Inside`]. What the caller does before the call runs on both sides.
pub fn isolated(
    how: Isolation,
    timeout: Duration,
    envs: &[(&str, &OsStr)],
    body: impl FnOnce(),
) -> Side {
    isolate(how, false, timeout, envs, body)
}

/// [`isolated`], with no other isolated test of the binary running meanwhile: for tests
/// that measure frame rates, delays or timeouts.
pub fn isolated_alone(
    how: Isolation,
    timeout: Duration,
    envs: &[(&str, &OsStr)],
    body: impl FnOnce(),
) -> Side {
    isolate(how, true, timeout, envs, body)
}

/// [`isolated`] (`alone` false) or [`isolated_alone`].
fn isolate(
    how: Isolation,
    alone: bool,
    timeout: Duration,
    envs: &[(&str, &OsStr)],
    body: impl FnOnce(),
) -> Side {
    if inside() {
        body();
        return Side::Inside;
    }
    // Held for the re-run: a read guard shares the machine, the write guard has it alone.
    let (_shared, _alone) = if alone {
        (
            None,
            Some(MACHINE.write().unwrap_or_else(|e| e.into_inner())),
        )
    } else {
        (
            Some(MACHINE.read().unwrap_or_else(|e| e.into_inner())),
            None,
        )
    };
    rerun(how, timeout, envs)
}

/// The re-run of the calling test, in the process cargo started.
fn rerun(how: Isolation, timeout: Duration, envs: &[(&str, &OsStr)]) -> Side {
    let thread = std::thread::current();
    let test = thread
        .name()
        .filter(|n| *n != "main")
        .expect("isolated() runs on the harness's thread, named after the test");
    let exe = std::env::current_exe().unwrap();
    let ns = match how {
        Isolation::Process => None,
        Isolation::Netns(tag) => Some(Netns::create(tag)),
    };
    let mut cmd = match &ns {
        None => Command::new(&exe),
        Some(ns) => ns.command(exe.to_str().unwrap()),
    };
    let place = ns.as_ref().map_or("process", |ns| ns.name.as_str());
    cmd.args(["--exact", test, "--nocapture", "--test-threads=1"])
        .env(ISOLATED, place)
        .envs(envs.iter().copied());
    let child = Peer::spawn("the test in its own process", &mut cmd);
    let out = child.wait_output(timeout).unwrap_or_else(|| {
        panic!(
            "{test} in its own process ({place}) did not finish in {} s",
            timeout.as_secs()
        )
    });
    assert!(
        out.status.success(),
        "{test} in its own process ({place}) failed"
    );
    Side::Outside
}
