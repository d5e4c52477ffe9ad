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
        warnings: sc.warnings.clone(),
    })
}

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
