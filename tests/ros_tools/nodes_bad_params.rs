//! radae_node, sim_node, hokuyo_node and safety_node refuse a bad parameter at start with an
//! error naming it, instead of running with a value they changed or panicking. The node runs on ROS 2 (no master needed) inside a
//! network namespace this test makes, so its DDS participant never reaches the host.

use crate::support::*;
use std::process::{Command, Stdio};
use std::time::Duration;

/// radae_node's stderr when started with `params` (`name:=value`); panics unless it exits
/// with the bad-parameter code, 2.
fn refused(ns: &Netns, params: &[&str]) -> String {
    refused_by(ns, env!("CARGO_BIN_EXE_radae_node"), params)
}

/// The stderr of node binary `exe` started with `params`; panics unless it exits with 2.
fn refused_by(ns: &Netns, exe: &str, params: &[&str]) -> String {
    let mut cmd: Command = ns.command(exe);
    cmd.env("ROS_VERSION", "2")
        .arg("--ros-args")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    for p in params {
        cmd.args(["-p", p]);
    }
    let out = Peer::spawn(exe, &mut cmd)
        .wait_output(Duration::from_secs(60))
        .unwrap_or_else(|| panic!("{exe} with {params:?} did not exit"));
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(2), "{params:?}: {err}");
    assert!(!err.contains("panicked"), "{params:?}: {err}");
    err
}

#[test]
fn radae_node_names_each_bad_parameter() {
    let ns = Netns::create("badparams");
    for (params, named) in [
        (
            &["layers:=0"][..],
            "layers = 0: RA-DAE and SDAE take 1 to 6 hidden layers",
        ),
        (
            &["layers:=7"],
            "layers = 7: RA-DAE and SDAE take 1 to 6 hidden layers",
        ),
        (
            &["model:=sdae", "layers:=7"],
            "layers = 7: RA-DAE and SDAE take 1 to 6 hidden layers",
        ),
        (&["batch_size:=0"], "batch_size = 0"),
        (
            &["selection.mu1:=0.9", "selection.mu2:=0.5"],
            "mu1 = 0.9 must not exceed mu2 = 0.5",
        ),
        (&["model:=cnn"], "model `cnn`"),
    ] {
        let err = refused(&ns, params);
        assert!(
            err.contains(named),
            "{params:?}: expected {named:?} in {err}"
        );
    }
}

/// Values that passed the old checks (finite, positive) and then panicked or aborted: a
/// time beyond what Duration and Instant hold, a sim speed that overflows the pacing, a huge
/// image. (Infinite rates are refused too; a command line cannot carry one as JSON.)
#[test]
fn unbounded_values_are_refused_at_start() {
    let ns = Netns::create("badbounds");
    let sim = env!("CARGO_BIN_EXE_sim_node");
    let hokuyo = env!("CARGO_BIN_EXE_hokuyo_node");
    let safety = env!("CARGO_BIN_EXE_safety_node");
    for (exe, param, named) in [
        (sim, "lockstep_timeout:=1e20", "lockstep_timeout: 1000000"),
        (sim, "sim_speed:=1e-300", "sim_speed: 0.0"),
        (sim, "image_width:=4294967295", "image_width: 4294967295"),
        (hokuyo, "scan_timeout:=1e20", "scan_timeout: 1000000"),
        (
            hokuyo,
            "diagnostics_period:=1e20",
            "diagnostics_period: 1000000",
        ),
        (safety, "scan_period:=1e20", "scan_period: 1000000"),
    ] {
        let err = refused_by(&ns, exe, &[param]);
        assert!(err.contains(named), "{param}: expected {named:?} in {err}");
    }
}
