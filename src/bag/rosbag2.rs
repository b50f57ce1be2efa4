//! A rosbag2 bag directory with MCAP storage, as `ros2 bag record -s mcap` writes it:
//! `DIR/DIR_0.mcap` (profile `ros2`, schemas `ros2msg`, channels `cdr` with the
//! `offered_qos_profiles` and `topic_type_hash` metadata) and `DIR/metadata.yaml`
//! (`rosbag2_bagfile_information` version 9).
//!
//! Chunks are small and flushed to the file at short intervals, so a recorder killed
//! without warning leaves an MCAP readable up to its last complete chunk; metadata.yaml is
//! rewritten atomically at intervals and at the end.

use super::BagError;
use crate::fsutil::write_atomic;
use serde::Serialize;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Uncompressed chunk size to aim for: small, so little is lost when the process dies.
pub const CHUNK_SIZE: u64 = 256 * 1024;
/// The open chunk is closed and flushed to the OS at least this often.
pub const FLUSH_EVERY: Duration = Duration::from_millis(250);
/// metadata.yaml is rewritten at least this often while recording.
pub const METADATA_EVERY: Duration = Duration::from_secs(5);

/// rmw's "infinite" duration as rosbag2 (Jazzy) writes it: INT64_MAX nanoseconds.
const INFINITE: DurationYaml = DurationYaml {
    sec: 9_223_372_036,
    nsec: 854_775_807,
};

/// A duration as rosbag2 writes one in a QoS profile.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct DurationYaml {
    /// Seconds.
    pub sec: i64,
    /// Nanoseconds.
    pub nsec: i64,
}

impl DurationYaml {
    /// From nanoseconds; None (unset) or out of range is infinite.
    pub fn from_nanos(ns: Option<i64>) -> Self {
        match ns {
            Some(n) if (0..i64::MAX).contains(&n) => DurationYaml {
                sec: n / 1_000_000_000,
                nsec: n % 1_000_000_000,
            },
            _ => INFINITE,
        }
    }
}

/// One offered QoS profile in rosbag2's version-9 form (enum names in lower case).
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct OfferedQos {
    /// `keep_last`, `keep_all` or `unknown`.
    pub history: &'static str,
    /// Keep-last depth (0 for keep-all).
    pub depth: u32,
    /// `reliable` or `best_effort`.
    pub reliability: &'static str,
    /// `volatile`, `transient_local`, ...
    pub durability: &'static str,
    /// Deadline period.
    pub deadline: DurationYaml,
    /// Lifespan.
    pub lifespan: DurationYaml,
    /// `automatic`, `manual_by_topic`, ...
    pub liveliness: &'static str,
    /// Liveliness lease.
    pub liveliness_lease_duration: DurationYaml,
    /// Always false for ROS topics.
    pub avoid_ros_namespace_conventions: bool,
}

impl Default for OfferedQos {
    /// The ROS 2 default profile: reliable, volatile, keep last 10.
    fn default() -> Self {
        OfferedQos {
            history: "keep_last",
            depth: 10,
            reliability: "reliable",
            durability: "volatile",
            deadline: INFINITE,
            lifespan: INFINITE,
            liveliness: "automatic",
            liveliness_lease_duration: INFINITE,
            avoid_ros_namespace_conventions: false,
        }
    }
}

/// What the bag records about one topic.
#[derive(Debug, Clone, PartialEq)]
pub struct TopicInfo {
    /// Topic name, `/ns/name`.
    pub name: String,
    /// ROS 2 type, `pkg/msg/Name`.
    pub type_name: String,
    /// The `ros2msg` schema: the definition followed by its dependencies (empty when the type
    /// is unknown to this program).
    pub definition: String,
    /// `RIHS01_...` when the publisher announced it, else empty.
    pub type_hash: String,
    /// The QoS of the publishers seen on the topic.
    pub qos: Vec<OfferedQos>,
}

