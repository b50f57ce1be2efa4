//! The parameter services in the request/reply mapping of the rmw that RMW_IMPLEMENTATION
//! names, and ros_discovery_info, against PyPI cyclonedds peers (not RustDDS) inside a
//! network namespace each test creates: what `ros2 param` on rmw_fastrtps_cpp (unset) and on
//! rmw_cyclonedds_cpp sends and expects.
//!
//! The Cyclone peer speaks rmw_cyclonedds_cpp's mapping byte for byte; its docstring
//! (tests/support/param_peer.py) cites where rmw_cyclonedds (jazzy) defines it:
//! serdata.hpp (`cdds_request_header_t { uint64_t guid; int64_t seq; }`), Serialization.cpp
//! (`serialize_top_level` puts guid then seq after the encapsulation header, before the
//! request's fields) and rmw_node.cpp (`rmw_send_request`: guid = the request writer's
//! instance handle, seq from 1; `rmw_send_response`: both echoed unchanged;
//! `rmw_take_response`: a client drops replies whose guid is not its own).

use crate::support;

use crate::support::*;
use serde_json::{json, Value};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

#[test]
fn ros2_parameter_services_in_each_rmw_mapping() {
    require_python(&pypi_python(), &["cyclonedds"]);
    isolated(
        Isolation::Netns("params-rmw"),
        Duration::from_secs(150),
        &[],
        mappings_inside,
    );
}

#[test]
fn ros2_discovery_info_names_the_node_and_its_endpoints() {
    require_python(&pypi_python(), &["cyclonedds"]);
    isolated(
        Isolation::Netns("discovery-info"),
        Duration::from_secs(90),
        &[],
        discovery_inside,
    );
}

/// radae_node with `RMW_IMPLEMENTATION` set to `rmw` (None: unset).
fn radae_node(rmw: Option<&str>) -> Peer {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_radae_node"));
    cmd.env("ROS_VERSION", "2")
        .env_remove("RMW_IMPLEMENTATION")
        .args(["--ros-args", "-r", "__node:=radae_node", "-p", "seed:=3"])
        // 0.5: exact in the f32 the node keeps it in, so a get returns it as given.
        .args(["-p", "selection.mu1:=0.5"])
        .stdout(Stdio::null())
        .stderr(Stdio::inherit());
    if let Some(rmw) = rmw {
        cmd.env("RMW_IMPLEMENTATION", rmw);
    }
    Peer::spawn("radae_node", &mut cmd)
}

/// Every call of every service, with a refused set, a parameter read only at start, an
/// unknown parameter and an atomic set that must change nothing.
fn session(mapping: &str) -> Vec<Value> {
    let ops = json!([
        {"op": "list"},
        {"op": "get", "names": ["selection.mu1", "seed", "no_such_parameter"]},
        {"op": "types", "names": ["selection.mu1", "seed", "no_such_parameter"]},
        {"op": "describe", "names": ["selection.mu1", "no_such_parameter"]},
        {"op": "set", "params": [["selection.mu1", "double", 0.3]]},
        {"op": "set", "params": [["selection.mu1", "double", 1.5]]},
        {"op": "set", "params": [["seed", "integer", 9]]},
        {"op": "set_atomically", "params": [["selection.mu1", "double", 0.2],
                                            ["seed", "integer", 9]]},
        {"op": "get", "names": ["selection.mu1", "seed"]},
        {"op": "set_atomically", "params": [["selection.mu1", "double", 0.2],
                                            ["selection.mu2", "double", 0.9]]},
        {"op": "get", "names": ["selection.mu1", "selection.mu2", "seed"]},
    ]);
    let t = Instant::now();
    let out = param_client("/radae_node", mapping, 20, &ops).unwrap_or_else(|e| panic!("{e}"));
    println!("{mapping}: {} calls in {:.2?}", out.len(), t.elapsed());
    for v in &out {
        println!("  {v}");
    }
    assert_eq!(out.len(), 11, "{out:?}");
    let names = out[0]["names"].as_array().unwrap();
    for n in ["selection.mu1", "selection.mu2", "paused", "seed"] {
        assert!(
            names.contains(&json!(n)),
            "list_parameters lacks {n}: {names:?}"
        );
    }
    // ParameterType: 3 double, 2 integer, 0 not set (an unknown name).
    assert_eq!(
        out[1]["values"],
        json!([{"type": "double", "value": 0.5}, {"type": "integer", "value": 3},
               {"type": "not set", "value": null}])
    );
    assert_eq!(out[2]["types"], json!([3, 2, 0]));
    assert_eq!(
        out[3]["descriptors"],
        json!([{"name": "selection.mu1", "type": 3}, {"name": "no_such_parameter", "type": 0}])
    );
    assert_eq!(support::set_results(&out[4]), vec![(true, String::new())]);
    let r = support::set_results(&out[5]);
    assert!(!r[0].0 && r[0].1.contains("selection.mu1"), "{r:?}");
    let r = support::set_results(&out[6]);
    assert!(!r[0].0 && r[0].1.contains("restart"), "{r:?}");
    assert_eq!(out[7]["result"]["successful"], json!(false), "{}", out[7]);
    assert_eq!(
        out[8]["values"],
        json!([{"type": "double", "value": 0.3}, {"type": "integer", "value": 3}]),
        "a refused atomic set changed something"
    );
    assert_eq!(out[9]["result"], json!({"successful": true, "reason": ""}));
    assert_eq!(
        out[10]["values"],
        json!([{"type": "double", "value": 0.2}, {"type": "double", "value": 0.9},
               {"type": "integer", "value": 3}])
    );
    out
}

