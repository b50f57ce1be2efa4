//! rcl_interfaces' six parameter services (list, get, set, describe, get_types,
//! set_atomically), served in the request/reply mapping of the rmw named by
//! `RMW_IMPLEMENTATION`, so that `ros2 param` works on whichever rmw its user runs.
//!
//! ros2-client 0.12 serves these services itself only in the Enhanced mapping
//! (rmw_fastrtps_cpp's: the request id travels as an inline QoS). rmw_cyclonedds_cpp puts
//! `cdds_request_header_t { uint64 guid; int64 seq; }` at the start of every request and
//! reply body instead, and a server must echo it unchanged. So the node turns ros2-client's
//! built-in services off and serves all six here, with servers ros2-client makes in the
//! chosen [`ServiceMapping`]: one code path for every mapping; only the wrapper differs.
//!
//! ros2-client's Cyclone wrapper reads the header's seq as two 32-bit halves (high first),
//! so the number inside Rust is not rmw's seq (rmw's 1, bytes `01 00 .. 00`, becomes 2^32);
//! it writes the halves back the same way, so the bytes round-trip unchanged, and nothing
//! here reads the number (tests/ros2/params_rmw.rs checks the bytes on the wire).
//!
//! Not done, because RustDDS 0.15 always announces empty USER_DATA for its endpoints and has
//! no API to set it: rmw_cyclonedds' `serviceid=...;` on the rq reader and rr writer. Its
//! clients then fall back to "a reader on rq/ and a writer on rr/ are matched"
//! (`check_for_service_reader_writer` in rmw_node.cpp), which ours are.

use super::error::RosError;
use futures::StreamExt;
use ros2_client::dds::rustdds::GUID;
use ros2_client::dds::{Context, Node, Server, ServiceMapping};
use ros2_client::parameters::{raw, Parameter, ParameterDescriptor, ParameterValue};
use ros2_client::qos::{Durability, History, QosProfile, Reliability, WhenFull};
use ros2_client::rcl_interfaces as rcl;
use ros2_client::{Message, Name, RmwRequestId, ServiceTypeName};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// The mapping for `RMW_IMPLEMENTATION`'s value: unset or Fast DDS: Enhanced (ROS 2's
/// default rmw); Cyclone DDS: Cyclone's request header. Any other rmw is refused at start
/// rather than left to time out on every call.
pub(crate) fn mapping_for(rmw: Option<&str>) -> Result<ServiceMapping, RosError> {
    match rmw.map(str::trim) {
        None | Some("") | Some("rmw_fastrtps_cpp") | Some("rmw_fastrtps_dynamic_cpp") => {
            Ok(ServiceMapping::Enhanced)
        }
        Some("rmw_cyclonedds_cpp") => Ok(ServiceMapping::Cyclone),
        Some(other) => Err(RosError::Config(format!(
            "RMW_IMPLEMENTATION={other}: the ROS 2 nodes serve their parameter services \
             for rmw_fastrtps_cpp (also when unset) and rmw_cyclonedds_cpp only"
        ))),
    }
}

/// The mapping for this process's `RMW_IMPLEMENTATION`.
pub(crate) fn mapping_from_env() -> Result<ServiceMapping, RosError> {
    mapping_for(std::env::var("RMW_IMPLEMENTATION").ok().as_deref())
}

/// Checks one value before any of a `set_parameters_atomically` request is applied (the
/// node's parameter validator: the same rules `set_parameters` meets).
pub(crate) type Validate = Arc<dyn Fn(&str, &ParameterValue) -> Result<(), String> + Send + Sync>;

/// What `describe_parameters` answers for a parameter and its current value.
pub(crate) type Describe = Arc<dyn Fn(&str, &ParameterValue) -> ParameterDescriptor + Send + Sync>;

type Srv<Q, A> = Server<Q, A>;

/// The six servers of one node.
pub(crate) struct ParameterServices {
    get: Srv<rcl::GetParametersRequest, rcl::GetParametersResponse>,
    types: Srv<rcl::GetParameterTypesRequest, rcl::GetParameterTypesResponse>,
    set: Srv<rcl::SetParametersRequest, rcl::SetParametersResponse>,
    atomic: Srv<rcl::SetParametersRequest, rcl::SetParametersAtomicallyResponse>,
    list: Srv<rcl::ListParametersRequest, rcl::ListParametersResponse>,
    describe: Srv<rcl::DescribeParametersRequest, rcl::DescribeParametersResponse>,
}