impl TopicInfo {
    /// A topic of our own type `M` (its ROS 2 definition as the schema), offered with `qos`.
    pub fn of<M: crate::ros::Message>(name: &str, qos: OfferedQos) -> TopicInfo {
        TopicInfo {
            name: name.into(),
            type_name: super::long_type(M::TYPE_NAME),
            definition: M::ROS2_DEFINITION.into(),
            type_hash: String::new(),
            qos: vec![qos],
        }
    }
}

/// The offered QoS profiles as one YAML string (the MCAP channel metadata form).
pub fn qos_yaml(qos: &[OfferedQos]) -> String {
    if qos.is_empty() {
        return String::new();
    }
    serde_yaml_ng::to_string(qos)
        .unwrap_or_default()
        .trim_end()
        .to_string()
}

struct Channel {
    id: u16,
    info: TopicInfo,
    count: u64,
    sequence: u32,
}

/// Writes one bag directory; call [`BagWriter::finish`] at the end (a bag not finished is
/// still readable up to its last flushed chunk, without a summary).
pub struct BagWriter {
    dir: PathBuf,
    file_name: String,
    writer: mcap::Writer<BufWriter<File>>,
    channels: Vec<Channel>,
    bounds: Option<(u64, u64)>,
    last_flush: Instant,
    last_metadata: Instant,
    finished: bool,
}

