//! `bodyload inspect`: what an MCAP file holds, channel by channel.

use std::collections::BTreeMap;
use std::fmt;
use std::path::Path;

use serde::Serialize;

use super::scan::{self, CrcPolicy};
use crate::{Result, Warning};

/// One channel of an inspected file. Times are log times; `*_s` fields are seconds since the
/// file's first message.
#[derive(Debug, Clone, Serialize)]
pub struct ChannelSummary {
    /// MCAP channel id.
    pub id: u16,
    pub topic: String,
    /// Schema name ("" for a schemaless channel).
    pub schema_name: String,
    /// Schema encoding (`jsonschema`, `protobuf`, …).
    pub schema_encoding: String,
    /// Message encoding (`json`, `protobuf`, `cdr`, …).
    pub message_encoding: String,
    pub message_count: u64,
    /// First and last log time, ns.
    pub first_log_time_ns: Option<u64>,
    pub last_log_time_ns: Option<u64>,
    /// First message, s since the file's first message.
    pub start_s: Option<f64>,
    /// Last minus first log time, s.
    pub duration_s: Option<f64>,
    /// (messages − 1) / duration, Hz.
    pub mean_rate_hz: Option<f64>,
    /// The largest interval between consecutive messages (after sorting by log time), s.
    pub largest_gap_s: Option<f64>,
    /// Where that gap starts, s since the file's first message.
    pub largest_gap_at_s: Option<f64>,
    /// Messages that came earlier in log time than the message before them in the file.
    pub out_of_order: u64,
}

/// A metadata record.
#[derive(Debug, Clone, Serialize)]
pub struct MetadataRecord {
    pub name: String,
    pub map: BTreeMap<String, String>,
}

/// What made a bodyload output (its `bodyload.provenance` record).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct ProvenanceView {
    pub bodyload_version: Option<String>,
    pub model_variant: Option<String>,
    /// SHA-256 of the model data as built for the subject, hex.
    pub model_hash: Option<String>,
    pub input_file: Option<String>,
    /// Every option's effective value, name → value as text.
    pub options: BTreeMap<String, String>,
}

impl ProvenanceView {
    fn from_map(map: &BTreeMap<String, String>) -> Self {
        ProvenanceView {
            bodyload_version: map.get("bodyload_version").cloned(),
            model_variant: map.get("model_variant").cloned(),
            model_hash: map.get("model_hash").cloned(),
            input_file: map.get("input_file").cloned(),
            // A malformed options text shows as one entry rather than failing the inspection.
            options: map
                .get("options")
                .map(|o| {
                    serde_json::from_str(o)
                        .unwrap_or_else(|_| BTreeMap::from([("(unparsed)".into(), o.clone())]))
                })
                .unwrap_or_default(),
        }
    }
}

/// Min, max and mean of one numeric field of a channel, over the messages that carry it (in
/// the field's SI unit; nulls and missing values left out).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FieldStats {
    /// Plot path below the topic, e.g. `knee_r.flexion`.
    pub field: String,
    pub count: u64,
    pub min: f64,
    pub max: f64,
    pub mean: f64,
}

/// The numeric fields of one derived JSON channel.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DerivedSummary {
    pub topic: String,
    /// Messages that did not parse as JSON (not counted in the fields).
    pub unparsed: u64,
    /// In order of first appearance.
    pub fields: Vec<FieldStats>,
}

/// Fold every numeric leaf of `v` into `stats`, keyed by its dotted path.
fn accumulate(
    prefix: &mut String,
    v: &serde_json::Value,
    index: &mut std::collections::HashMap<String, usize>,
    stats: &mut Vec<(FieldStats, f64)>,
) {
    use serde_json::Value;
    match v {
        Value::Object(map) => {
            for (k, v) in map {
                let len = prefix.len();
                if !prefix.is_empty() {
                    prefix.push('.');
                }
                prefix.push_str(k);
                accumulate(prefix, v, index, stats);
                prefix.truncate(len);
            }
        }
        Value::Array(items) => {
            for (i, v) in items.iter().enumerate() {
                let len = prefix.len();
                prefix.push_str(&format!("[{i}]"));
                accumulate(prefix, v, index, stats);
                prefix.truncate(len);
            }
        }
        Value::Number(n) => {
            let Some(x) = n.as_f64().filter(|x| x.is_finite()) else {
                return;
            };
            let k = *index.entry(prefix.clone()).or_insert_with(|| {
                stats.push((
                    FieldStats {
                        field: prefix.clone(),
                        count: 0,
                        min: f64::INFINITY,
                        max: f64::NEG_INFINITY,
                        mean: 0.0,
                    },
                    0.0,
                ));
                stats.len() - 1
            });
            let (s, sum) = &mut stats[k];
            s.count += 1;
            s.min = s.min.min(x);
            s.max = s.max.max(x);
            *sum += x;
        }
        _ => {}
    }
}

