//! An independent client, PyPI hokuyolx 0.9.0, reads correct scans from our emulator binary
//! over TCP on loopback: evidence that the emulator speaks real SCIP 2.0 (and not merely what
//! our own decoder expects).
//!
//! Needs `python3 -m pip install hokuyolx==0.9.0` (scripts/install-test-deps.sh). Without it
//! this test fails, saying so; it does not skip.

use radae_nav::scip::emulator::{DeviceModel, RoomScene};
use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};

/// Stops the emulator (our own child, by its PID) however the test ends.
struct Child(std::process::Child);
impl Drop for Child {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn truth_mm(scene: &RoomScene, model: &DeviceModel, index: u64, step: u32) -> (u32, u32) {
    let r = scene.range(index, model.params.step_to_angle(step));
    (
        (r * 1000.0).round() as u32,
        (4000.0 / (1.0 + r)).clamp(0.0, 262_143.0) as u32,
    )
}

fn ints(v: &serde_json::Value) -> Vec<u32> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_u64().expect("int") as u32)
        .collect()
}

#[test]
fn hokuyolx_reads_correct_scans_from_the_emulator_over_tcp() {
    let mut child = Child(
        Command::new(env!("CARGO_BIN_EXE_hokuyo_emulator"))
            .args(["--model", "utm-30lx", "--tcp", "127.0.0.1:0"])
            .stdout(Stdio::piped())
            .spawn()
            .expect("start hokuyo_emulator"),
    );
    let mut line = String::new();
    BufReader::new(child.0.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    let addr = line
        .trim()
        .strip_prefix("listening on ")
        .unwrap_or_else(|| panic!("unexpected emulator output {line:?}"));
    let port = addr.rsplit(':').next().unwrap();

    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/py/hokuyolx_check.py");
    let out = Command::new("python3")
        .args([script, port])
        .output()
        .expect("python3 not found (the test needs python3 with hokuyolx 0.9.0)");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_ne!(
        out.status.code(),
        Some(3),
        "PyPI hokuyolx is missing: {stderr}\nrun scripts/install-test-deps.sh"
    );
    assert!(
        out.status.success(),
        "hokuyolx failed against the emulator:\n{stderr}"
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON from the script");

    let model = DeviceModel::utm_30lx();
    let scene = RoomScene::default();
    // Identity and parameters as hokuyolx parsed them (its own checksum checks passed).
    assert_eq!(v["version"]["PROT"], "SCIP 2.0");
    assert_eq!(v["version"]["PROD"], "SOKUIKI Sensor TOP-URG UTM-30LX");
    assert_eq!(v["params"]["DMIN"], 23);
    assert_eq!(v["params"]["DMAX"], 60000);
    assert_eq!(v["params"]["SCAN"], 2400);
    assert_eq!(v["state"]["LASR"], "ON");
    assert_eq!(v["scan_freq"], 40);
    assert_eq!(v["aforw"], 540);
    assert_eq!(v["model"], "UTM-30LX");
    let angles: Vec<f64> = v["angles"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| a.as_f64().unwrap())
        .collect();
    for (a, deg) in angles.iter().zip([-135.0f64, 0.0, 135.0]) {
        assert!((a - deg.to_radians()).abs() < 1e-9, "{angles:?}");
    }

    // GD: 1081 distances equal to the scene at the scan the timestamp names (25 ms each).
    let ts = v["gd"]["ts"].as_u64().unwrap();
    assert_eq!(ts % 25, 0);
    let dist = ints(&v["gd"]["dist"]);
    assert_eq!(dist.len(), 1081);
    for (step, &d) in dist.iter().enumerate() {
        assert_eq!(
            d,
            truth_mm(&scene, &model, ts / 25, step as u32).0,
            "GD step {step}"
        );
    }
    // GE: distances and intensities.
    let ts = v["ge"]["ts"].as_u64().unwrap();
    let (dist, inten) = (ints(&v["ge"]["dist"]), ints(&v["ge"]["inten"]));
    assert_eq!(inten.len(), 1081);
    for step in 0..1081 {
        let (d, i) = truth_mm(&scene, &model, ts / 25, step as u32);
        assert_eq!((dist[step], inten[step]), (d, i), "GE step {step}");
    }
    // GD with a cluster of 4 over steps 100..=900: 201 values, each its group's minimum.
    let ts = v["gd_cluster"]["ts"].as_u64().unwrap();
    let dist = ints(&v["gd_cluster"]["dist"]);
    assert_eq!(dist.len(), 201);
    for (k, &d) in dist.iter().enumerate() {
        let lo = 100 + 4 * k as u32;
        let want = (lo..=(lo + 3).min(900))
            .map(|s| truth_mm(&scene, &model, ts / 25, s).0)
            .min()
            .unwrap();
        assert_eq!(d, want, "cluster {k}");
    }
    // MD, 5 scans, every 10th revolution (skip 9): remaining 4..0, 250 ms apart, each
    // equal to truth.
    let md = v["md"].as_array().unwrap();
    assert_eq!(md.len(), 5);
    let mut last = None;
    for (k, m) in md.iter().enumerate() {
        assert_eq!(m["pending"].as_u64().unwrap(), 4 - k as u64);
        let ts = m["ts"].as_u64().unwrap();
        if let Some(l) = last {
            assert_eq!(ts - l, 250);
        }
        last = Some(ts);
        let dist = ints(&m["dist"]);
        for (step, &d) in dist.iter().enumerate() {
            assert_eq!(d, truth_mm(&scene, &model, ts / 25, step as u32).0);
        }
    }
    // TM1: the device clock, after the streamed scans.
    assert!(v["tm"].as_u64().unwrap() >= last.unwrap());
}