/// Hex of bytes `from..to` of a hex string.
fn bytes(hex: &str, from: usize, to: usize) -> &str {
    &hex[2 * from..2 * to]
}

/// The cyclone mapping's bytes: each reply is plain CDR little endian (00 01 00 00) and its
/// body starts with the 16 header bytes of the request it answers, unchanged; the request
/// carried guid and seq as two little-endian 64-bit integers (checked by the peer as it
/// sends), seq counting from 1 as rmw's.
fn check_cyclone_wire(out: &[Value]) {
    for (i, v) in out.iter().enumerate() {
        let wire = &v["wire"];
        let (req, rep) = (
            wire["request"].as_str().unwrap(),
            wire["reply"].as_str().unwrap(),
        );
        assert_eq!(bytes(rep, 0, 4), "00010000", "op {i}: {v}");
        assert_eq!(
            bytes(rep, 4, 20),
            bytes(req, 4, 20),
            "op {i}: header not echoed: {v}"
        );
        let seq = i64::from_str_radix(bytes(req, 12, 20), 16)
            .unwrap()
            .swap_bytes();
        assert!(seq >= 1, "op {i}: seq {seq}");
    }
    let first = out[0]["wire"]["request"].as_str().unwrap();
    assert_eq!(
        bytes(first, 12, 20),
        "0100000000000000",
        "rmw's first seq is 1"
    );
}

fn mappings_inside() {
    // Unset, as most users run: rmw_fastrtps_cpp's Enhanced mapping.
    let node = radae_node(None);
    session("enhanced");
    // A client on rmw_cyclonedds_cpp against it gets no answer it accepts: what the
    // mapping choice is for.
    let wrong = param_client(
        "/radae_node",
        "cyclone",
        3,
        &json!([{"op": "get", "names": ["seed"]}]),
    );
    assert!(wrong.is_err(), "a cyclone client was answered: {wrong:?}");
    let status = interrupt(node, Duration::from_secs(10)).expect("radae_node stops on SIGINT");
    assert!(status.success(), "radae_node exit: {status}");

    let node = radae_node(Some("rmw_cyclonedds_cpp"));
    let out = session("cyclone");
    check_cyclone_wire(&out);
    // Two clients of one service, the same seq (beyond 32 bits, both halves set) at the same
    // time: each sees both replies on the shared reply topic and keeps only its own, by guid.
    let seq: i64 = (7 << 32) | 5;
    let two = param_client(
        "/radae_node",
        "cyclone",
        20,
        &json!([{"op": "two_clients", "names": ["selection.mu2", "seed"], "seq": seq}]),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    println!("  {}", two[0]);
    let clients = two[0]["clients"].as_array().unwrap();
    let want = [
        json!({"type": "double", "value": 0.9}),
        json!({"type": "integer", "value": 3}),
    ];
    for (c, want) in clients.iter().zip(want) {
        let own = c["own"].as_array().unwrap();
        assert_eq!(own.len(), 1, "{c}");
        assert_eq!(own[0]["values"], json!([want]), "{c}");
        assert!(
            c["foreign"].as_u64().unwrap() >= 1,
            "no other reply to filter: {c}"
        );
        let guid = c["guid"].as_u64().unwrap();
        let header = format!("{}{}", hex(&guid.to_le_bytes()), hex(&seq.to_le_bytes()));
        assert_eq!(
            bytes(own[0]["reply"].as_str().unwrap(), 4, 20),
            header,
            "{c}"
        );
    }
    assert_ne!(clients[0]["guid"], clients[1]["guid"]);
    let status = interrupt(node, Duration::from_secs(10)).expect("radae_node stops on SIGINT");
    assert!(status.success(), "radae_node exit: {status}");
}

fn hex(b: &[u8]) -> String {
    b.iter().map(|x| format!("{x:02x}")).collect()
}

fn discovery_inside() {
    let node = radae_node(None);
    let mut cmd = Command::new(pypi_python());
    cmd.arg(manifest_dir().join("tests/support/discovery_peer.py"))
        .args(["radae_node", "30"])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    let out = Peer::spawn("cyclonedds discovery reader", &mut cmd)
        .wait_output(Duration::from_secs(60))
        .expect("the discovery reader did not finish");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "ros_discovery_info: {text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: Value = serde_json::from_str(text.trim()).unwrap();
    println!("{v}");
    assert_eq!(v["node"]["namespace"], "/");
    assert_eq!(v["node"]["name"], "radae_node");
    // Every parameter service's request reader and reply writer that DDS discovery shows
    // for the participant is named as one of the node's entities (the peer waited for it).
    let readers = v["endpoints"]["readers"].as_object().unwrap();
    for s in [
        "get_parameters",
        "set_parameters",
        "list_parameters",
        "describe_parameters",
    ] {
        let topic = format!("rq/radae_node/{s}Request");
        let gid = &readers[&topic];
        assert!(
            v["node"]["readers"].as_array().unwrap().contains(gid),
            "{topic}: {v}"
        );
    }
    let status = interrupt(node, Duration::from_secs(10)).expect("radae_node stops on SIGINT");
    assert!(status.success(), "radae_node exit: {status}");
}