fn server<Q, A>(
    node: &mut Node,
    mapping: ServiceMapping,
    fq_node: &str,
    service: &str,
    srv_type: &str,
) -> Result<Server<Q, A>, RosError>
where
    Q: Message + Clone + 'static,
    A: Message + 'static,
{
    // rmw_qos_profile_services_default: reliable, volatile, keep last 10.
    let qos = QosProfile::subscription_default()
        .reliability(Reliability::Reliable {
            when_full: WhenFull::DEFAULT,
        })
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth: 10 });
    let name = Name::new(fq_node, service)
        .map_err(|e| RosError::Ros2(format!("service name {fq_node}/{service}: {e:?}")))?;
    node.create_server(
        mapping,
        &name,
        &ServiceTypeName::new("rcl_interfaces", srv_type),
        qos.clone(),
        qos,
    )
    .map_err(|e| RosError::Ros2(format!("{fq_node}/{service} server: {e:?}")))
}

impl ParameterServices {
    /// Creates the servers on `node` (whose built-in parameter services must be off).
    pub(crate) fn create(node: &mut Node, mapping: ServiceMapping) -> Result<Self, RosError> {
        let fq = node.fully_qualified_name();
        Ok(ParameterServices {
            get: server(node, mapping, &fq, "get_parameters", "GetParameters")?,
            types: server(
                node,
                mapping,
                &fq,
                "get_parameter_types",
                "GetParameterTypes",
            )?,
            set: server(node, mapping, &fq, "set_parameters", "SetParameters")?,
            atomic: server(
                node,
                mapping,
                &fq,
                "set_parameters_atomically",
                "SetParametersAtomically",
            )?,
            list: server(node, mapping, &fq, "list_parameters", "ListParameters")?,
            describe: server(
                node,
                mapping,
                &fq,
                "describe_parameters",
                "DescribeParameters",
            )?,
        })
    }

    /// Answers requests on a thread of its own until the process ends.
    pub(crate) fn spawn(
        self,
        node: Arc<Mutex<Node>>,
        context: Context,
        validate: Validate,
        describe: Describe,
    ) -> Result<(), RosError> {
        let fq = node
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .fully_qualified_name();
        std::thread::Builder::new()
            .name(format!("ros2-params-{fq}"))
            .spawn(move || {
                futures::executor::block_on(self.run(node, context, validate, describe, fq))
            })
            .map(|_| ())
            .map_err(|e| RosError::Ros2(format!("spawn parameter services: {e:?}")))
    }

