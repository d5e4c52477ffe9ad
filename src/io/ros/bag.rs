//! ROS 1 bag files (format 2.0) through the `rosbag` crate.
//!
//! What the crate does (verified on 0.6.3): it memory-maps the file, parses the bag header
//! and iterates the raw records of the chunk section (chunks, decompressed from bz2/lz4, and
//! their message-data and connection records) and of the index section. It does not decode
//! messages and does not order them by time. It slices `data[start..index_pos]` with the
//! header's `index_pos` unchecked, so a bag whose recorder never closed it (`index_pos` = 0,
//! the `.bag.active` case) or a truncated one panics; some index records also `panic!` on
//! leftover bytes. So: the header is checked here before the crate sees the file, and the
//! iteration runs under `catch_unwind` as a last resort, turning a panic into an error.

use std::collections::BTreeMap;
use std::io::Read;
use std::path::Path;

use rosbag::{ChunkRecord, MessageRecord, RosBag};

use super::decode::Encoding;
use super::{RosChannel, RosInput, RosMessage};
use crate::{Error, Result};

/// The first line of every ROS 1 bag, format 2.0.
pub const BAG_MAGIC: &[u8] = b"#ROSBAG V2.0\n";

/// Whether the file starts with the ROS 1 bag magic (false when it cannot be read: the
/// MCAP reader then reports the I/O error).
pub fn is_bag(path: &Path) -> bool {
    let mut head = [0u8; 13];
    std::fs::File::open(path)
        .and_then(|mut f| f.read_exact(&mut head))
        .is_ok()
        && head == BAG_MAGIC
}

fn bad(path: &Path, what: String) -> Error {
    Error::Import {
        path: path.to_path_buf(),
        what,
    }
}

/// The bag header's `index_pos` and the end of the header record, checked against the file.
fn check_header(path: &Path, data: &[u8]) -> Result<()> {
    let n = BAG_MAGIC.len();
    let le32 = |at: usize| -> Option<usize> {
        data.get(at..at + 4)
            .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize)
    };
    let trunc = || {
        bad(
            path,
            "the bag header record is cut short; the file is truncated".into(),
        )
    };
    let hlen = le32(n).ok_or_else(trunc)?;
    let fields = data.get(n + 4..n + 4 + hlen).ok_or_else(trunc)?;
    let dlen = le32(n + 4 + hlen).ok_or_else(trunc)?;
    let start = n + 8 + hlen + dlen;
    let mut index_pos = None;
    let mut rest = fields;
    while rest.len() >= 4 {
        let flen = u32::from_le_bytes([rest[0], rest[1], rest[2], rest[3]]) as usize;
        let Some(f) = rest.get(4..4 + flen) else {
            return Err(bad(path, "the bag header record is garbled".into()));
        };
        if let Some(v) = f.strip_prefix(b"index_pos=") {
            if v.len() == 8 {
                let mut b = [0u8; 8];
                b.copy_from_slice(v);
                index_pos = Some(u64::from_le_bytes(b));
            }
        }
        rest = &rest[4 + flen..];
    }
    let Some(index_pos) = index_pos else {
        return Err(bad(path, "the bag header has no index_pos field".into()));
    };
    if index_pos == 0 {
        return Err(bad(
            path,
            "the bag was never closed (its header has index_pos = 0: the recorder stopped \
             before writing the index); run `rosbag reindex` on it first"
                .into(),
        ));
    }
    if index_pos < start as u64 || index_pos > data.len() as u64 {
        return Err(bad(
            path,
            format!(
                "the bag header points its index at byte {index_pos} but the file has {} bytes; \
                 the file is truncated — run `rosbag reindex` (or `rosbag fix`) on the original",
                data.len()
            ),
        ));
    }
    Ok(())
}

/// Read every connection and message of a bag (message order as in the file; the caller
/// sorts by time).
pub fn read(path: &Path) -> Result<RosInput> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    check_header(path, &bytes)?;
    drop(bytes);
    let bag = RosBag::new(path).map_err(|e| bad(path, format!("not a readable ROS bag: {e}")))?;
    let walk = || -> std::result::Result<RosInput, String> {
        let mut channels: Vec<RosChannel> = Vec::new();
        let mut by_conn: BTreeMap<u32, usize> = BTreeMap::new();
        let mut messages = Vec::new();
        for rec in bag.chunk_records() {
            let rec = rec.map_err(|e| format!("damaged chunk-section record ({e}); the bag is corrupt — re-record or repair it with `rosbag fix`"))?;
            let ChunkRecord::Chunk(chunk) = rec else {
                continue;
            };
            for m in chunk.messages() {
                match m.map_err(|e| format!("damaged record inside a chunk ({e}); the bag is corrupt — re-record or repair it with `rosbag fix`"))? {
                    MessageRecord::Connection(c) => {
                        if by_conn.contains_key(&c.id) {
                            continue;
                        }
                        by_conn.insert(c.id, channels.len());
                        channels.push(RosChannel::new(
                            c.topic,
                            c.tp,
                            c.message_definition,
                            Encoding::Ros1,
                        ));
                    }
                    MessageRecord::MessageData(d) => messages.push((d.conn_id, d.time, d.data.to_vec())),
                }
            }
        }
        let mut out = Vec::with_capacity(messages.len());
        for (conn, time, data) in messages {
            let ch = *by_conn.get(&conn).ok_or_else(|| {
                format!("a message refers to connection {conn}, which the bag never defines")
            })?;
            out.push(RosMessage {
                channel: ch,
                log_time: time,
                data,
            });
        }
        Ok(RosInput {
            channels,
            messages: out,
            metadata: Vec::new(),
            warnings: Vec::new(),
        })
    };
    // Last resort: the crate indexes slices with values from the file.
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(walk)) {
        Ok(Ok(input)) => Ok(input),
        Ok(Err(what)) => Err(bad(path, what)),
        Err(_) => Err(bad(
            path,
            "the rosbag reader failed on a damaged record (the bag is truncated or corrupt); \
             run `rosbag reindex` on it"
                .into(),
        )),
    }
}
