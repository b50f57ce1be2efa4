//! Command-line handling shared by the node executables: which middleware to use, and the
//! ROS 2 `--ros-args` section (parameters, params files, remaps, node name and namespace).
//!
//! ROS 1 arguments (`_param:=value`, `from:=to`, `__name:=`) are read by rosrust itself from
//! the process arguments; here they are only recognised so that [`strip_ros_args`] can hand
//! a node's own flags to its CLI parser.

use super::error::RosError;
use serde_json::Value;
use std::path::{Path, PathBuf};

/// Which middleware a node talks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Backend {
    /// ROS 1 through rosrust (TCPROS, a roscore).
    Ros1,
    /// ROS 2 through ros2-client (RustDDS).
    Ros2,
}

impl Backend {
    /// The backend from `--ros-version N` (or `--ros-version=N`) in `args`, else from the
    /// ROS_VERSION environment variable (set by every ROS setup.bash).
    pub fn detect(args: &[String]) -> Result<Backend, RosError> {
        let mut flag = None;
        let mut it = args.iter();
        while let Some(a) = it.next() {
            if a == "--ros-version" {
                flag = Some(it.next().cloned().unwrap_or_default());
            } else if let Some(v) = a.strip_prefix("--ros-version=") {
                flag = Some(v.to_string());
            }
        }
        let (value, from) = match flag {
            Some(v) => (v, "--ros-version"),
            None => match std::env::var("ROS_VERSION") {
                Ok(v) => (v, "ROS_VERSION"),
                Err(_) => {
                    return Err(RosError::Config(
                        "no middleware chosen: pass --ros-version 1|2 or set ROS_VERSION".into(),
                    ))
                }
            },
        };
        match value.trim() {
            "1" => Ok(Backend::Ros1),
            "2" => Ok(Backend::Ros2),
            other => Err(RosError::Config(format!(
                "{from} must be 1 or 2, not `{other}`"
            ))),
        }
    }
}

/// What a `--ros-args` section says (ROS 2 command-line conventions).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Ros2Args {
    /// Parameters in the order they apply: params files first (in order), then `-p`.
    pub params: Vec<(String, Value)>,
    /// `--params-file` paths, in order.
    pub params_files: Vec<PathBuf>,
    /// Topic remaps `-r from:=to`, as written (resolved later against the node's namespace).
    pub remaps: Vec<(String, String)>,
    /// `-r __node:=NAME`.
    pub node_name: Option<String>,
    /// `-r __ns:=/NS`.
    pub namespace: Option<String>,
    /// `--log-level LEVEL` (or `--log-level NAME:=LEVEL`; the level part is kept).
    pub log_level: Option<String>,
}

/// ROS 2 flags inside `--ros-args` that take no value.
const ROS2_FLAGS: &[&str] = &[
    "--enable-rosout-logs",
    "--disable-rosout-logs",
    "--enable-stdout-logs",
    "--disable-stdout-logs",
    "--enable-external-lib-logs",
    "--disable-external-lib-logs",
];

