//! radae_node refuses a bad parameter at start with an error naming it, instead of running
//! with a value it changed or panicking. The node runs on ROS 2 (no master needed) inside a
//! network namespace this test makes, so its DDS participant never reaches the host.

mod ros_support;

use ros_support::*;
use std::process::{Command, Stdio};
use std::time::Duration;

/// radae_node's stderr when started with `params` (`name:=value`); panics unless it exits
/// with the bad-parameter code, 2.
fn refused(ns: &Netns, params: &[&str]) -> String {
    let mut cmd: Command = ns.command(env!("CARGO_BIN_EXE_radae_node"));
    cmd.env("ROS_VERSION", "2")
        .arg("--ros-args")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    for p in params {
        cmd.args(["-p", p]);
    }
    let out = Peer::spawn("radae_node", &mut cmd)
        .wait_output(Duration::from_secs(60))
        .unwrap_or_else(|| panic!("radae_node with {params:?} did not exit"));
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
