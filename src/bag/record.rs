//! `radae-nav record`: a ROS 2 recorder over DDS, like `ros2 bag record -s mcap`.
//!
//! It watches DDS discovery for remote writers on ROS topics (`rt/...`), subscribes to each
//! with a reader whose QoS the writer can match (reliable only when the writer is, and
//! transient-local when the writer is, so latched state is caught), and stores each sample's
//! serialized bytes as they came: no decoding, so types this program does not know are
//! recorded too (with an empty schema; the types in [`crate::ros::msg::catalog`] and
//! std_msgs' one-field wrappers such as `std_msgs/String` get their full definitions).

use super::rosbag2::{BagWriter, DurationYaml, OfferedQos, TopicInfo};
use super::{ros2_type_from_dds, short_type, BagError};
use ros2_client::dds::rustdds;
use rustdds::no_key::{Decode, DefaultDecoder, DeserializerAdapter};
use rustdds::policy::{Durability, History, Liveliness, Reliability};
use rustdds::{QosPolicyBuilder, RepresentationIdentifier, TopicKind};
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

/// A sample exactly as it was on the wire: the 4-byte encapsulation header (representation
/// identifier, options zeroed) and the serialized body.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RawCdr(pub Vec<u8>);

/// RustDDS adapter that keeps the bytes instead of deserializing them.
pub struct RawAdapter;

const RAW_ENCODINGS: [RepresentationIdentifier; 4] = [
    RepresentationIdentifier::CDR_LE,
    RepresentationIdentifier::CDR_BE,
    RepresentationIdentifier::CDR2_LE,
    RepresentationIdentifier::CDR2_BE,
];

impl DeserializerAdapter<RawCdr> for RawAdapter {
    type Error = std::convert::Infallible;
    type Decoded = RawCdr;
    fn supported_encodings() -> &'static [RepresentationIdentifier] {
        &RAW_ENCODINGS
    }
    fn transform_decoded(decoded: RawCdr) -> RawCdr {
        decoded
    }
}

/// The decoder behind [`RawAdapter`]: prepends the encapsulation header to the body.
#[derive(Debug, Clone, Copy)]
pub struct RawDecoder;

impl<'de> Decode<'de, RawCdr> for RawDecoder {
    type Error = std::convert::Infallible;
    fn decode_bytes(
        self,
        input_bytes: &'de [u8],
        encoding: RepresentationIdentifier,
    ) -> Result<RawCdr, Self::Error> {
        let mut v = Vec::with_capacity(input_bytes.len() + 4);
        v.extend_from_slice(&encoding.to_bytes());
        v.extend_from_slice(&[0, 0]);
        v.extend_from_slice(input_bytes);
        Ok(RawCdr(v))
    }
}

impl DefaultDecoder<RawCdr> for RawAdapter {
    type Decoder = RawDecoder;
    const DECODER: RawDecoder = RawDecoder;
}

/// What to record.
#[derive(Debug, Clone)]
pub struct RecordOptions {
    /// The bag directory to create.
    pub out: PathBuf,
    /// Stop after this long (None: until stopped).
    pub duration: Option<Duration>,
    /// Topics to record (absolute names; relative ones get a leading `/`); empty: all.
    pub topics: Vec<String>,
    /// Print each topic as it is discovered.
    pub verbose: bool,
}

/// Messages recorded per topic, when recording ended.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordSummary {
    /// (topic, type, messages).
    pub topics: Vec<(String, String, u64)>,
    /// The bag directory.
    pub out: PathBuf,
}

impl RecordSummary {
    /// One line per topic.
    pub fn table(&self) -> String {
        let mut s = format!("recorded {}\n", self.out.display());
        for (t, ty, n) in &self.topics {
            s.push_str(&format!("{n:>8}  {t}  [{ty}]\n"));
        }
        s
    }
}

/// The ROS 2 definition (`ros2msg` schema) of `pkg/msg/Name` when this program knows it.
pub fn known_definition(ros2_type: &str) -> Option<&'static str> {
    let short = short_type(ros2_type);
    crate::ros::msg::catalog()
        .into_iter()
        .find(|t| t.type_name == short)
        .map(|t| t.ros2_definition)
        .or_else(|| std_wrapper_definition(&short))
}

/// std_msgs' one-field wrappers (`std_msgs/String` is `string data`, and so on): the types
/// of test and debug topics (`ros2 topic pub /chatter std_msgs/msg/String ...`). Without a
/// schema a reader such as Foxglove cannot decode a channel at all.
fn std_wrapper_definition(short: &str) -> Option<&'static str> {
    Some(match short.strip_prefix("std_msgs/")? {
        "String" => "string data\n",
        "Bool" => "bool data\n",
        "Byte" => "byte data\n",
        "Char" => "char data\n",
        "Float32" => "float32 data\n",
        "Float64" => "float64 data\n",
        "Int8" => "int8 data\n",
        "Int16" => "int16 data\n",
        "Int32" => "int32 data\n",
        "Int64" => "int64 data\n",
        "UInt8" => "uint8 data\n",
        "UInt16" => "uint16 data\n",
        "UInt32" => "uint32 data\n",
        "UInt64" => "uint64 data\n",
        _ => return None,
    })
}

