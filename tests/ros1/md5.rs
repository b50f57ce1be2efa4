//! ROS 1 conformance of the generated messages: md5sums and full definitions (what rosbag and
//! rostopic see) equal what Debian's genmsg computes, for every message we generate. Our own
//! messages come from msg/; the standard ones from Debian's /usr/share, not from msg_defs/, so
//! this also checks the vendored copies.

use crate::support::*;
use radae_nav::ros::msg::catalog;
use std::collections::BTreeMap;
use std::process::Command;

const GENMSG: &str = r#"
import json, os, sys
import genmsg, genmsg.msg_loader, genmsg.gentools
pkg_dir, types = sys.argv[1], sys.argv[2:]
search = {}
for p in os.listdir('/usr/share'):
    d = os.path.join('/usr/share', p, 'msg')
    if os.path.isdir(d):
        search[p] = [d]
search['radae_nav'] = [pkg_dir]
out = {}
for t in types:
    ctx = genmsg.MsgContext.create_default()
    spec = genmsg.msg_loader.load_msg_by_type(ctx, t, search)
    genmsg.msg_loader.load_depends(ctx, spec, search)
    out[t] = [genmsg.gentools.compute_md5(ctx, spec), genmsg.gentools.compute_full_text(ctx, spec)]
print(json.dumps(out))
"#;

/// A full definition as (main text, dependency name -> text): readers find dependencies by
/// their `MSG:` lines, so rosrust and genmsg may list them in different orders.
fn sections(full: &str) -> (String, BTreeMap<String, String>) {
    let sep = format!("\n{}\n", "=".repeat(80));
    let mut parts = full.split(sep.as_str());
    let main = parts.next().unwrap_or_default().trim().to_string();
    let deps = parts
        .map(|p| {
            let (head, body) = p.split_once('\n').unwrap_or((p, ""));
            (head.trim().to_string(), body.trim().to_string())
        })
        .collect();
    (main, deps)
}

#[test]
fn md5sums_and_definitions_match_genmsg() {
    require_python(DEBIAN_PYTHON, &["genmsg"]);
    let types = catalog();
    assert!(types.len() >= 26, "catalog lost types: {}", types.len());
    let msg_dir = manifest_dir().join("msg");
    let out = Command::new(DEBIAN_PYTHON)
        .args(["-c", GENMSG, msg_dir.to_str().unwrap()])
        .args(types.iter().map(|t| t.type_name))
        .output()
        .expect("run genmsg");
    assert!(
        out.status.success(),
        "genmsg failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let reference: BTreeMap<String, (String, String)> =
        serde_json::from_slice(&out.stdout).expect("genmsg output");
    let mut bad = Vec::new();
    for t in &types {
        let (md5, text) = &reference[t.type_name];
        // rosrust's empty-message trap (d41d8cd9...) would show here as a mismatch too.
        if &t.ros1_md5sum != md5 {
            bad.push(format!(
                "{}: md5 {} != genmsg {}",
                t.type_name, t.ros1_md5sum, md5
            ));
        }
        if sections(&t.ros1_definition) != sections(text) {
            bad.push(format!(
                "{}: definition differs\n--- rosrust\n{}\n--- genmsg\n{}",
                t.type_name, t.ros1_definition, text
            ));
        }
    }
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}

/// The command-line route the issue names: `rosmsg md5` on a package dir holding our msg/
/// (and the genpy classes it reads the md5 from).
#[test]
fn rosmsg_md5_agrees_for_our_messages() {
    require("rosmsg");
    let ws = tempfile::tempdir().unwrap();
    let pkg = ws.path().join("radae_nav");
    std::fs::create_dir_all(pkg.join("msg")).unwrap();
    std::fs::copy(manifest_dir().join("package.xml"), pkg.join("package.xml")).unwrap();
    for e in std::fs::read_dir(manifest_dir().join("msg")).unwrap() {
        let p = e.unwrap().path();
        std::fs::copy(&p, pkg.join("msg").join(p.file_name().unwrap())).unwrap();
    }
    let ours: Vec<_> = catalog()
        .into_iter()
        .filter(|t| t.type_name.starts_with("radae_nav/"))
        .collect();
    // Every message of msg/ (a new one is checked without editing this test).
    let files = std::fs::read_dir(manifest_dir().join("msg"))
        .unwrap()
        .count();
    assert_eq!(ours.len(), files);
    assert!(files >= 7, "msg/ holds our messages");
    // rosmsg md5 reads the md5 from the Python classes, so make them as catkin would.
    let py = genpy_classes(&ws.path().join("py"));
    for t in ours {
        let out = Command::new("rosmsg")
            .args(["md5", t.type_name])
            .env(
                "ROS_PACKAGE_PATH",
                format!("{}:/usr/share", ws.path().display()),
            )
            .env("ROS_HOME", ws.path())
            .env("PYTHONPATH", &py)
            .output()
            .expect("rosmsg");
        let md5 = String::from_utf8_lossy(&out.stdout).trim().to_string();
        assert!(
            out.status.success(),
            "rosmsg md5 {}: {}",
            t.type_name,
            String::from_utf8_lossy(&out.stderr)
        );
        assert_eq!(t.ros1_md5sum, md5, "{}", t.type_name);
    }
}
