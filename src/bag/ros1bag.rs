//! ROS 1 bags, format 2.0 (what `rosbag record` writes), read through the `rosbag` crate:
//! uncompressed, bz2 and lz4 chunks (`rosbag record --bz2/--lz4`, `rosbag compress`).
//!
//! The index section gives the connections and where each chunk starts; chunks are then
//! decoded one at a time in file order, so memory grows with the largest chunk, not the bag
//! (the file itself is memory-mapped).

use super::BagError;
use rosbag::{ChunkRecord, IndexRecord, MessageRecord, RosBag};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A connection (one topic as one publisher type) of a ROS 1 bag.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Connection {
    /// Connection id.
    pub id: u32,
    /// Topic name (the topic the messages are stored under).
    pub topic: String,
    /// `pkg/Name`.
    pub type_name: String,
    /// The type's md5sum.
    pub md5sum: String,
    /// The full message definition.
    pub definition: String,
}

impl From<&rosbag::record_types::Connection<'_>> for Connection {
    fn from(c: &rosbag::record_types::Connection<'_>) -> Self {
        Connection {
            id: c.id,
            topic: c.storage_topic.to_string(),
            type_name: c.tp.to_string(),
            md5sum: c.md5sum.iter().map(|b| format!("{b:02x}")).collect(),
            definition: c.message_definition.to_string(),
        }
    }
}

/// One message of a ROS 1 bag, in ROS 1 serialization.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Ros1Message {
    /// The connection it came on.
    pub conn: u32,
    /// Receive time, nanoseconds since the epoch.
    pub time_ns: u64,
    /// ROS 1 serialized bytes.
    pub data: Vec<u8>,
}

/// An open ROS 1 bag: its connections, and an iterator over its messages in file order.
pub struct Ros1Bag {
    path: PathBuf,
    bag: RosBag,
    /// Every connection, by id.
    pub connections: BTreeMap<u32, Connection>,
    /// File offsets of the chunk records, ascending.
    chunks: Vec<u64>,
}

impl Ros1Bag {
    /// Opens `path`, checks its header and reads the connections and chunk positions from
    /// the index section.
    pub fn open(path: &Path) -> Result<Ros1Bag, BagError> {
        let bad = |m: String| BagError::Format(format!("{}: {m}", path.display()));
        let bag = RosBag::new(path).map_err(|e| match e.kind() {
            std::io::ErrorKind::InvalidData => bad(format!("not a ROS 1 bag (format 2.0): {e}")),
            _ => BagError::io(path, e),
        })?;
        let mut connections = BTreeMap::new();
        let mut chunks = Vec::new();
        for r in bag.index_records() {
            // An unclosed bag's header still says index_pos 0 and no chunks: its "index" is
            // the start of the file, which does not parse.
            let r = r.map_err(|e| match bag.get_chunk_count() {
                0 => bad(format!(
                    "no index ({e}): the bag was not closed; run `rosbag reindex` on it"
                )),
                _ => bad(format!("index section: {e}")),
            })?;
            match r {
                IndexRecord::Connection(c) => {
                    connections.insert(c.id, Connection::from(&c));
                }
                IndexRecord::ChunkInfo(i) => chunks.push(i.chunk_pos),
                IndexRecord::IndexData(_) => {}
            }
        }
        chunks.sort_unstable();
        Ok(Ros1Bag {
            path: path.to_path_buf(),
            bag,
            connections,
            chunks,
        })
    }

    /// The messages in file order (chunk by chunk; within a chunk by time).
    pub fn messages(self) -> Result<Ros1Messages, BagError> {
        Ok(Ros1Messages {
            bag: self,
            next_chunk: 0,
            pending: Vec::new().into_iter(),
            done: false,
        })
    }

