//! A node's parameters described once, beside the settings struct it reads: each leaf's
//! name, what it means and the bounds its checked configuration enforces. The node reads
//! the struct with [`super::Node::settings`] (given values over the defaults, checked with
//! [`crate::checked::Validate`], then declared): ROS 2 then lists, gets, describes and dumps
//! every parameter with the value in effect (`ros2 param ...`), ROS 1 writes it to the
//! node's private namespace (`rosparam get ~name`).

use super::error::RosError;
use serde::Serialize;
use serde_json::Value;

/// The numeric bounds one parameter must meet, as ROS 2's ParameterDescriptor carries them
/// (inclusive at both ends; a strict bound such as `> 0` is said in the description).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Range {
    /// No numeric bound (strings, booleans, or bounds that depend on other settings).
    Any,
    /// A double within [from, to].
    Float(f64, f64),
    /// An integer within [from, to].
    Int(i64, i64),
}

/// Doubles `>= 0` (`> 0` where the description says so): what most checks ask. `f64::MAX`
/// rather than infinity, since the checks refuse non-finite values.
pub const NON_NEGATIVE: Range = Range::Float(0.0, f64::MAX);
/// Integers `>= 0`.
pub const COUNT: Range = Range::Int(0, i64::MAX);
/// Integers `>= 1`.
pub const AT_LEAST_ONE: Range = Range::Int(1, i64::MAX);
/// A probability.
pub const PROBABILITY: Range = Range::Float(0.0, 1.0);

/// One parameter: its dotted name (`selection.mu1` for a nested field), its description
/// for `ros2 param describe`, and its bounds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParamSpec {
    /// The parameter's name: the field's, nested fields joined by dots.
    pub name: &'static str,
    /// What the parameter does, its unit and the rule its check applies.
    pub description: &'static str,
    /// The bounds the check enforces on its own (combinations are in the description).
    pub range: Range,
}

/// A [`ParamSpec`] in a table.
pub const fn spec(name: &'static str, description: &'static str, range: Range) -> ParamSpec {
    ParamSpec {
        name,
        description,
        range,
    }
}

/// `t` as JSON with every `f32` written as its shortest decimal: 0.45f32 is 0.45, not the
/// 0.44999998807907104 that widening it to f64 gives (what `ros2 param get` showed).
pub(crate) fn exact_value<T: Serialize>(t: &T) -> Result<Value, RosError> {
    let bad = |e: serde_json::Error| RosError::Param {
        name: "(struct)".into(),
        msg: e.to_string(),
    };
    let text = serde_json::to_string(t).map_err(bad)?;
    serde_json::from_str(&text).map_err(bad)
}

/// Why a node's settings were refused; it names the parameter.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct SettingsError(
    /// The message: the parameter's name, its value and the rule it breaks.
    pub String,
);

impl SettingsError {
    /// The error saying `msg`.
    pub fn new(msg: String) -> Self {
        SettingsError(msg)
    }
}

impl From<SettingsError> for super::error::NodeFailure {
    fn from(e: SettingsError) -> Self {
        super::runner::NodeFailure::Config(e.0)
    }
}

/// The longest time a parameter may give, s (11.6 days): far beyond any period or timeout a
/// node needs, and far below where `Instant + Duration` overflows (a panic).
pub const MAX_SECONDS: f64 = 1e6;

/// The largest camera image side a node accepts, pixels: 8192 x 8192 RGB is 200 MB a frame;
/// a side up to u32::MAX would abort the process on allocation.
pub const MAX_IMAGE_SIDE: u32 = 8192;

/// `secs`, the value of parameter `name`, as a period: a positive time up to
/// [`MAX_SECONDS`]; anything else (0, negative, NaN, infinite, 1e20) is refused.
pub fn period(name: &str, secs: f64) -> Result<std::time::Duration, SettingsError> {
    if secs <= 0.0 {
        return Err(SettingsError(format!(
            "{name}: {secs} is not a positive time in seconds"
        )));
    }
    wait(name, secs)
}

/// [`period`] that also accepts 0 (a timeout that does not wait).
pub fn wait(name: &str, secs: f64) -> Result<std::time::Duration, SettingsError> {
    match std::time::Duration::try_from_secs_f64(secs) {
        Ok(d) if secs <= MAX_SECONDS => Ok(d),
        _ => Err(SettingsError(format!(
            "{name}: {secs} is not a time in seconds from 0 to {MAX_SECONDS}"
        ))),
    }
}

/// The parameters of a settings value: (dotted name, value) for each leaf, in field order;
/// unset optional fields (null) are left out.
pub(crate) fn leaf_params(v: &Value) -> Vec<(String, Value)> {
    fn walk(prefix: &str, v: &Value, out: &mut Vec<(String, Value)>) {
        match v {
            Value::Object(m) => {
                for (k, f) in m {
                    let name = if prefix.is_empty() {
                        k.clone()
                    } else {
                        format!("{prefix}.{k}")
                    };
                    walk(&name, f, out);
                }
            }
            Value::Null => {}
            other => out.push((prefix.to_string(), other.clone())),
        }
    }
    let mut out = Vec::new();
    walk("", v, &mut out);
    out
}

/// The leaves of `settings` that `specs` does not describe: empty for a complete table (each
/// node's tests assert it).
pub fn undescribed<T: Serialize>(settings: &T, specs: &[ParamSpec]) -> Vec<String> {
    let Ok(v) = exact_value(settings) else {
        return vec!["(not serialisable)".into()];
    };
    leaf_params(&v)
        .into_iter()
        .map(|(n, _)| n)
        .filter(|n| !specs.iter().any(|s| s.name == n))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[derive(Serialize)]
    struct Inner {
        mu1: f32,
        mu2: f32,
    }

    #[derive(Serialize)]
    struct Outer {
        seed: u64,
        selection: Inner,
        rear: Option<f64>,
    }

    #[test]
    fn periods_are_positive_and_bounded() {
        assert_eq!(
            period("p", 0.25).unwrap(),
            std::time::Duration::from_millis(250)
        );
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY, 1e20, MAX_SECONDS * 2.0] {
            let e = period("diagnostics_period", bad).unwrap_err();
            assert!(e.0.starts_with("diagnostics_period: "), "{bad}: {e}");
        }
        assert!(wait("t", 0.0).unwrap().is_zero());
        assert!(wait("t", -0.5).is_err() && wait("t", 1e20).is_err());
    }

    #[test]
    fn f32_fields_keep_their_decimal_and_nesting_is_dotted() {
        let o = Outer {
            seed: 3,
            selection: Inner {
                mu1: 0.45,
                mu2: 0.95,
            },
            rear: None,
        };
        let v = exact_value(&o).unwrap();
        // The widened value would be 0.44999998807907104.
        assert_eq!(v["selection"]["mu1"].as_f64(), Some(0.45));
        assert_eq!(
            leaf_params(&v),
            vec![
                ("seed".to_string(), json!(3)),
                ("selection.mu1".to_string(), json!(0.45)),
                ("selection.mu2".to_string(), json!(0.95)),
            ]
        );
        let specs = [
            spec("seed", "s", COUNT),
            spec("selection.mu1", "m", PROBABILITY),
        ];
        assert_eq!(undescribed(&o, &specs), vec!["selection.mu2".to_string()]);
    }
}
