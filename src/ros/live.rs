//! Parameters a node applies while it runs ([`super::Node::live_params`]).
//!
//! ROS 2: ros2-client serves the standard parameter services (rcl_interfaces list, get,
//! set, describe) from the node's parameter store; this module is the validator and set
//! action behind them. A set of a live parameter is checked against the group it belongs to
//! and answered with the reason when refused; a set of any other parameter is refused, as the
//! node read it at start and would not apply it. ROS 1: the parameter server is read again at
//! each poll (what `rosparam set` changes).

use serde::de::DeserializeOwned;
use serde_json::Value;
use std::cell::Cell;
use std::collections::HashSet;
use std::marker::PhantomData;
use std::panic::Location;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

thread_local! {
    /// True while this thread runs [`LiveRegistry::declaring`]: the node setting its own
    /// parameters. Per thread, so that a `ros2 param set` answered meanwhile on the
    /// services' thread is still checked.
    static DECLARING: Cell<bool> = const { Cell::new(false) };
}

/// Whether a whole group's value is acceptable.
pub(crate) type Check = Arc<dyn Fn(&Value) -> Result<(), String> + Send + Sync>;

/// The path of `name` inside the group `prefix`: "" for the group itself (a plain value),
/// `a.b` for `prefix.a.b`; None when `name` is outside the group.
pub(crate) fn relative<'a>(prefix: &str, name: &'a str) -> Option<&'a str> {
    if name == prefix {
        Some("")
    } else {
        name.strip_prefix(prefix)?.strip_prefix('.')
    }
}

/// The leaves of `v` as (`prefix.path`, value): the parameter names of a group.
pub(crate) fn leaves(prefix: &str, v: &Value) -> Vec<(String, Value)> {
    fn walk(name: String, v: &Value, out: &mut Vec<(String, Value)>) {
        match v {
            Value::Object(m) => {
                for (k, f) in m {
                    walk(format!("{name}.{k}"), f, out);
                }
            }
            other => out.push((name, other.clone())),
        }
    }
    let mut out = Vec::new();
    walk(prefix.to_string(), v, &mut out);
    out
}

/// Replaces the leaf at `path` ("" for a plain value) with `new`; false when there is no
/// such leaf (a group cannot be replaced whole, an unknown field cannot be added).
pub(crate) fn set_leaf(v: &mut Value, path: &str, new: Value) -> bool {
    let mut at = v;
    if !path.is_empty() {
        for key in path.split('.') {
            match at {
                Value::Object(m) => match m.get_mut(key) {
                    Some(f) => at = f,
                    None => return false,
                },
                _ => return false,
            }
        }
    }
    if at.is_object() {
        return false;
    }
    *at = new;
    true
}

/// The value at leaf `path` of `v`, if there is one.
pub(crate) fn get_leaf<'a>(v: &'a Value, path: &str) -> Option<&'a Value> {
    if path.is_empty() {
        return Some(v);
    }
    path.split('.').try_fold(v, |at, key| at.get(key))
}

struct Entry {
    prefix: String,
    value: Value,
    check: Check,
    generation: u64,
}

/// The live groups of one ROS 2 node, shared with ros2-client's parameter store through the
/// validator and the set action.
#[derive(Default)]
pub(crate) struct LiveRegistry {
    /// False while the node is created (its start-up parameters are checked by the node).
    serving: AtomicBool,
    /// The parameters the node declared (besides the live ones): a set of any other name
    /// is answered "not declared", as rclcpp does.
    declared: Mutex<HashSet<String>>,
    entries: Mutex<Vec<Entry>>,
}

impl LiveRegistry {
    fn lock(&self) -> std::sync::MutexGuard<'_, Vec<Entry>> {
        self.entries.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// From now on, only live parameters may be set.
    pub(crate) fn serve(&self) {
        self.serving.store(true, Ordering::SeqCst);
    }