fn nanos_now() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0)
}

fn ticks_to_nanos(ticks: u64) -> u64 {
    let secs = ticks >> 32;
    let frac = ticks & 0xFFFF_FFFF;
    secs * 1_000_000_000 + ((frac * 1_000_000_000) >> 32)
}

fn duration_nanos(d: rustdds::Duration) -> Option<i64> {
    (d != rustdds::Duration::INFINITE).then(|| d.to_nanoseconds())
}

/// The publisher's QoS in rosbag2's form.
fn offered_qos(w: &rustdds::discovery::DiscoveredWriterData) -> OfferedQos {
    let p = &w.publication_topic_data;
    let mut q = OfferedQos {
        // Discovery does not carry the writer's history; rosbag2 writes what it was told.
        history: "unknown",
        depth: 0,
        ..OfferedQos::default()
    };
    q.reliability = match p.reliability {
        Some(Reliability::BestEffort) => "best_effort",
        _ => "reliable",
    };
    q.durability = match p.durability {
        Some(Durability::TransientLocal) => "transient_local",
        Some(Durability::Transient) => "transient",
        Some(Durability::Persistent) => "persistent",
        _ => "volatile",
    };
    if let Some(d) = p.deadline {
        q.deadline = DurationYaml::from_nanos(duration_nanos(d.0));
    }
    if let Some(l) = p.lifespan {
        q.lifespan = DurationYaml::from_nanos(duration_nanos(l.duration));
    }
    if let Some(l) = p.liveliness {
        let (kind, lease) = match l {
            Liveliness::Automatic { lease_duration } => ("automatic", lease_duration),
            Liveliness::ManualByParticipant { lease_duration } => {
                ("manual_by_node", lease_duration)
            }
            Liveliness::ManualByTopic { lease_duration } => ("manual_by_topic", lease_duration),
        };
        q.liveliness = kind;
        q.liveliness_lease_duration = DurationYaml::from_nanos(duration_nanos(lease));
    }
    q
}

/// `RIHS01_...` from a writer's USER_DATA (rmw puts `typehash=RIHS01_...;` there).
fn type_hash(user_data: &[u8]) -> String {
    let s = String::from_utf8_lossy(user_data);
    s.split(';')
        .find_map(|kv| kv.trim().strip_prefix("typehash="))
        .unwrap_or_default()
        .to_string()
}

/// Whether `topic` is wanted (all when `wanted` is empty).
fn wanted(wanted: &[String], topic: &str) -> bool {
    wanted.is_empty() || wanted.iter().any(|w| w == topic)
}

struct Recorded {
    reader: rustdds::no_key::DataReader<RawCdr, RawAdapter>,
    channel: u16,
    type_name: String,
}

/// The reader QoS for a discovered writer: reliable if it offers reliability, transient
/// local if it keeps samples for late joiners, a deep history.
fn reader_qos(p: &rustdds::discovery::PublicationBuiltinTopicData) -> rustdds::QosPolicies {
    QosPolicyBuilder::new()
        .reliability(match p.reliability {
            Some(Reliability::Reliable { .. }) => Reliability::Reliable {
                max_blocking_time: rustdds::Duration::from_millis(100),
            },
            _ => Reliability::BestEffort,
        })
        .durability(match p.durability {
            Some(Durability::TransientLocal) => Durability::TransientLocal,
            _ => Durability::Volatile,
        })
        .history(History::KeepLast { depth: 100 })
        .build()
}

/// The DDS side of a recording: the participant's subscriber and the topics read so far.
struct Recorder<'a> {
    opts: &'a RecordOptions,
    /// The wanted topic names, with a leading slash.
    want: Vec<String>,
    dp: &'a rustdds::DomainParticipant,
    subscriber: rustdds::Subscriber,
    topics: BTreeMap<String, Recorded>,
}