/// Per-field statistics of the derived JSON channels (every JSON channel but bodyload's input
/// schemas: markers, plate samples, poses).
fn derived_summaries(sc: &scan::Scan) -> Vec<DerivedSummary> {
    use super::schema;
    let inputs = [
        schema::MARKER_FRAME,
        schema::FORCE_PLATE_SAMPLE,
        schema::FRAME_TRANSFORMS,
    ];
    let mut out = Vec::new();
    for (id, ch) in &sc.channels {
        let schema_name = sc.schema_of(ch).map(|s| s.name.as_str()).unwrap_or("");
        if ch.message_encoding != "json" || inputs.contains(&schema_name) {
            continue;
        }
        let mut index = std::collections::HashMap::new();
        let mut stats = Vec::new();
        let mut unparsed = 0;
        let mut prefix = String::new();
        for m in sc.messages.iter().filter(|m| m.channel_id == *id) {
            match serde_json::from_slice::<serde_json::Value>(&m.data) {
                Ok(v) => accumulate(&mut prefix, &v, &mut index, &mut stats),
                Err(_) => unparsed += 1,
            }
        }
        out.push(DerivedSummary {
            topic: ch.topic.clone(),
            unparsed,
            fields: stats
                .into_iter()
                .map(|(mut s, sum)| {
                    s.mean = sum / s.count as f64;
                    s
                })
                .collect(),
        });
    }
    out.sort_by(|a, b| a.topic.cmp(&b.topic));
    out
}

/// What an MCAP file holds: the report of `bodyload inspect` (Display: a table; Serialize: the
/// `--json` form).
#[derive(Debug, Clone, Serialize)]
pub struct Inspection {
    pub file: String,
    pub size_bytes: u64,
    /// Header profile and library strings.
    pub profile: Option<String>,
    pub library: Option<String>,
    pub message_count: u64,
    /// First and last log time of any message, ns.
    pub start_ns: Option<u64>,
    pub end_ns: Option<u64>,
    pub duration_s: Option<f64>,
    /// Whether messages are in chunks, how many chunks, and their compressions ("none",
    /// "zstd", "lz4").
    pub chunked: bool,
    pub chunk_count: usize,
    pub compressions: Vec<String>,
    /// A summary section (footer points to one), chunk indexes, message indexes, statistics.
    pub has_summary: bool,
    pub has_chunk_index: bool,
    pub has_message_index: bool,
    pub has_statistics: bool,
    pub attachment_count: usize,
    pub channels: Vec<ChannelSummary>,
    pub metadata: Vec<MetadataRecord>,
    /// The provenance of a bodyload output (`None` for other files).
    pub provenance: Option<ProvenanceView>,
    /// Min, max, mean of every numeric field of the derived channels.
    pub derived: Vec<DerivedSummary>,
    /// Truncation, CRC failures, undefined channels…
    pub warnings: Vec<Warning>,
}