impl BagWriter {
    /// Creates `dir` (which must not exist, or be empty) and `dir/<dir name>_0.mcap`.
    pub fn create(dir: &Path) -> Result<BagWriter, BagError> {
        if dir.exists() {
            let mut entries = std::fs::read_dir(dir).map_err(|e| BagError::io(dir, e))?;
            if entries.next().is_some() {
                return Err(BagError::Format(format!(
                    "{} exists and is not empty: a bag needs a new directory",
                    dir.display()
                )));
            }
        }
        std::fs::create_dir_all(dir).map_err(|e| BagError::io(dir, e))?;
        let base = dir
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| "bag".to_string());
        let file_name = format!("{base}_0.mcap");
        let path = dir.join(&file_name);
        let file = File::create(&path).map_err(|e| BagError::io(&path, e))?;
        let writer = mcap::WriteOptions::new()
            .profile("ros2")
            .library(concat!("radae_nav-", env!("CARGO_PKG_VERSION")))
            .compression(None)
            .chunk_size(Some(CHUNK_SIZE))
            .create(BufWriter::new(file))?;
        let now = Instant::now();
        Ok(BagWriter {
            dir: dir.to_path_buf(),
            file_name,
            writer,
            channels: Vec::new(),
            bounds: None,
            last_flush: now,
            last_metadata: now,
            finished: false,
        })
    }

    /// The MCAP file's path.
    pub fn mcap_path(&self) -> PathBuf {
        self.dir.join(&self.file_name)
    }

    /// Adds a topic; returns its channel id for [`BagWriter::write`].
    pub fn add_topic(&mut self, info: TopicInfo) -> Result<u16, BagError> {
        let schema =
            self.writer
                .add_schema(&info.type_name, "ros2msg", info.definition.as_bytes())?;
        let meta = BTreeMap::from([
            ("offered_qos_profiles".to_string(), qos_yaml(&info.qos)),
            ("topic_type_hash".to_string(), info.type_hash.clone()),
        ]);
        let id = self.writer.add_channel(schema, &info.name, "cdr", &meta)?;
        self.channels.push(Channel {
            id,
            info,
            count: 0,
            sequence: 0,
        });
        Ok(id)
    }

    /// Writes one serialized message (4-byte CDR encapsulation header included) received at
    /// `log_time` and sent at `publish_time` (nanoseconds since the epoch). Closes and
    /// flushes the chunk, and rewrites metadata.yaml, when their intervals have passed.
    pub fn write(
        &mut self,
        channel: u16,
        log_time: u64,
        publish_time: u64,
        data: &[u8],
    ) -> Result<(), BagError> {
        let ch = self
            .channels
            .iter_mut()
            .find(|c| c.id == channel)
            .ok_or_else(|| BagError::Format(format!("no channel {channel} in the bag")))?;
        ch.sequence = ch.sequence.wrapping_add(1);
        ch.count += 1;
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: ch.sequence,
            log_time,
            publish_time,
        };
        self.writer.write_to_known_channel(&header, data)?;
        self.bounds = Some(match self.bounds {
            None => (log_time, log_time),
            Some((a, b)) => (a.min(log_time), b.max(log_time)),
        });
        self.tick()
    }

    /// The periodic work: chunk flush and metadata.yaml. Call it also when idle.
    pub fn tick(&mut self) -> Result<(), BagError> {
        if self.last_flush.elapsed() >= FLUSH_EVERY {
            self.flush()?;
        }
        if self.last_metadata.elapsed() >= METADATA_EVERY {
            self.write_metadata()?;
        }
        Ok(())
    }

    /// Ends the open chunk and hands everything to the OS, so it survives a SIGKILL.
    pub fn flush(&mut self) -> Result<(), BagError> {
        self.writer.flush()?;
        self.last_flush = Instant::now();
        Ok(())
    }

    /// Messages written per topic so far.
    pub fn counts(&self) -> Vec<(String, u64)> {
        self.channels
            .iter()
            .map(|c| (c.info.name.clone(), c.count))
            .collect()
    }

    fn info(&self) -> BagInfo {
        let (start, end) = self.bounds.unwrap_or((0, 0));
        let total = self.channels.iter().map(|c| c.count).sum();
        BagInfo {
            version: 9,
            storage_identifier: "mcap",
            duration: Nanos {
                nanoseconds: end - start,
            },
            starting_time: NanosSinceEpoch {
                nanoseconds_since_epoch: start,
            },
            message_count: total,
            topics_with_message_count: self
                .channels
                .iter()
                .map(|c| TopicWithCount {
                    topic_metadata: TopicMetadata {
                        name: c.info.name.clone(),
                        r#type: c.info.type_name.clone(),
                        serialization_format: "cdr",
                        offered_qos_profiles: c.info.qos.clone(),
                        type_description_hash: c.info.type_hash.clone(),
                    },
                    message_count: c.count,
                })
                .collect(),
            compression_format: "",
            compression_mode: "",
            relative_file_paths: vec![self.file_name.clone()],
            files: vec![FileInfo {
                path: self.file_name.clone(),
                starting_time: NanosSinceEpoch {
                    nanoseconds_since_epoch: start,
                },
                duration: Nanos {
                    nanoseconds: end - start,
                },
                message_count: total,
            }],
            custom_data: BTreeMap::new(),
            ros_distro: std::env::var("ROS_DISTRO").unwrap_or_else(|_| "jazzy".to_string()),
        }
    }

    /// Rewrites metadata.yaml (atomically) with the counts so far.
    pub fn write_metadata(&mut self) -> Result<(), BagError> {
        let text = metadata_yaml(&self.info())?;
        let path = self.dir.join("metadata.yaml");
        write_atomic(&path, text.as_bytes()).map_err(|e| BagError::io(&path, e))?;
        self.last_metadata = Instant::now();
        Ok(())
    }

    /// Writes the summary (and rosbag2's metadata record) and the final metadata.yaml.
    pub fn finish(mut self) -> Result<Vec<(String, u64)>, BagError> {
        self.finish_inner()?;
        Ok(self.counts())
    }

    fn finish_inner(&mut self) -> Result<(), BagError> {
        if self.finished {
            return Ok(());
        }
        self.finished = true;
        let info = self.info();
        let inner = serde_yaml_ng::to_string(&info).map_err(|e| BagError::Format(e.to_string()))?;
        self.writer.write_metadata(&mcap::records::Metadata {
            name: "rosbag2".to_string(),
            metadata: BTreeMap::from([("serialized_metadata".to_string(), inner)]),
        })?;
        self.writer.finish()?;
        self.write_metadata()
    }
}

