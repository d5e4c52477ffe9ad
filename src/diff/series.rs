//! Reading the JSON channels of a bodyload output into per-field time series.
//!
//! Why `mcap::read::ChunkFlattener` on the file bytes rather than the crate's tolerant scanner
//! (`io::scan`): that scanner is private to `io`, and `diff` compares two *finished* outputs,
//! where a damaged file should be an error naming it rather than a silently shorter series.
//! The flattener yields every record (chunks decompressed, chunk CRCs checked), so one pass
//! gives schemas, channels, messages and the provenance metadata.

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

use serde_json::Value;

use crate::io::schema;
use crate::{Error, Result};

/// One step of a leaf's position in its message: an object key or an array index.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Seg {
    Key(String),
    Index(usize),
}

/// One leaf value of one message.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Leaf {
    Num(f64),
    /// JSON `null`, or the leaf absent from this message.
    Missing,
    /// A bool or string, as JSON text.
    Text(String),
}

/// One leaf path of a channel over time.
#[derive(Debug, Clone)]
pub(crate) struct Field {
    /// Plot path, `topic.key.key[i]`.
    pub path: String,
    pub segs: Vec<Seg>,
    /// One value per message of the channel (`Missing` where the message lacks it).
    pub values: Vec<Leaf>,
}

impl Field {
    /// True when no value is a bool or string.
    pub fn numeric(&self) -> bool {
        !self.values.iter().any(|v| matches!(v, Leaf::Text(_)))
    }
}

/// One channel's messages, sorted by log time, flattened to fields.
#[derive(Debug, Clone)]
pub(crate) struct Series {
    pub schema_name: String,
    /// Log times, ns, strictly increasing.
    pub times: Vec<u64>,
    /// In order of first appearance.
    pub fields: Vec<Field>,
}

/// What one file holds for `diff`.
#[derive(Debug)]
pub(crate) struct FileData {
    pub path: PathBuf,
    /// The earliest log time of any message in the file, ns.
    pub first_ns: Option<u64>,
    /// JSON channels by topic.
    pub channels: BTreeMap<String, Series>,
    /// Channels that are not JSON, as "topic (encoding)".
    pub not_json: Vec<String>,
    /// The `bodyload.provenance` record, if any.
    pub provenance: Option<BTreeMap<String, String>>,
}

impl FileData {
    /// Whether a channel is one of bodyload's input schemas (markers, plates, poses).
    pub fn is_input(series: &Series) -> bool {
        [
            schema::MARKER_FRAME,
            schema::FORCE_PLATE_SAMPLE,
            schema::FRAME_TRANSFORMS,
        ]
        .contains(&series.schema_name.as_str())
    }
}

/// Per topic: schema name and (log time, JSON bytes) of each message.
type RawChannels = BTreeMap<String, (String, Vec<(u64, Vec<u8>)>)>;

fn mcap_error(path: &Path, e: mcap::McapError) -> Error {
    Error::Mcap {
        path: path.to_path_buf(),
        what: format!("{e}; diff needs two complete MCAP files"),
    }
}

/// Read every JSON channel of `path` into time series.
pub(crate) fn read_file(path: &Path) -> Result<FileData> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let reader = mcap::read::ChunkFlattener::new_with_options(
        &bytes,
        mcap::read::Options::ValidateChunkCrcs.into(),
    )
    .map_err(|e| mcap_error(path, e))?;
    // schema id → name; channel id → (topic, schema name, message encoding).
    let mut schemas: HashMap<u16, String> = HashMap::new();
    let mut channels: HashMap<u16, (String, String, String)> = HashMap::new();
    let mut raw: RawChannels = BTreeMap::new();
    let mut not_json = Vec::new();
    let mut provenance = None;
    let mut first_ns: Option<u64> = None;
    for rec in reader {
        match rec.map_err(|e| mcap_error(path, e))? {
            mcap::records::Record::Schema { header, .. } => {
                schemas.insert(header.id, header.name);
            }
            mcap::records::Record::Channel(c) => {
                let s = schemas.get(&c.schema_id).cloned().unwrap_or_default();
                channels.insert(c.id, (c.topic, s, c.message_encoding));
            }
            mcap::records::Record::Message { header, data } => {
                let Some((topic, schema_name, enc)) = channels.get(&header.channel_id) else {
                    return Err(Error::Mcap {
                        path: path.to_path_buf(),
                        what: format!(
                            "a message on channel id {} that no Channel record defines",
                            header.channel_id
                        ),
                    });
                };
                first_ns = Some(first_ns.map_or(header.log_time, |f| f.min(header.log_time)));
                if enc != schema::MESSAGE_ENCODING {
                    let s = format!("{topic} ({enc})");
                    if !not_json.contains(&s) {
                        not_json.push(s);
                    }
                    continue;
                }
                raw.entry(topic.clone())
                    .or_insert_with(|| (schema_name.clone(), Vec::new()))
                    .1
                    .push((header.log_time, data.into_owned()));
            }
            mcap::records::Record::Metadata(m) if m.name == schema::PROVENANCE => {
                provenance.get_or_insert(m.metadata);
            }
            _ => {}
        }
    }
    // Channels declared but with no message still count as present (with no samples).
    for (topic, schema_name, enc) in channels.values() {
        if enc == schema::MESSAGE_ENCODING {
            raw.entry(topic.clone())
                .or_insert_with(|| (schema_name.clone(), Vec::new()));
        }
    }
    let t0 = first_ns.unwrap_or(0);
    let mut out = BTreeMap::new();
    for (topic, (schema_name, mut msgs)) in raw {
        msgs.sort_by_key(|(t, _)| *t);
        out.insert(
            topic.clone(),
            flatten_channel(path, &topic, schema_name, &msgs, t0)?,
        );
    }
    not_json.sort();
    Ok(FileData {
        path: path.to_path_buf(),
        first_ns,
        channels: out,
        not_json,
        provenance,
    })
}