/// Inspect an MCAP file. Damage (truncation, a CRC mismatch) is reported in
/// [`Inspection::warnings`], not as an error; a file that is not MCAP at all is an error.
pub fn inspect(path: &Path) -> Result<Inspection> {
    let sc = scan::scan(path, CrcPolicy::Warn)?;
    let start = sc.messages.iter().map(|m| m.log_time).min();
    let end = sc.messages.iter().map(|m| m.log_time).max();
    let rel = |t: u64| start.map(|s| t.saturating_sub(s) as f64 * 1e-9);
    let mut times: BTreeMap<u16, Vec<u64>> = BTreeMap::new();
    for m in &sc.messages {
        times.entry(m.channel_id).or_default().push(m.log_time);
    }
    let mut channels = Vec::new();
    for (id, ch) in &sc.channels {
        let mut t = times.remove(id).unwrap_or_default();
        let out_of_order = t.windows(2).filter(|w| w[1] < w[0]).count() as u64;
        t.sort_unstable();
        let (first, last) = (t.first().copied(), t.last().copied());
        let duration = first.zip(last).map(|(a, b)| (b - a) as f64 * 1e-9);
        let gap = t
            .windows(2)
            .map(|w| (w[1] - w[0], w[0]))
            .max_by_key(|(g, at)| (*g, std::cmp::Reverse(*at)));
        let schema = sc.schema_of(ch);
        channels.push(ChannelSummary {
            id: *id,
            topic: ch.topic.clone(),
            schema_name: schema.map(|s| s.name.clone()).unwrap_or_default(),
            schema_encoding: schema.map(|s| s.encoding.clone()).unwrap_or_default(),
            message_encoding: ch.message_encoding.clone(),
            message_count: t.len() as u64,
            first_log_time_ns: first,
            last_log_time_ns: last,
            start_s: first.and_then(rel),
            duration_s: duration,
            mean_rate_hz: duration
                .filter(|d| *d > 0.0)
                .map(|d| (t.len() - 1) as f64 / d),
            largest_gap_s: gap.map(|(g, _)| g as f64 * 1e-9),
            largest_gap_at_s: gap.and_then(|(_, at)| rel(at)),
            out_of_order,
        });
    }
    let mut compressions: Vec<String> = sc
        .chunks
        .iter()
        .map(|c| {
            if c.compression.is_empty() {
                "none".to_string()
            } else {
                c.compression.clone()
            }
        })
        .collect();
    compressions.sort();
    compressions.dedup();
    Ok(Inspection {
        file: path.display().to_string(),
        size_bytes: sc.file_size,
        profile: sc.profile.clone(),
        library: sc.library.clone(),
        message_count: sc.messages.len() as u64,
        start_ns: start,
        end_ns: end,
        duration_s: start.zip(end).map(|(a, b)| (b - a) as f64 * 1e-9),
        chunked: !sc.chunks.is_empty(),
        chunk_count: sc.chunks.len(),
        compressions,
        has_summary: sc.has_summary,
        has_chunk_index: sc.has_chunk_index,
        has_message_index: sc.has_message_index,
        has_statistics: sc.has_statistics,
        attachment_count: sc.attachments,
        channels,
        metadata: sc
            .metadata
            .iter()
            .map(|(name, map)| MetadataRecord {
                name: name.clone(),
                map: map.clone(),
            })
            .collect(),
        provenance: sc
            .metadata
            .iter()
            .find(|(name, _)| name == super::schema::PROVENANCE)
            .map(|(_, map)| ProvenanceView::from_map(map)),
        derived: derived_summaries(&sc),
        warnings: sc.warnings.clone(),
    })
}

/// Fields shown per channel in the text form.
const SHOWN: usize = 3;

fn opt(v: Option<f64>, prec: usize) -> String {
    v.map(|x| format!("{x:.prec$}"))
        .unwrap_or_else(|| "-".into())
}

fn yes(b: bool) -> &'static str {
    if b {
        "yes"
    } else {
        "no"
    }
}

