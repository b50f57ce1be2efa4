//! launch_configs: the ROS 1 and ROS 2 parameter defaults say the same thing, and every key
//! is one the nodes read (the core configurations reject unknown fields).

use radae_nav::nav::NavConfig;
use radae_nav::safety::SafetyConfig;
use serde_yaml_ng::Value;
use std::path::PathBuf;

fn dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("launch_configs")
}

fn load(p: PathBuf) -> Value {
    serde_yaml_ng::from_str(&std::fs::read_to_string(&p).unwrap())
        .unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// `map` without `keys`, as JSON.
fn without(map: &Value, keys: &[&str]) -> serde_json::Value {
    let mut v: serde_json::Value = serde_json::to_value(map).unwrap();
    for k in keys {
        v.as_object_mut().unwrap().remove(*k);
    }
    v
}

#[test]
fn ros1_and_ros2_defaults_agree_and_are_known() {
    for node in ["sim_node", "safety_node", "radae_node"] {
        let ros1 = load(dir().join(format!("ros1/{node}.yaml")));
        let ros2 = load(dir().join(format!("ros2/{node}.yaml")));
        let ros2 = &ros2["/**"]["ros__parameters"];
        assert_eq!(&ros1, ros2, "{node}: ros1 and ros2 defaults differ");
    }
    let safety = load(dir().join("ros1/safety_node.yaml"));
    let core = without(&safety, &["recovery_angle", "diagnostics_period"]);
    let cfg: SafetyConfig =
        serde_json::from_value(core).expect("safety keys are SafetyConfig fields");
    // The node's defaults are the library's, so the node and the experiment agree.
    assert_eq!(cfg, SafetyConfig::default());
    let radae = load(dir().join("ros1/radae_node.yaml"));
    // One set of defaults: the nodes' method and depth are the experiment's.
    let experiment = radae_nav::experiment::config::ExperimentConfig::default();
    assert_eq!(radae["method"], experiment.method.name());
    assert_eq!(radae["method"], radae_nav::method::Method::default().name());
    assert_eq!(radae["layers"], experiment.layers);
    let core = without(
        &radae,
        &[
            "model",
            "layers",
            "seed",
            "checkpoint",
            "checkpoint_period",
            "frame_rate",
            "paused",
        ],
    );
    let nav: NavConfig =
        serde_json::from_value(core).expect("navigation keys are NavConfig fields");
    assert_eq!(nav, NavConfig::default());
}

#[test]
fn launch_files_name_the_five_nodes_and_the_yaml() {
    let read = |f: &str| std::fs::read_to_string(dir().join(f)).unwrap();
    for f in ["sim.launch", "sim.launch.xml"] {
        let t = read(f);
        for n in ["sim_node", "safety_node", "radae_node"] {
            assert!(t.contains(&format!("\"{n}\"")), "{f} starts {n}");
            assert!(t.contains(&format!("{n}.yaml")), "{f} loads {n}.yaml");
        }
    }
    for f in ["robot.launch", "robot.launch.xml"] {
        let t = read(f);
        for n in ["camera_node", "hokuyo_node", "safety_node", "radae_node"] {
            assert!(t.contains(&format!("\"{n}\"")), "{f} starts {n}");
        }
        assert!(!t.contains("sim_node"), "{f} is for the real robot");
    }
}

/// One `<node>` of a launch file, in a form both dialects map to.
#[derive(Debug, PartialEq)]
struct LaunchNode {
    name: String,
    exec: String,
    /// `(name, value)` of each `<param>`, substitutions written ROS 1's way.
    params: Vec<(String, String)>,
    /// The YAML files the node's parameters are loaded from (file names).
    yaml: Vec<String>,
    respawn: bool,
}

/// A launch file's `<arg>` defaults and nodes. ROS 2 substitutions are rewritten to their
/// ROS 1 counterparts (`$(var x)` to `$(arg x)`, `$(find-pkg-share p)` to `$(find p)`, the
/// `ros2` defaults directory to `ros1`), so that the two files of a pair compare equal when
/// they launch the same thing.
fn parse_launch(file: &str) -> (Vec<(String, String)>, Vec<LaunchNode>, Option<String>) {
    let text = std::fs::read_to_string(dir().join(file)).unwrap();
    let doc = roxmltree::Document::parse(&text).unwrap_or_else(|e| panic!("{file}: {e}"));
    let root = doc.root_element();
    assert_eq!(root.tag_name().name(), "launch", "{file}: root element");
    let ros2 = file.ends_with(".xml");
    let norm = |s: &str| {
        if ros2 {
            s.replace("$(var ", "$(arg ")
                .replace("$(find-pkg-share ", "$(find ")
                .replace("launch_configs/ros2", "launch_configs/ros1")
        } else {
            s.to_string()
        }
    };
    let mut args = Vec::new();
    let mut nodes = Vec::new();
    let mut use_sim_time = None;
    for e in root.children().filter(|n| n.is_element()) {
        match e.tag_name().name() {
            "arg" => args.push((
                e.attribute("name").unwrap().to_string(),
                norm(e.attribute("default").unwrap_or_default()),
            )),
            "param" if !ros2 => {
                assert_eq!(e.attribute("name"), Some("/use_sim_time"), "{file}");
                use_sim_time = e.attribute("value").map(str::to_string);
            }
            "node" => {
                let exec = e.attribute(if ros2 { "exec" } else { "type" }).unwrap();
                let mut n = LaunchNode {
                    name: e.attribute("name").unwrap().to_string(),
                    exec: exec.to_string(),
                    params: Vec::new(),
                    yaml: Vec::new(),
                    respawn: e.attribute("respawn") == Some("true"),
                };
                assert_eq!(e.attribute("pkg"), Some("radae_nav"), "{file}: {}", n.name);
                for c in e.children().filter(|c| c.is_element()) {
                    let file_attr = match c.tag_name().name() {
                        "param" if c.has_attribute("from") => c.attribute("from"),
                        "rosparam" => {
                            assert_eq!(c.attribute("command"), Some("load"), "{file}");
                            c.attribute("file")
                        }
                        "param" => {
                            let name = c.attribute("name").unwrap();
                            let value = norm(c.attribute("value").unwrap());
                            if ros2 && name == "use_sim_time" {
                                // ROS 2 has no global parameter: each node is told.
                                use_sim_time.get_or_insert(value.clone());
                                assert_eq!(use_sim_time.as_deref(), Some(value.as_str()));
                            } else {
                                n.params.push((name.to_string(), value));
                            }
                            None
                        }
                        other => panic!("{file}: unexpected <{other}> in node {}", n.name),
                    };
                    if let Some(f) = file_attr {
                        n.yaml.push(norm(f).rsplit('/').next().unwrap().to_string());
                    }
                }
                nodes.push(n);
            }
            other => panic!("{file}: unexpected <{other}>"),
        }
    }
    (args, nodes, use_sim_time)
}

#[test]
fn ros2_launch_xml_launches_what_the_ros1_launch_files_do() {
    // The ROS 1 files run under roslaunch (tests/ros1/nodes.rs, tests/ros1/robot_launch.rs),
    // the ROS 2 files under ROS 2's own `ros2 launch` (tests/ros_tools/ros2_launch.rs). This holds
    // each ROS 2 file to its ROS 1 twin: the same arguments and defaults, nodes, parameters
    // and YAML defaults.
    for (ros1, ros2) in [
        ("sim.launch", "sim.launch.xml"),
        ("robot.launch", "robot.launch.xml"),
    ] {
        let (args1, nodes1, sim1) = parse_launch(ros1);
        let (args2, nodes2, sim2) = parse_launch(ros2);
        assert_eq!(args1, args2, "{ros1} vs {ros2}: arguments");
        assert_eq!(nodes1, nodes2, "{ros1} vs {ros2}: nodes");
        assert!(!nodes1.is_empty());
        // Simulated time: ROS 1's global /use_sim_time; on ROS 2 every node but sim_node
        // (the clock's source) follows /clock.
        if sim1.as_deref() == Some("true") {
            assert_eq!(sim2.as_deref(), Some("true"), "{ros2}: use_sim_time");
        } else {
            assert_eq!(sim2, None, "{ros2}: wall time on the robot");
        }
        // Every argument is used, and every $(arg x) names a declared argument.
        let text1 = std::fs::read_to_string(dir().join(ros1)).unwrap();
        for (a, _) in &args1 {
            assert!(
                text1.contains(&format!("$(arg {a})")),
                "{ros1}: arg {a} unused"
            );
        }
        for used in text1.split("$(arg ").skip(1) {
            let a = &used[..used.find(')').unwrap()];
            assert!(
                args1.iter().any(|(n, _)| n == a),
                "{ros1}: $(arg {a}) undeclared"
            );
        }
    }
}

/// Every key of the parameter files is a parameter the node declares (its settings table),
/// so none of them draws the node's unknown-parameter warning.
#[test]
fn every_yaml_key_is_a_declared_parameter() {
    use radae_nav::ros::nodes::{radae::RADAE_PARAMS, safety::SAFETY_PARAMS, sim::SIM_PARAMS};
    fn leaves(prefix: &str, v: &Value, out: &mut Vec<String>) {
        match v {
            Value::Mapping(m) => {
                for (k, v) in m {
                    let k = k.as_str().unwrap();
                    let name = if prefix.is_empty() {
                        k.to_string()
                    } else {
                        format!("{prefix}.{k}")
                    };
                    leaves(&name, v, out);
                }
            }
            _ => out.push(prefix.to_string()),
        }
    }
    for (node, specs) in [
        ("sim_node", SIM_PARAMS),
        ("safety_node", SAFETY_PARAMS),
        ("radae_node", RADAE_PARAMS),
    ] {
        let mut keys = Vec::new();
        leaves(
            "",
            &load(dir().join(format!("ros1/{node}.yaml"))),
            &mut keys,
        );
        assert!(!keys.is_empty(), "{node}");
        for k in keys {
            assert!(
                specs.iter().any(|s| s.name == k),
                "{node}: `{k}` in its YAML is not a parameter it declares"
            );
        }
    }
}