/// Parses every `--ros-args ... [--]` section of `args`. Params files are read and the
/// entries matching `node_name` (base name) / `fq_name` (fully qualified) are kept; a node
/// renamed by `-r __node:=` matches under its new name.
pub fn parse_ros2_args(args: &[String], node_name: &str) -> Result<Ros2Args, RosError> {
    let mut out = Ros2Args::default();
    let mut overrides = Vec::new();
    let mut in_ros = false;
    let mut it = args.iter().peekable();
    let bad = |m: String| RosError::Config(m);
    while let Some(a) = it.next() {
        if !in_ros {
            in_ros = a == "--ros-args";
            continue;
        }
        let mut value = |flag: &str| {
            it.next()
                .cloned()
                .ok_or_else(|| bad(format!("{flag} needs a value")))
        };
        match a.as_str() {
            "--" => in_ros = false,
            "--ros-args" => {}
            "-p" | "--param" => {
                let v = value(a)?;
                let (name, val) = v
                    .split_once(":=")
                    .ok_or_else(|| bad(format!("-p wants name:=value, got `{v}`")))?;
                overrides.push((name.to_string(), parse_value(val)?));
            }
            "-r" | "--remap" => {
                let v = value(a)?;
                let (from, to) = v
                    .split_once(":=")
                    .ok_or_else(|| bad(format!("-r wants from:=to, got `{v}`")))?;
                // `node:from:=to` applies to one node only.
                let (target, from) = match from.split_once(':') {
                    Some((n, f)) => (Some(n), f),
                    None => (None, from),
                };
                if target.is_some_and(|n| n != node_name) {
                    continue;
                }
                match from {
                    "__node" | "__name" => out.node_name = Some(to.to_string()),
                    "__ns" => out.namespace = Some(to.to_string()),
                    _ => out.remaps.push((from.to_string(), to.to_string())),
                }
            }
            "--params-file" => out.params_files.push(PathBuf::from(value(a)?)),
            "--log-level" => {
                let v = value(a)?;
                let level = v.rsplit(":=").next().unwrap_or(&v).to_string();
                out.log_level = Some(level);
            }
            "-e" | "--enclave" | "--log-config-file" | "--log-file-name" => {
                value(a)?;
            }
            f if ROS2_FLAGS.contains(&f) => {}
            other => return Err(bad(format!("unknown argument `{other}` in --ros-args"))),
        }
    }
    let name = out
        .node_name
        .clone()
        .unwrap_or_else(|| node_name.to_string());
    let fq = fully_qualified(out.namespace.as_deref().unwrap_or("/"), &name);
    for f in &out.params_files {
        out.params.extend(read_params_file(f, &name, &fq)?);
    }
    out.params.extend(overrides);
    Ok(out)
}

/// `/ns/name` from a namespace (with or without the leading slash) and a base name.
pub fn fully_qualified(namespace: &str, name: &str) -> String {
    let ns = namespace.trim_matches('/');
    if ns.is_empty() {
        format!("/{name}")
    } else {
        format!("/{ns}/{name}")
    }
}

/// A `-p` value, read as YAML like rcl does: `3` is an integer, `3.0` a double, `true` a bool,
/// `[1, 2]` an array, anything else a string.
pub fn parse_value(text: &str) -> Result<Value, RosError> {
    let y: serde_yaml_ng::Value = serde_yaml_ng::from_str(text)
        .map_err(|e| RosError::Config(format!("bad parameter value `{text}`: {e}")))?;
    match y {
        serde_yaml_ng::Value::Null if text.trim().is_empty() => Ok(Value::String(String::new())),
        y => serde_json::to_value(y)
            .map_err(|e| RosError::Config(format!("bad parameter value `{text}`: {e}"))),
    }
}

/// The parameters a ROS 2 params file gives node `name` (fully qualified `fq`). Matching
/// top-level keys: `/**`, `**`, `/*`, the fully qualified name with or without its leading
/// slash, and the base name. Nested maps flatten to dotted names, as ROS 2 does.
pub fn read_params_file(
    path: &Path,
    name: &str,
    fq: &str,
) -> Result<Vec<(String, Value)>, RosError> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| RosError::Config(format!("params file {}: {e}", path.display())))?;
    params_from_yaml(&text, name, fq)
        .map_err(|e| RosError::Config(format!("params file {}: {e}", path.display())))
}

/// [`read_params_file`] on text.
pub fn params_from_yaml(text: &str, name: &str, fq: &str) -> Result<Vec<(String, Value)>, String> {
    let doc: Value = serde_yaml_ng::from_str::<serde_yaml_ng::Value>(text)
        .map_err(|e| e.to_string())
        .and_then(|y| serde_json::to_value(y).map_err(|e| e.to_string()))?;
    let Value::Object(top) = doc else {
        return Err("top level must be a map of node names".into());
    };
    let matches = |k: &str| {
        matches!(k, "/**" | "**" | "/*") || k == fq || k == fq.trim_start_matches('/') || k == name
    };
    let mut out = Vec::new();
    for (k, v) in top {
        if !matches(&k) {
            continue;
        }
        let Some(p) = v.get("ros__parameters") else {
            return Err(format!("`{k}` has no ros__parameters"));
        };
        flatten("", p, &mut out);
    }
    Ok(out)
}

fn flatten(prefix: &str, v: &Value, out: &mut Vec<(String, Value)>) {
    match v {
        Value::Object(m) => {
            for (k, v) in m {
                let name = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                flatten(&name, v, out);
            }
        }
        v => out.push((prefix.to_string(), v.clone())),
    }
}