impl fmt::Display for Inspection {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "file:        {} ({} bytes)", self.file, self.size_bytes)?;
        if let Some(lib) = &self.library {
            let prof = self
                .profile
                .as_deref()
                .filter(|p| !p.is_empty())
                .unwrap_or("-");
            writeln!(f, "written by:  {lib} (profile {prof})")?;
        }
        match (self.start_ns, self.end_ns) {
            (Some(a), Some(b)) => writeln!(
                f,
                "time:        {:.6} s .. {:.6} s log time, duration {} s, {} messages",
                a as f64 * 1e-9,
                b as f64 * 1e-9,
                opt(self.duration_s, 3),
                self.message_count
            )?,
            _ => writeln!(f, "time:        no messages")?,
        }
        let comp = if self.compressions.is_empty() {
            "-".to_string()
        } else {
            self.compressions.join(", ")
        };
        writeln!(
            f,
            "layout:      {}, compression {comp}; summary {}, chunk index {}, message index {}, statistics {}{}",
            if self.chunked {
                format!("{} chunks", self.chunk_count)
            } else {
                "unchunked".to_string()
            },
            yes(self.has_summary),
            yes(self.has_chunk_index),
            yes(self.has_message_index),
            yes(self.has_statistics),
            if self.attachment_count > 0 {
                format!(", {} attachments", self.attachment_count)
            } else {
                String::new()
            }
        )?;
        writeln!(f)?;
        let head = [
            "topic",
            "schema",
            "encoding",
            "messages",
            "start s",
            "duration s",
            "rate Hz",
            "largest gap s",
            "at s",
        ];
        let rows: Vec<[String; 9]> = self
            .channels
            .iter()
            .map(|c| {
                [
                    c.topic.clone(),
                    if c.schema_name.is_empty() {
                        "-".to_string()
                    } else {
                        c.schema_name.clone()
                    },
                    format!(
                        "{}/{}",
                        if c.schema_encoding.is_empty() {
                            "-"
                        } else {
                            &c.schema_encoding
                        },
                        c.message_encoding
                    ),
                    c.message_count.to_string(),
                    opt(c.start_s, 3),
                    opt(c.duration_s, 3),
                    opt(c.mean_rate_hz, 2),
                    opt(c.largest_gap_s, 4),
                    opt(c.largest_gap_at_s, 3),
                ]
            })
            .collect();
        let mut width = head.map(str::len);
        for r in &rows {
            for (w, cell) in width.iter_mut().zip(r) {
                *w = (*w).max(cell.chars().count());
            }
        }
        // Text columns left-aligned, numbers right-aligned.
        let line = |f: &mut fmt::Formatter<'_>, cells: &[String]| -> fmt::Result {
            let mut s = String::new();
            for (k, (cell, w)) in cells.iter().zip(width).enumerate() {
                let pad = w.saturating_sub(cell.chars().count());
                if k > 0 {
                    s.push_str("  ");
                }
                if k < 3 {
                    s.push_str(cell);
                    s.push_str(&" ".repeat(pad));
                } else {
                    s.push_str(&" ".repeat(pad));
                    s.push_str(cell);
                }
            }
            writeln!(f, "{}", s.trim_end())
        };
        line(f, &head.map(String::from))?;
        line(f, &width.map(|w| "-".repeat(w)))?;
        for r in &rows {
            line(f, r)?;
        }
        if !self.metadata.is_empty() {
            writeln!(f)?;
            writeln!(f, "metadata:")?;
            for m in &self.metadata {
                writeln!(f, "  {}", m.name)?;
                let kw = m.map.keys().map(|k| k.chars().count()).max().unwrap_or(0);
                for (k, v) in &m.map {
                    writeln!(f, "    {k:kw$}  {v}")?;
                }
            }
        }
        if let Some(p) = &self.provenance {
            let o = |v: &Option<String>| v.clone().unwrap_or_else(|| "-".into());
            writeln!(f)?;
            writeln!(
                f,
                "provenance:  bodyload {}, variant {}, model hash {}, input {}",
                o(&p.bodyload_version),
                o(&p.model_variant),
                o(&p.model_hash),
                o(&p.input_file)
            )?;
            let opts: Vec<String> = p.options.iter().map(|(k, v)| format!("{k}={v}")).collect();
            writeln!(f, "options:     {}", opts.join(" "))?;
        }
        if !self.derived.is_empty() {
            writeln!(f)?;
            writeln!(
                f,
                "derived values (the {SHOWN} fields of largest magnitude per channel; --json lists all):"
            )?;
            for d in &self.derived {
                let mut fields: Vec<&FieldStats> = d.fields.iter().collect();
                fields.sort_by(|a, b| {
                    b.min
                        .abs()
                        .max(b.max.abs())
                        .total_cmp(&a.min.abs().max(a.max.abs()))
                });
                writeln!(
                    f,
                    "  {} ({} numeric fields{})",
                    d.topic,
                    d.fields.len(),
                    if d.unparsed > 0 {
                        format!(", {} messages not JSON", d.unparsed)
                    } else {
                        String::new()
                    }
                )?;
                for s in fields.iter().take(SHOWN) {
                    writeln!(
                        f,
                        "    {:<40} min {:>11.4e}  max {:>11.4e}  mean {:>11.4e}",
                        s.field, s.min, s.max, s.mean
                    )?;
                }
            }
        }
        if !self.warnings.is_empty() {
            writeln!(f)?;
            writeln!(f, "warnings:")?;
            for w in &self.warnings {
                writeln!(f, "  {w}")?;
            }
        }
        Ok(())
    }
}

/// One JSON channel of a file as time series, for plots and reports.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ChannelSeries {
    pub topic: String,
    pub schema_name: String,
    /// Log times, s since the file's first message, in time order.
    pub times_s: Vec<f64>,
    /// Numeric leaves by dotted path below the topic (`knee_r.flexion`), one value per
    /// message, NaN where a message lacks it or holds null; in order of first appearance.
    pub numbers: Vec<(String, Vec<f64>)>,
    /// Bool and string leaves, as text (`true`, `foot_r`), `None` where absent.
    pub texts: Vec<(String, Vec<Option<String>>)>,
}

impl ChannelSeries {
    /// The numeric series of `field`, if the channel has it.
    pub fn number(&self, field: &str) -> Option<&[f64]> {
        self.numbers
            .iter()
            .find(|(f, _)| f == field)
            .map(|(_, v)| v.as_slice())
    }

    /// The text series of `field`, if the channel has it.
    pub fn text(&self, field: &str) -> Option<&[Option<String>]> {
        self.texts
            .iter()
            .find(|(f, _)| f == field)
            .map(|(_, v)| v.as_slice())
    }
}