    /// Decodes the chunk at file offset `pos`: its messages sorted by time (stable, so equal
    /// times keep their order), and the connections it declares.
    fn read_chunk(&mut self, pos: u64) -> Result<Vec<Ros1Message>, BagError> {
        let path = &self.path;
        let bad = |m: String| BagError::Format(format!("{}: chunk at {pos}: {m}", path.display()));
        let mut records = self.bag.chunk_records();
        records.seek(pos).map_err(|e| bad(e.to_string()))?;
        let chunk = match records.next() {
            Some(Ok(ChunkRecord::Chunk(c))) => c,
            Some(Ok(ChunkRecord::IndexData(_))) => return Err(bad("not a chunk record".into())),
            Some(Err(e)) => return Err(bad(e.to_string())),
            None => return Err(bad("past the chunk section".into())),
        };
        let mut msgs = Vec::new();
        for r in chunk.messages() {
            match r.map_err(|e| bad(e.to_string()))? {
                MessageRecord::MessageData(m) => msgs.push(Ros1Message {
                    conn: m.conn_id,
                    time_ns: m.time,
                    data: m.data.to_vec(),
                }),
                MessageRecord::Connection(c) => {
                    self.connections
                        .entry(c.id)
                        .or_insert_with(|| Connection::from(&c));
                }
            }
        }
        msgs.sort_by_key(|m| m.time_ns);
        Ok(msgs)
    }
}

/// Iterator over a ROS 1 bag's messages; see [`Ros1Bag::messages`].
pub struct Ros1Messages {
    bag: Ros1Bag,
    next_chunk: usize,
    pending: std::vec::IntoIter<Ros1Message>,
    done: bool,
}

impl Ros1Messages {
    /// The bag's connections.
    pub fn connections(&self) -> &BTreeMap<u32, Connection> {
        &self.bag.connections
    }
}