    async fn run(
        self,
        node: Arc<Mutex<Node>>,
        context: Context,
        validate: Validate,
        describe_param: Describe,
        fq: String,
    ) {
        let lock = || node.lock().unwrap_or_else(|e| e.into_inner());
        let reply_topic = |srv: &str| format!("rr{fq}/{srv}Reply");
        let mut get = self.get.receive_request_stream();
        let mut types = self.types.receive_request_stream();
        let mut set = self.set.receive_request_stream();
        let mut atomic = self.atomic.receive_request_stream();
        let mut list = self.list.receive_request_stream();
        let mut describe = self.describe.receive_request_stream();
        // A request that cannot be decoded (e.g. another rmw's mapping) gets no reply, as
        // with rmw; it is logged once per service so a wrong RMW_IMPLEMENTATION shows.
        let mut warned = std::collections::HashSet::new();
        let mut bad = |srv: &str, e: &dyn std::fmt::Debug| {
            if warned.insert(srv.to_string()) {
                eprintln!(
                    "[WARN] {fq}/{srv}: undecodable request ({e:?}); is the client's \
                     RMW_IMPLEMENTATION the node's?"
                );
            }
        };
        loop {
            futures::select! {
                r = get.select_next_some() => match r {
                    Ok((id, q)) => {
                        let a = get_parameters(&lock(), &q.names);
                        wait_for_reader(&context, &reply_topic("get_parameters"), id);
                        let _ = self.get.async_send_response(id, a).await;
                    }
                    Err(e) => bad("get_parameters", &e),
                },
                r = types.select_next_some() => match r {
                    Ok((id, q)) => {
                        let a = get_parameter_types(&lock(), &q.names);
                        wait_for_reader(&context, &reply_topic("get_parameter_types"), id);
                        let _ = self.types.async_send_response(id, a).await;
                    }
                    Err(e) => bad("get_parameter_types", &e),
                },
                r = set.select_next_some() => match r {
                    Ok((id, q)) => {
                        let a = set_parameters(&lock(), &*validate, q.parameter);
                        wait_for_reader(&context, &reply_topic("set_parameters"), id);
                        let _ = self.set.async_send_response(id, a).await;
                    }
                    Err(e) => bad("set_parameters", &e),
                },
                r = atomic.select_next_some() => match r {
                    Ok((id, q)) => {
                        let a = set_parameters_atomically(&lock(), &*validate, q.parameter);
                        wait_for_reader(&context, &reply_topic("set_parameters_atomically"), id);
                        let _ = self.atomic.async_send_response(id, a).await;
                    }
                    Err(e) => bad("set_parameters_atomically", &e),
                },
                r = list.select_next_some() => match r {
                    Ok((id, q)) => {
                        let names = lock().list_parameters();
                        let a = rcl::ListParametersResponse {
                            result: list_parameters(names, &q.prefixes, q.depth),
                        };
                        wait_for_reader(&context, &reply_topic("list_parameters"), id);
                        let _ = self.list.async_send_response(id, a).await;
                    }
                    Err(e) => bad("list_parameters", &e),
                },
                r = describe.select_next_some() => match r {
                    Ok((id, q)) => {
                        let a = describe_parameters(&lock(), &*describe_param, &q.names);
                        wait_for_reader(&context, &reply_topic("describe_parameters"), id);
                        let _ = self.describe.async_send_response(id, a).await;
                    }
                    Err(e) => bad("describe_parameters", &e),
                },
            }
        }
    }
}