    fn find<'a>(entries: &'a mut [Entry], name: &str) -> Option<(&'a mut Entry, String)> {
        entries.iter_mut().find_map(|e| {
            let path = relative(&e.prefix, name)?.to_string();
            get_leaf(&e.value, &path)
                .is_some_and(|l| !l.is_object())
                .then_some((e, path))
        })
    }

    /// Runs `f` (the node setting its own parameter `name`) with every value accepted on
    /// this thread only, and records `name` as declared.
    pub(crate) fn declaring<R>(&self, name: &str, f: impl FnOnce() -> R) -> R {
        self.mark_declared(name);
        DECLARING.with(|d| d.set(true));
        let r = f();
        DECLARING.with(|d| d.set(false));
        r
    }

    /// Records `name` as a parameter of the node (read-only unless a live group has it).
    pub(crate) fn mark_declared(&self, name: &str) {
        self.declared
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .insert(name.to_string());
    }

    /// Whether a live group has the leaf `name`.
    pub(crate) fn covers(&self, name: &str) -> bool {
        Self::find(&mut self.lock(), name).is_some()
    }

    fn open(&self) -> bool {
        !self.serving.load(Ordering::SeqCst) || DECLARING.with(Cell::get)
    }

    /// Whether parameter `name` may become `value` (None: deleted).
    pub(crate) fn validate(&self, name: &str, value: Option<Value>) -> Result<(), String> {
        if self.open() {
            return Ok(());
        }
        let mut entries = self.lock();
        let Some((e, path)) = Self::find(&mut entries, name) else {
            let declared = self.declared.lock().unwrap_or_else(|e| e.into_inner());
            if !declared.contains(name) {
                return Err(format!("parameter {name} is not declared by this node"));
            }
            return Err(format!(
                "parameter {name} is read-only: the node reads it at start; restart the node \
                 to change it"
            ));
        };
        let Some(value) = value else {
            return Err(format!("parameter {name} cannot be deleted"));
        };
        let mut candidate = e.value.clone();
        set_leaf(&mut candidate, &path, value);
        (e.check)(&candidate).map_err(|m| format!("{name}: {m}"))
    }

    /// Parameter `name` was set (after [`LiveRegistry::validate`] accepted it).
    pub(crate) fn applied(&self, name: &str, value: Option<Value>) {
        if self.open() {
            return;
        }
        let mut entries = self.lock();
        if let (Some((e, path)), Some(v)) = (Self::find(&mut entries, name), value) {
            if set_leaf(&mut e.value, &path, v) {
                e.generation += 1;
            }
        }
    }

    /// Adds a group; returns its index.
    pub(crate) fn register(&self, prefix: &str, value: Value, check: Check) -> usize {
        let mut entries = self.lock();
        entries.push(Entry {
            prefix: prefix.to_string(),
            value,
            check,
            generation: 0,
        });
        entries.len() - 1
    }

    fn snapshot(&self, index: usize) -> (u64, Value) {
        let entries = self.lock();
        let e = &entries[index];
        (e.generation, e.value.clone())
    }
}

/// Where a group's new values come from: the ROS 2 registry or, on ROS 1, the parameter
/// server. A backend makes one per group.
pub(crate) trait LiveSource: Send + Sync {
    /// The group's whole new value if it changed since the last call and passed its check;
    /// `caller` is where the node polled, for the log of a refused value.
    fn poll(&mut self, caller: &'static Location<'static>) -> Option<Value>;
}

/// A group of the ROS 2 registry, registered at `index`.
struct RegistrySource {
    registry: Arc<LiveRegistry>,
    index: usize,
    generation: u64,
}

impl LiveSource for RegistrySource {
    fn poll(&mut self, _caller: &'static Location<'static>) -> Option<Value> {
        let (g, value) = self.registry.snapshot(self.index);
        if g == self.generation {
            return None;
        }
        self.generation = g;
        Some(value)
    }
}

/// The group registered at `index` of `registry`: changes from now on are reported.
pub(crate) fn registry_source(registry: Arc<LiveRegistry>, index: usize) -> Box<dyn LiveSource> {
    let (generation, _) = registry.snapshot(index);
    Box::new(RegistrySource {
        registry,
        index,
        generation,
    })
}

/// A group of parameters that the node applies while it runs: a struct whose fields are the
/// parameters `prefix.field` (nested structs `prefix.outer.inner`), or a plain value that is
/// the parameter `prefix`. Made by [`super::Node::live_params`].
pub struct LiveParams<T> {
    source: Box<dyn LiveSource>,
    _t: PhantomData<fn() -> T>,
}

impl<T> LiveParams<T> {
    /// The group whose values come from `source`.
    pub(crate) fn new(source: Box<dyn LiveSource>) -> Self {
        LiveParams {
            source,
            _t: PhantomData,
        }
    }
}