impl Iterator for Ros1Messages {
    type Item = Result<Ros1Message, BagError>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            if let Some(m) = self.pending.next() {
                return Some(Ok(m));
            }
            if self.done {
                return None;
            }
            let Some(&pos) = self.bag.chunks.get(self.next_chunk) else {
                self.done = true;
                return None;
            };
            self.next_chunk += 1;
            match self.bag.read_chunk(pos) {
                Ok(msgs) => self.pending = msgs.into_iter(),
                Err(e) => {
                    self.done = true;
                    return Some(Err(e));
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const OP_MSG_DATA: u8 = 0x02;
    const OP_BAG_HEADER: u8 = 0x03;
    const OP_CHUNK: u8 = 0x05;
    const OP_CHUNK_INFO: u8 = 0x06;
    const OP_CONNECTION: u8 = 0x07;

    fn field(name: &str, v: &[u8]) -> Vec<u8> {
        let mut out = ((name.len() + 1 + v.len()) as u32).to_le_bytes().to_vec();
        out.extend_from_slice(name.as_bytes());
        out.push(b'=');
        out.extend_from_slice(v);
        out
    }

    fn record(fields: &[Vec<u8>], data: &[u8]) -> Vec<u8> {
        let h: Vec<u8> = fields.concat();
        let mut out = (h.len() as u32).to_le_bytes().to_vec();
        out.extend(h);
        out.extend((data.len() as u32).to_le_bytes());
        out.extend_from_slice(data);
        out
    }

    fn bag_header(index_pos: u64, conns: u32, chunks: u32) -> Vec<u8> {
        record(
            &[
                field("op", &[OP_BAG_HEADER]),
                field("index_pos", &index_pos.to_le_bytes()),
                field("conn_count", &conns.to_le_bytes()),
                field("chunk_count", &chunks.to_le_bytes()),
            ],
            &[],
        )
    }

    /// A bag as rosbag writes one: header, one uncompressed chunk (connection + 2 messages
    /// out of time order), index with the connection again and the chunk's info. The
    /// Debian-written bags, compressed too, are read in tests/cli/bag_replay.rs.
    fn tiny_bag() -> Vec<u8> {
        let conn_data = [
            field("topic", b"/chatter"),
            field("type", b"std_msgs/String"),
            field("md5sum", b"992ce8a1687cec8c8bd883ec73ca41d1"),
            field("message_definition", b"string data\n"),
        ]
        .concat();
        let conn = record(
            &[
                field("op", &[OP_CONNECTION]),
                field("conn", &0u32.to_le_bytes()),
                field("topic", b"/chatter"),
            ],
            &conn_data,
        );
        let time = |sec: u32, nsec: u32| ((u64::from(nsec) << 32) | u64::from(sec)).to_le_bytes();
        let msg = |sec: u32, nsec: u32, s: &str| {
            let mut d = (s.len() as u32).to_le_bytes().to_vec();
            d.extend_from_slice(s.as_bytes());
            record(
                &[
                    field("op", &[OP_MSG_DATA]),
                    field("conn", &0u32.to_le_bytes()),
                    field("time", &time(sec, nsec)),
                ],
                &d,
            )
        };
        let chunk_data = [conn.clone(), msg(2, 5, "second"), msg(1, 7, "first")].concat();
        let chunk = record(
            &[
                field("op", &[OP_CHUNK]),
                field("compression", b"none"),
                field("size", &(chunk_data.len() as u32).to_le_bytes()),
            ],
            &chunk_data,
        );
        let mut bag = b"#ROSBAG V2.0\n".to_vec();
        let header_len = bag_header(0, 0, 0).len();
        let chunk_pos = (bag.len() + header_len) as u64;
        let index_pos = chunk_pos + chunk.len() as u64;
        bag.extend(bag_header(index_pos, 1, 1));
        bag.extend(&chunk);
        bag.extend(&conn);
        let entries = [0u32.to_le_bytes(), 2u32.to_le_bytes()].concat();
        bag.extend(record(
            &[
                field("op", &[OP_CHUNK_INFO]),
                field("ver", &1u32.to_le_bytes()),
                field("chunk_pos", &chunk_pos.to_le_bytes()),
                field("start_time", &time(1, 7)),
                field("end_time", &time(2, 5)),
                field("count", &1u32.to_le_bytes()),
            ],
            &entries,
        ));
        bag
    }

    #[test]
    fn reads_a_hand_made_bag() {
        let tmp = tempfile::tempdir().unwrap();
        let p = tmp.path().join("a.bag");
        std::fs::write(&p, tiny_bag()).unwrap();
        let bag = Ros1Bag::open(&p).unwrap();
        let c = &bag.connections[&0];
        assert_eq!(
            (c.topic.as_str(), c.type_name.as_str()),
            ("/chatter", "std_msgs/String")
        );
        assert_eq!(c.md5sum, "992ce8a1687cec8c8bd883ec73ca41d1");
        let msgs: Vec<_> = bag.messages().unwrap().collect::<Result<_, _>>().unwrap();
        assert_eq!(msgs.len(), 2);
        assert_eq!(msgs[0].time_ns, 1_000_000_007, "sorted by time");
        assert_eq!(&msgs[0].data[4..], b"first");
        assert_eq!(&msgs[1].data[4..], b"second");
    }

    #[test]
    fn junk_and_unclosed_bags_fail_clearly() {
        let tmp = tempfile::tempdir().unwrap();
        let p = tmp.path().join("b.bag");
        std::fs::write(&p, b"not a bag at all").unwrap();
        let Err(e) = Ros1Bag::open(&p) else {
            panic!("junk opened as a bag")
        };
        assert!(e.to_string().contains("not a ROS 1 bag"), "{e}");
        // What `rosbag record` leaves when killed: the header as first written.
        let mut unclosed = b"#ROSBAG V2.0\n".to_vec();
        unclosed.extend(bag_header(0, 0, 0));
        unclosed.resize(4096, b' ');
        std::fs::write(&p, unclosed).unwrap();
        let Err(e) = Ros1Bag::open(&p) else {
            panic!("an unclosed bag opened")
        };
        assert!(e.to_string().contains("rosbag reindex"), "{e}");
    }
}