/// `args` without what belongs to ROS: `--ros-version N`, `--ros-args ... [--]` sections and
/// ROS 1 `name:=value` remaps/params. What is left is the node's own command line.
pub fn strip_ros_args(args: &[String]) -> Vec<String> {
    let mut out = Vec::new();
    let mut in_ros = false;
    let mut it = args.iter();
    while let Some(a) = it.next() {
        if in_ros {
            if a == "--" {
                in_ros = false;
            }
            continue;
        }
        if a == "--ros-args" {
            in_ros = true;
        } else if a == "--ros-version" {
            it.next();
        } else if a.starts_with("--ros-version=") || (a.contains(":=") && !a.starts_with('-')) {
        } else {
            out.push(a.clone());
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn s(v: &[&str]) -> Vec<String> {
        v.iter().map(|x| x.to_string()).collect()
    }

    #[test]
    fn backend_flag_wins_and_bad_values_fail() {
        assert_eq!(
            Backend::detect(&s(&["x", "--ros-version", "1"])).unwrap(),
            Backend::Ros1
        );
        assert_eq!(
            Backend::detect(&s(&["x", "--ros-version=2"])).unwrap(),
            Backend::Ros2
        );
        assert!(Backend::detect(&s(&["x", "--ros-version", "3"])).is_err());
    }

    #[test]
    fn ros_args_params_remaps_and_names() {
        let dir = tempfile::tempdir().unwrap();
        let f = dir.path().join("p.yaml");
        std::fs::write(
            &f,
            "/**:\n  ros__parameters:\n    a: 1\n    world: corridor\n\
             /robot/learner:\n  ros__parameters:\n    net: {lr: 0.5, sizes: [10, 20]}\n\
             other:\n  ros__parameters:\n    a: 99\n",
        )
        .unwrap();
        let args = s(&[
            "node",
            "--own",
            "--ros-args",
            "-r",
            "__node:=learner",
            "-r",
            "__ns:=/robot",
            "--params-file",
            f.to_str().unwrap(),
            "-p",
            "a:=2",
            "-p",
            "b:=true",
            "-r",
            "scan:=base_scan",
            "-r",
            "other:x:=y",
            "--log-level",
            "debug",
            "--",
            "--tail",
        ]);
        let r = parse_ros2_args(&args, "radae_node").unwrap();
        assert_eq!(r.node_name.as_deref(), Some("learner"));
        assert_eq!(r.namespace.as_deref(), Some("/robot"));
        assert_eq!(
            r.remaps,
            vec![("scan".to_string(), "base_scan".to_string())]
        );
        assert_eq!(r.log_level.as_deref(), Some("debug"));
        let p: Vec<(&str, &Value)> = r.params.iter().map(|(k, v)| (k.as_str(), v)).collect();
        // Files first, in file order; -p after, so a later `a` wins when applied in order.
        assert!(p.contains(&("a", &json!(1))));
        assert!(p.contains(&("world", &json!("corridor"))));
        assert!(p.contains(&("net.lr", &json!(0.5))));
        assert!(p.contains(&("net.sizes", &json!([10, 20]))));
        assert_eq!(p[p.len() - 2..], [("a", &json!(2)), ("b", &json!(true))]);
        assert!(!p.iter().any(|(_, v)| **v == json!(99)));
        assert_eq!(strip_ros_args(&args), s(&["node", "--own", "--tail"]));
    }

    #[test]
    fn values_parse_like_rcl() {
        assert_eq!(parse_value("3").unwrap(), json!(3));
        assert_eq!(parse_value("3.5").unwrap(), json!(3.5));
        assert_eq!(parse_value("false").unwrap(), json!(false));
        assert_eq!(parse_value("corridor").unwrap(), json!("corridor"));
        assert_eq!(parse_value("[1.0, 2.0]").unwrap(), json!([1.0, 2.0]));
        assert!(parse_ros2_args(&s(&["n", "--ros-args", "-p", "novalue"]), "n").is_err());
        assert!(parse_ros2_args(&s(&["n", "--ros-args", "--bogus"]), "n").is_err());
    }

    #[test]
    fn ros1_remaps_are_stripped() {
        let a = s(&[
            "node",
            "_rate:=5",
            "scan:=base_scan",
            "--x=1",
            "__name:=n",
            "file",
        ]);
        assert_eq!(strip_ros_args(&a), s(&["node", "--x=1", "file"]));
    }
}