impl<T: DeserializeOwned> LiveParams<T> {
    /// The group's new value if a parameter of it changed since the last call (or since it
    /// was made), else None. Cheap on ROS 2 (a lock); on ROS 1 it asks the parameter server
    /// (one XML-RPC call), so call it where the value is used, not in a tight loop. On ROS 1
    /// a value that fails the group's check is logged (once) and ignored; ROS 2 refuses it
    /// before it is stored.
    #[track_caller]
    pub fn poll(&mut self) -> Option<T> {
        let v = self.source.poll(Location::caller())?;
        serde_json::from_value(v).ok()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn registry() -> (LiveRegistry, usize) {
        let r = LiveRegistry::default();
        let check: Check = Arc::new(|v: &Value| {
            let (a, b) = (v["mu1"].as_f64(), v["mu2"].as_f64());
            match (a, b) {
                (Some(a), Some(b)) if a <= b => Ok(()),
                (Some(_), Some(_)) => Err("mu1 above mu2".into()),
                _ => Err("not numbers".into()),
            }
        });
        let i = r.register("selection", json!({"mu1": 0.4, "mu2": 0.9}), check);
        r.register(
            "paused",
            json!(false),
            Arc::new(|v: &Value| match v {
                Value::Bool(_) => Ok(()),
                _ => Err("not a bool".into()),
            }),
        );
        (r, i)
    }

    #[test]
    fn start_up_parameters_pass_until_serving() {
        let (r, _) = registry();
        assert!(r.validate("seed", Some(json!(3))).is_ok());
        r.serve();
        r.declaring("seed", || ());
        let e = r.validate("seed", Some(json!(3))).unwrap_err();
        assert!(e.contains("restart"), "{e}");
        let e = r.validate("foo", Some(json!(3))).unwrap_err();
        assert_eq!(e, "parameter foo is not declared by this node");
        // A group is not a parameter; unknown fields are not either.
        assert!(r.validate("selection", Some(json!(1))).is_err());
        assert!(r.validate("selection.mu3", Some(json!(0.5))).is_err());
        assert!(r.validate("selectionx.mu1", Some(json!(0.5))).is_err());
    }

    #[test]
    fn only_the_declaring_thread_bypasses_the_checks() {
        let (r, _) = registry();
        r.serve();
        let r = Arc::new(r);
        let r2 = r.clone();
        let (inside, outside) = r.declaring("seed", move || {
            let inside = r2.validate("seed", Some(json!(4))).is_ok();
            let r3 = r2.clone();
            // What the services' thread sees meanwhile.
            let outside = std::thread::spawn(move || r3.validate("seed", Some(json!(4))))
                .join()
                .unwrap();
            (inside, outside)
        });
        assert!(inside);
        assert!(outside.unwrap_err().contains("read-only"));
        assert!(r.validate("seed", Some(json!(4))).is_err());
    }

    #[test]
    fn sets_are_checked_against_the_group() {
        let (r, i) = registry();
        r.serve();
        assert!(r.validate("selection.mu1", Some(json!(0.95))).is_err());
        assert!(r.validate("selection.mu1", Some(json!("x"))).is_err());
        assert!(r.validate("selection.mu1", None).is_err());
        assert!(r.validate("paused", Some(json!(1))).is_err());
        assert_eq!(r.snapshot(i), (0, json!({"mu1": 0.4, "mu2": 0.9})));
        r.validate("selection.mu1", Some(json!(0.0))).unwrap();
        r.applied("selection.mu1", Some(json!(0.0)));
        assert_eq!(r.snapshot(i), (1, json!({"mu1": 0.0, "mu2": 0.9})));
        // Checked against the value just applied: mu2 may now go down to 0.
        r.validate("selection.mu2", Some(json!(0.0))).unwrap();
        r.validate("paused", Some(json!(true))).unwrap();
        r.applied("paused", Some(json!(true)));
        assert_eq!(r.snapshot(1), (1, json!(true)));
    }

    #[test]
    fn ros2_poll_sees_each_change_once() {
        let (r, i) = registry();
        r.serve();
        let registry = Arc::new(r);
        let mut live: LiveParams<serde_json::Map<String, Value>> =
            LiveParams::new(registry_source(registry.clone(), i));
        assert_eq!(live.poll(), None);
        registry.applied("selection.mu2", Some(json!(1.0)));
        let v = live.poll().expect("a change");
        assert_eq!(v["mu2"], json!(1.0));
        assert_eq!(live.poll(), None);
    }

    #[test]
    fn leaves_name_nested_fields() {
        let v = json!({"a": 1, "b": {"c": true}});
        assert_eq!(
            leaves("p", &v),
            vec![("p.a".into(), json!(1)), ("p.b.c".into(), json!(true))]
        );
        assert_eq!(
            leaves("paused", &json!(false)),
            vec![("paused".into(), json!(false))]
        );
    }
}