/// A file's JSON channels as time series, with its provenance.
#[derive(Debug, Clone, Default)]
pub struct OutputSeries {
    /// By topic.
    pub channels: BTreeMap<String, ChannelSeries>,
    pub provenance: Option<ProvenanceView>,
    /// Damage found while reading (the series stop at the last readable message).
    pub warnings: Vec<Warning>,
}

fn leaves(
    prefix: &mut String,
    v: &serde_json::Value,
    out: &mut Vec<(String, Option<f64>, Option<String>)>,
) {
    use serde_json::Value;
    match v {
        Value::Object(map) => {
            for (k, v) in map {
                let len = prefix.len();
                if !prefix.is_empty() {
                    prefix.push('.');
                }
                prefix.push_str(k);
                leaves(prefix, v, out);
                prefix.truncate(len);
            }
        }
        Value::Array(items) => {
            for (i, v) in items.iter().enumerate() {
                let len = prefix.len();
                prefix.push_str(&format!("[{i}]"));
                leaves(prefix, v, out);
                prefix.truncate(len);
            }
        }
        Value::Number(n) => out.push((prefix.clone(), n.as_f64(), None)),
        Value::Null => out.push((prefix.clone(), Some(f64::NAN), None)),
        Value::Bool(b) => out.push((prefix.clone(), None, Some(b.to_string()))),
        Value::String(s) => out.push((prefix.clone(), None, Some(s.clone()))),
    }
}

/// Read the JSON channels of `path` whose topic `wanted` accepts into time series, with the
/// crate's tolerant reader (a truncated file gives shorter series and a warning). A message
/// that is not valid JSON is an error naming topic and time.
pub fn read_series(path: &Path, wanted: &dyn Fn(&str) -> bool) -> Result<OutputSeries> {
    let sc = scan::scan(path, CrcPolicy::Warn)?;
    let first = sc.messages.iter().map(|m| m.log_time).min().unwrap_or(0);
    let mut out = OutputSeries {
        provenance: sc
            .metadata
            .iter()
            .find(|(name, _)| name == super::schema::PROVENANCE)
            .map(|(_, map)| ProvenanceView::from_map(map)),
        warnings: sc.warnings.clone(),
        ..Default::default()
    };
    let mut msgs: Vec<&scan::RawMessage> = sc.messages.iter().collect();
    msgs.sort_by_key(|m| m.log_time);
    let mut scratch = Vec::new();
    let mut prefix = String::new();
    for (id, ch) in &sc.channels {
        if ch.message_encoding != "json" || !wanted(&ch.topic) {
            continue;
        }
        let mut s = ChannelSeries {
            topic: ch.topic.clone(),
            schema_name: sc.schema_of(ch).map(|s| s.name.clone()).unwrap_or_default(),
            ..Default::default()
        };
        let mut num_index: std::collections::HashMap<String, usize> = Default::default();
        let mut text_index: std::collections::HashMap<String, usize> = Default::default();
        for m in msgs.iter().filter(|m| m.channel_id == *id) {
            let t = m.log_time.saturating_sub(first) as f64 * 1e-9;
            let v: serde_json::Value =
                serde_json::from_slice(&m.data).map_err(|e| crate::Error::BadValue {
                    path: path.to_path_buf(),
                    topic: ch.topic.clone(),
                    field: "(message)".into(),
                    time_s: t,
                    what: format!("not JSON ({e})"),
                })?;
            let k = s.times_s.len();
            s.times_s.push(t);
            scratch.clear();
            leaves(&mut prefix, &v, &mut scratch);
            for (field, num, text) in scratch.drain(..) {
                match (num, text) {
                    (Some(x), _) => {
                        let i = *num_index.entry(field.clone()).or_insert_with(|| {
                            s.numbers.push((field, vec![f64::NAN; k]));
                            s.numbers.len() - 1
                        });
                        s.numbers[i].1.resize(k, f64::NAN);
                        s.numbers[i].1.push(x);
                    }
                    (None, Some(text)) => {
                        let i = *text_index.entry(field.clone()).or_insert_with(|| {
                            s.texts.push((field, vec![None; k]));
                            s.texts.len() - 1
                        });
                        s.texts[i].1.resize(k, None);
                        s.texts[i].1.push(Some(text));
                    }
                    (None, None) => {}
                }
            }
        }
        let n = s.times_s.len();
        for (_, v) in &mut s.numbers {
            v.resize(n, f64::NAN);
        }
        for (_, v) in &mut s.texts {
            v.resize(n, None);
        }
        out.channels.insert(ch.topic.clone(), s);
    }
    Ok(out)
}