impl Drop for BagWriter {
    /// A bag dropped without [`BagWriter::finish`] (an error path) is still finished, so the
    /// file keeps its summary.
    fn drop(&mut self) {
        let _ = self.finish_inner();
    }
}

fn metadata_yaml(info: &BagInfo) -> Result<String, BagError> {
    #[derive(Serialize)]
    struct Top<'a> {
        rosbag2_bagfile_information: &'a BagInfo,
    }
    serde_yaml_ng::to_string(&Top {
        rosbag2_bagfile_information: info,
    })
    .map_err(|e| BagError::Format(e.to_string()))
}

#[derive(Serialize)]
struct Nanos {
    nanoseconds: u64,
}

#[derive(Serialize)]
struct NanosSinceEpoch {
    nanoseconds_since_epoch: u64,
}

#[derive(Serialize)]
struct TopicMetadata {
    name: String,
    r#type: String,
    serialization_format: &'static str,
    offered_qos_profiles: Vec<OfferedQos>,
    type_description_hash: String,
}

#[derive(Serialize)]
struct TopicWithCount {
    topic_metadata: TopicMetadata,
    message_count: u64,
}

#[derive(Serialize)]
struct FileInfo {
    path: String,
    starting_time: NanosSinceEpoch,
    duration: Nanos,
    message_count: u64,
}

#[derive(Serialize)]
struct BagInfo {
    version: u32,
    storage_identifier: &'static str,
    duration: Nanos,
    starting_time: NanosSinceEpoch,
    message_count: u64,
    topics_with_message_count: Vec<TopicWithCount>,
    compression_format: &'static str,
    compression_mode: &'static str,
    relative_file_paths: Vec<String>,
    files: Vec<FileInfo>,
    custom_data: BTreeMap<String, String>,
    ros_distro: String,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ros::msg::{radae_nav::NavAction, to_cdr};
    use crate::ros::Message;

    #[test]
    fn writes_a_bag_directory() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("run1");
        let mut w = BagWriter::create(&dir).unwrap();
        let ch = w
            .add_topic(TopicInfo {
                name: "/action".into(),
                type_name: "radae_nav/msg/NavAction".into(),
                definition: NavAction::ROS2_DEFINITION.into(),
                type_hash: String::new(),
                qos: vec![OfferedQos::default()],
            })
            .unwrap();
        for i in 0..3u32 {
            let m = NavAction {
                episode: i,
                ..Default::default()
            };
            w.write(ch, 1_000 + u64::from(i), 900, &to_cdr(&m).unwrap())
                .unwrap();
        }
        assert_eq!(w.counts(), vec![("/action".to_string(), 3)]);
        w.finish().unwrap();
        let meta = std::fs::read_to_string(dir.join("metadata.yaml")).unwrap();
        assert!(meta.starts_with("rosbag2_bagfile_information:\n"), "{meta}");
        assert!(meta.contains("version: 9") && meta.contains("message_count: 3"));
        assert!(meta.contains("run1_0.mcap") && meta.contains("nanoseconds: 2"));
        assert!(
            BagWriter::create(&dir).is_err(),
            "an existing bag is not overwritten"
        );
        let bytes = std::fs::read(dir.join("run1_0.mcap")).unwrap();
        let msgs: Vec<_> = mcap::MessageStream::new(&bytes)
            .unwrap()
            .collect::<Result<_, _>>()
            .unwrap();
        assert_eq!(msgs.len(), 3);
        let m: NavAction = crate::ros::msg::from_cdr(&msgs[2].data).unwrap();
        assert_eq!(m.episode, 2);
        assert_eq!(msgs[0].channel.message_encoding, "cdr");
        let schema = msgs[0].channel.schema.as_ref().unwrap();
        assert_eq!(schema.encoding, "ros2msg");
        assert!(msgs[0].channel.metadata["offered_qos_profiles"].contains("keep_last"));
    }
}