/// What rmw_cyclonedds' server does before replying (`rmw_send_response`, rmw_node.cpp):
/// wait up to 100 ms until the client's reply reader is known, because a volatile reply sent
/// before that is lost and rmw's clients do not ask twice. Without USER_DATA the client is
/// recognised by its participant: in both mappings the request id's first 8 bytes are the
/// request writer's, which share its participant's GUID prefix with its reply reader.
fn wait_for_reader(context: &Context, reply_topic: &str, id: RmwRequestId) {
    let client = id.writer_gid.to_bytes16();
    let end = Instant::now() + Duration::from_millis(100);
    loop {
        let known = context
            .domain_participant()
            .discovered_readers()
            .iter()
            .any(|r| {
                let guid: GUID = r.reader_proxy.remote_reader_guid;
                r.subscription_topic_data.topic_name == reply_topic
                    && guid.to_bytes()[..8] == client[..8]
            });
        if known || Instant::now() >= end {
            return;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

fn get_parameters(node: &Node, names: &[String]) -> rcl::GetParametersResponse {
    rcl::GetParametersResponse {
        values: names
            .iter()
            .map(|n| {
                node.get_parameter(n)
                    .unwrap_or(ParameterValue::NotSet)
                    .into()
            })
            .collect(),
    }
}

fn get_parameter_types(node: &Node, names: &[String]) -> rcl::GetParameterTypesResponse {
    rcl::GetParameterTypesResponse {
        values: names
            .iter()
            .map(|n| {
                ParameterValue::to_parameter_type_raw(
                    &node.get_parameter(n).unwrap_or(ParameterValue::NotSet),
                )
            })
            .collect(),
    }
}

/// Each parameter on its own, as rclcpp: one result per parameter, refusals with the
/// validator's reason. The validator is asked first also for the parameters ros2-client
/// judges itself (use_sim_time), which the node reads only at start.
fn set_parameters(
    node: &Node,
    validate: &(dyn Fn(&str, &ParameterValue) -> Result<(), String> + Send + Sync),
    params: Vec<raw::Parameter>,
) -> rcl::SetParametersResponse {
    rcl::SetParametersResponse {
        results: params
            .into_iter()
            .map(|p| {
                let Parameter { name, value } = Parameter::from(p);
                validate(&name, &value)
                    .and_then(|()| node.set_parameter(&name, value))
                    .into()
            })
            .collect(),
    }
}

/// All or nothing: every value is validated before the first is set.
fn set_parameters_atomically(
    node: &Node,
    validate: &(dyn Fn(&str, &ParameterValue) -> Result<(), String> + Send + Sync),
    params: Vec<raw::Parameter>,
) -> rcl::SetParametersAtomicallyResponse {
    let params: Vec<Parameter> = params.into_iter().map(Parameter::from).collect();
    let result = params
        .iter()
        .try_for_each(|p| validate(&p.name, &p.value))
        .and_then(|()| {
            params
                .into_iter()
                .try_for_each(|p| node.set_parameter(&p.name, p.value))
        });
    rcl::SetParametersAtomicallyResponse {
        result: result.into(),
    }
}

fn describe_parameters(
    node: &Node,
    describe: &(dyn Fn(&str, &ParameterValue) -> ParameterDescriptor + Send + Sync),
    names: &[String],
) -> rcl::DescribeParametersResponse {
    rcl::DescribeParametersResponse {
        values: names
            .iter()
            .map(|n| match node.get_parameter(n) {
                Some(v) => describe(n, &v),
                None => ParameterDescriptor::unknown(n),
            })
            .map(raw::ParameterDescriptor::from)
            .collect(),
    }
}

/// rclcpp's ListParameters: no prefixes lists the names with fewer than `depth` dots (0: no
/// limit); else the names equal to a prefix or under `prefix.` within `depth` more levels.
/// `prefixes` are the listed names' namespaces (up to their last dot).
fn list_parameters(
    mut names: Vec<String>,
    prefixes: &[String],
    depth: u64,
) -> rcl::ListParametersResult {
    names.sort();
    let within = |dots: usize| depth == 0 || (dots as u64) < depth;
    let names: Vec<String> = names
        .into_iter()
        .filter(|name| {
            (prefixes.is_empty() && within(name.matches('.').count()))
                || prefixes.iter().any(|p| {
                    name == p
                        || name
                            .strip_prefix(p.as_str())
                            .and_then(|rest| rest.strip_prefix('.'))
                            .is_some_and(|rest| within(rest.matches('.').count() + 1))
                })
        })
        .collect();
    let mut spaces: Vec<String> = Vec::new();
    for n in &names {
        if let Some((space, _)) = n.rsplit_once('.') {
            if !spaces.iter().any(|s| s == space) {
                spaces.push(space.to_string());
            }
        }
    }
    rcl::ListParametersResult {
        names,
        prefixes: spaces,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rmw_implementation_picks_the_mapping() {
        assert_eq!(mapping_for(None).unwrap(), ServiceMapping::Enhanced);
        assert_eq!(mapping_for(Some("")).unwrap(), ServiceMapping::Enhanced);
        assert_eq!(
            mapping_for(Some("rmw_fastrtps_cpp")).unwrap(),
            ServiceMapping::Enhanced
        );
        assert_eq!(
            mapping_for(Some("rmw_cyclonedds_cpp")).unwrap(),
            ServiceMapping::Cyclone
        );
        assert!(mapping_for(Some("rmw_zenoh_cpp")).is_err());
    }

    #[test]
    fn list_follows_rclcpp() {
        let names = ["seed", "selection.mu1", "selection.mu2", "a.b.c"]
            .map(String::from)
            .to_vec();
        let all = list_parameters(names.clone(), &[], 0);
        assert_eq!(all.names.len(), 4);
        assert_eq!(all.prefixes, vec!["a.b", "selection"]);
        assert_eq!(list_parameters(names.clone(), &[], 1).names, vec!["seed"]);
        // rclcpp counts the dot after the prefix too: `selection.mu1` is depth 1 below
        // `selection` only when depth > 1.
        let sel = list_parameters(names.clone(), &["selection".into()], 2);
        assert_eq!(sel.names, vec!["selection.mu1", "selection.mu2"]);
        assert!(list_parameters(names.clone(), &["a".into()], 2)
            .names
            .is_empty());
        assert_eq!(
            list_parameters(names, &["a".into()], 3).names,
            vec!["a.b.c"]
        );
    }
}