impl Recorder<'_> {
    /// Subscribes to every newly discovered wanted ROS topic and adds it to the bag.
    fn discover(&mut self, bag: &mut BagWriter) -> Result<(), BagError> {
        for w in self.dp.discovered_writers() {
            let p = &w.publication_topic_data;
            let Some(rest) = p.topic_name.strip_prefix("rt/") else {
                continue;
            };
            let name = format!("/{rest}");
            if self.topics.contains_key(&name) || !wanted(&self.want, &name) {
                continue;
            }
            let Some(type_name) = ros2_type_from_dds(&p.type_name) else {
                continue;
            };
            let qos = offered_qos(&w);
            let reader_qos = reader_qos(p);
            let topic = self
                .dp
                .create_topic(
                    p.topic_name.clone(),
                    p.type_name.clone(),
                    &reader_qos,
                    TopicKind::NoKey,
                )
                .map_err(|e| BagError::Dds(format!("topic {name}: {e:?}")))?;
            let reader = self
                .subscriber
                .create_datareader_no_key::<RawCdr, RawAdapter>(&topic, Some(reader_qos))
                .map_err(|e| BagError::Dds(format!("reader {name}: {e:?}")))?;
            let definition = known_definition(&type_name).unwrap_or_default();
            if self.opts.verbose {
                eprintln!(
                    "recording {name} [{type_name}]{}",
                    if definition.is_empty() {
                        " (type unknown here: empty schema)"
                    } else {
                        ""
                    }
                );
            }
            let channel = bag.add_topic(TopicInfo {
                name: name.clone(),
                type_name: type_name.clone(),
                definition: definition.to_string(),
                type_hash: type_hash(&w.user_data),
                qos: vec![qos],
            })?;
            self.topics.insert(
                name,
                Recorded {
                    reader,
                    channel,
                    type_name,
                },
            );
        }
        Ok(())
    }

    /// Writes every sample waiting on any topic; whether there was one.
    fn drain(&mut self, bag: &mut BagWriter) -> Result<bool, BagError> {
        let mut any = false;
        for r in self.topics.values_mut() {
            // A sample that fails to arrive whole is skipped; the rest of the topic goes on.
            while let Ok(Some(s)) = r.reader.take_next_sample() {
                let log_time = nanos_now();
                let publish_time = s
                    .sample_info()
                    .source_timestamp()
                    .map(|t| ticks_to_nanos(t.to_ticks()))
                    .unwrap_or(log_time);
                bag.write(r.channel, log_time, publish_time, &s.value().0)?;
                any = true;
            }
        }
        Ok(any)
    }
}

/// Records until `stop` is set or the duration has passed, then finishes the bag.
pub fn record(opts: &RecordOptions, stop: &AtomicBool) -> Result<RecordSummary, BagError> {
    let want: Vec<String> = opts
        .topics
        .iter()
        .map(|t| format!("/{}", t.trim_start_matches('/')))
        .collect();
    let mut bag = BagWriter::create(&opts.out)?;
    bag.write_metadata()?;
    let context = crate::ros::ros2_context().map_err(|e| BagError::Dds(e.to_string()))?;
    let dp = context.domain_participant();
    let subscriber = dp
        .create_subscriber(&QosPolicyBuilder::new().build())
        .map_err(|e| BagError::Dds(format!("subscriber: {e:?}")))?;
    let mut rec = Recorder {
        opts,
        want,
        dp: &dp,
        subscriber,
        topics: BTreeMap::new(),
    };
    let start = Instant::now();
    let mut last_discovery: Option<Instant> = None;
    while !stop.load(Ordering::SeqCst) && opts.duration.is_none_or(|d| start.elapsed() < d) {
        if last_discovery.is_none_or(|t| t.elapsed() >= Duration::from_millis(100)) {
            last_discovery = Some(Instant::now());
            rec.discover(&mut bag)?;
        }
        let any = rec.drain(&mut bag)?;
        bag.tick()?;
        if !any {
            std::thread::sleep(Duration::from_millis(5));
        }
    }
    let counts = bag.finish()?;
    Ok(RecordSummary {
        topics: counts
            .into_iter()
            .map(|(t, n)| {
                let ty = rec
                    .topics
                    .get(&t)
                    .map(|r| r.type_name.clone())
                    .unwrap_or_default();
                (t, ty, n)
            })
            .collect(),
        out: opts.out.clone(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn raw_decoder_keeps_the_bytes() {
        let RawCdr(v) = RawDecoder
            .decode_bytes(&[1, 2, 3], RepresentationIdentifier::CDR_LE)
            .unwrap();
        assert_eq!(v, vec![0, 1, 0, 0, 1, 2, 3]);
    }

    #[test]
    fn helpers() {
        assert_eq!(type_hash(b"typehash=RIHS01_ab;x=y;"), "RIHS01_ab");
        assert_eq!(type_hash(b""), "");
        assert_eq!(ticks_to_nanos((5u64 << 32) | (1u64 << 31)), 5_500_000_000);
        assert!(wanted(&[], "/x") && !wanted(&["/y".into()], "/x"));
        assert!(known_definition("sensor_msgs/msg/Image").is_some());
        assert!(known_definition("rcl_interfaces/msg/Log").is_none());
        assert_eq!(
            known_definition("std_msgs/msg/String"),
            Some("string data\n")
        );
        assert_eq!(
            known_definition("std_msgs/msg/UInt16"),
            Some("uint16 data\n")
        );
        assert!(known_definition("std_msgs/msg/Header").is_some());
        assert!(known_definition("std_msgs/msg/Strings").is_none());
    }
}