/// Parse and flatten one channel's (time-sorted) messages.
fn flatten_channel(
    path: &Path,
    topic: &str,
    schema_name: String,
    msgs: &[(u64, Vec<u8>)],
    t0: u64,
) -> Result<Series> {
    let mut times = Vec::with_capacity(msgs.len());
    let mut fields: Vec<Field> = Vec::new();
    let mut index: HashMap<String, usize> = HashMap::new();
    let mut leaves = Vec::new();
    for (k, (t, data)) in msgs.iter().enumerate() {
        let time_s = t.saturating_sub(t0) as f64 * 1e-9;
        if times.last() == Some(t) {
            return Err(Error::BadTimestamps {
                path: path.to_path_buf(),
                topic: topic.to_string(),
                time_s,
                what: "two messages at the same log time".into(),
            });
        }
        times.push(*t);
        let v: Value = serde_json::from_slice(data).map_err(|e| Error::BadMessage {
            path: path.to_path_buf(),
            topic: topic.to_string(),
            time_s,
            what: format!("not valid JSON: {e}"),
        })?;
        leaves.clear();
        let mut segs = Vec::new();
        let mut name = topic.to_string();
        flatten(&v, &mut name, &mut segs, &mut leaves);
        for (p, s, leaf) in leaves.drain(..) {
            let i = *index.entry(p.clone()).or_insert_with(|| {
                fields.push(Field {
                    path: p,
                    segs: s,
                    values: Vec::with_capacity(msgs.len()),
                });
                fields.len() - 1
            });
            let f = &mut fields[i];
            f.values.resize(k, Leaf::Missing);
            f.values.push(leaf);
        }
        for f in &mut fields {
            f.values.resize(k + 1, Leaf::Missing);
        }
    }
    Ok(Series {
        schema_name,
        times,
        fields,
    })
}

/// Append every leaf of `v` under plot path `name` to `out`.
fn flatten(
    v: &Value,
    name: &mut String,
    segs: &mut Vec<Seg>,
    out: &mut Vec<(String, Vec<Seg>, Leaf)>,
) {
    match v {
        Value::Object(m) => {
            for (k, x) in m {
                let len = name.len();
                name.push('.');
                name.push_str(k);
                segs.push(Seg::Key(k.clone()));
                flatten(x, name, segs, out);
                segs.pop();
                name.truncate(len);
            }
        }
        Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                let len = name.len();
                name.push_str(&format!("[{i}]"));
                segs.push(Seg::Index(i));
                flatten(x, name, segs, out);
                segs.pop();
                name.truncate(len);
            }
        }
        Value::Null => out.push((name.clone(), segs.clone(), Leaf::Missing)),
        Value::Number(n) => out.push((
            name.clone(),
            segs.clone(),
            n.as_f64().map_or(Leaf::Missing, Leaf::Num),
        )),
        Value::Bool(_) | Value::String(_) => {
            out.push((name.clone(), segs.clone(), Leaf::Text(v.to_string())))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Flattening names leaves by their Foxglove plot path (keys joined by '.', array indices
    /// as `[i]`), keeps numbers exactly, maps null to Missing and bools/strings to Text.
    #[test]
    fn flatten_paths() {
        let v: Value = serde_json::from_str(
            r#"{"knee_r":{"flexion":1.5,"lab":{"x":-2}},"FP1":{"cop":[0.25,null]},"s":{"ok":true}}"#,
        )
        .unwrap();
        let mut out = Vec::new();
        flatten(&v, &mut "/t".to_string(), &mut Vec::new(), &mut out);
        let got: Vec<(String, Leaf)> = out.into_iter().map(|(p, _, l)| (p, l)).collect();
        assert_eq!(
            got,
            vec![
                ("/t.knee_r.flexion".into(), Leaf::Num(1.5)),
                ("/t.knee_r.lab.x".into(), Leaf::Num(-2.0)),
                ("/t.FP1.cop[0]".into(), Leaf::Num(0.25)),
                ("/t.FP1.cop[1]".into(), Leaf::Missing),
                ("/t.s.ok".into(), Leaf::Text("true".into())),
            ]
        );
    }
}
