//! Shared helpers of the io tests: a small known recording, and raw MCAP files built with the
//! mcap crate's own writer in every layout.
#![allow(dead_code)]

use std::collections::BTreeMap;
use std::path::Path;

use bodyload::io::schema;
use bodyload::recording::{
    MarkerTrack, PlateGeometry, PlateTrack, PoseTrack, Recording, Sex, Subject,
};
use nalgebra::{UnitQuaternion, Vector3};

pub const T0: u64 = 1_700_000_000_000_000_000;

/// A recording: 3 markers × 50 frames at 100 Hz (LASI missing in frames 10..15), two plates
/// sharing one topic and one on its own, 2 segment poses, subject and plate geometry.
pub fn sample_recording() -> Recording {
    let n = 50;
    let names = vec!["RASI".to_string(), "LASI".to_string(), "C7".to_string()];
    let times: Vec<f64> = (0..n).map(|k| k as f64 * 0.01).collect();
    let mut positions = Vec::new();
    for (f, t) in times.iter().enumerate() {
        for m in 0..3 {
            let p = Vector3::new(
                0.1 * m as f64 + (2.0 * t).sin() / 3.0,
                1.0 / 7.0 + t,
                1.0 + 0.01 * (f as f64).cos(),
            );
            positions.push(if m == 1 && (10..15).contains(&f) {
                Vector3::repeat(f64::NAN)
            } else {
                p
            });
        }
    }
    let plate = |id: &str, topic: &str, k: f64| PlateTrack {
        topic: topic.to_string(),
        plate: id.to_string(),
        times: (0..2 * n).map(|i| i as f64 * 0.005).collect(),
        force: (0..2 * n)
            .map(|i| Vector3::new(k, -k * i as f64 / 3.0, 700.0 + i as f64))
            .collect(),
        moment: (0..2 * n)
            .map(|i| Vector3::new(0.1, 0.2 * k, i as f64 * 1e-3))
            .collect(),
    };
    let q = UnitQuaternion::from_euler_angles(0.1, -0.2, 0.3);
    Recording {
        source: String::new(),
        t0_ns: T0,
        markers: Some(MarkerTrack {
            topic: "/markers".into(),
            names,
            times: times.clone(),
            positions,
        }),
        plates: vec![
            plate("FP1", "/plates", 1.0),
            plate("FP2", "/plates", 2.0),
            plate("FP3", "/plates/FP3", 3.0),
        ],
        plate_geometry: vec![PlateGeometry {
            plate: "FP1".into(),
            origin: Vector3::new(0.2, 0.3, -0.04),
            rotation: UnitQuaternion::from_euler_angles(std::f64::consts::PI, 0.0, 0.0),
            corners: [
                Vector3::new(0.0, 0.0, 0.0),
                Vector3::new(0.4, 0.0, 0.0),
                Vector3::new(0.4, 0.6, 0.0),
                Vector3::new(0.0, 0.6, 0.0),
            ],
            segment: Some("foot_r".into()),
        }],
        subject: Some(Subject {
            stature: 1.78,
            mass: 72.5,
            sex: Sex::Female,
        }),
        poses: Some(PoseTrack {
            topic: "/segments/poses".into(),
            segments: vec!["pelvis".into(), "thigh_r".into()],
            times: times.clone(),
            origins: (0..2 * n)
                .map(|i| Vector3::new(i as f64 * 0.01, 0.0, 0.9))
                .collect(),
            rotations: vec![q; 2 * n],
        }),
        metadata: BTreeMap::new(),
        cameras: None,
        warnings: Vec::new(),
    }
}

/// How to lay out a raw test file.
#[derive(Debug, Clone, Copy)]
pub struct Layout {
    pub chunked: bool,
    pub compression: Option<mcap::Compression>,
    pub summary: bool,
    /// Chunk size (bytes) for chunked files.
    pub chunk_size: u64,
}

impl Default for Layout {
    fn default() -> Self {
        Layout {
            chunked: true,
            compression: None,
            summary: true,
            chunk_size: 4096,
        }
    }
}

/// One message for [`write_raw`]: topic, schema name, log time, payload.
pub struct Msg {
    pub topic: String,
    pub schema: String,
    pub log_time: u64,
    pub data: Vec<u8>,
    pub encoding: String,
}

pub fn msg(topic: &str, schema: &str, log_time: u64, data: &str) -> Msg {
    Msg {
        topic: topic.into(),
        schema: schema.into(),
        log_time,
        data: data.as_bytes().to_vec(),
        encoding: "json".into(),
    }
}

/// Write messages in the given order (not sorted) with the mcap crate's writer.
pub fn write_raw(path: &Path, layout: Layout, msgs: &[Msg], metadata: &[(&str, &[(&str, &str)])]) {
    let opts = mcap::WriteOptions::new()
        .compression(layout.compression)
        .use_chunks(layout.chunked)
        .chunk_size(Some(layout.chunk_size))
        .emit_summary_records(layout.summary)
        .emit_summary_offsets(layout.summary)
        .emit_message_indexes(layout.summary)
        .emit_chunk_indexes(layout.summary)
        .emit_statistics(layout.summary)
        .emit_metadata_indexes(layout.summary)
        .compression_threads(0);
    let mut w = opts
        .create(std::io::BufWriter::new(
            std::fs::File::create(path).unwrap(),
        ))
        .unwrap();
    let mut channels: BTreeMap<String, u16> = BTreeMap::new();
    for (seq, m) in msgs.iter().enumerate() {
        let id = match channels.get(&m.topic) {
            Some(id) => *id,
            None => {
                let text = schema::schema_text(&m.schema).unwrap_or("{}");
                let sid = w
                    .add_schema(&m.schema, "jsonschema", text.as_bytes())
                    .unwrap();
                let id = w
                    .add_channel(sid, &m.topic, &m.encoding, &BTreeMap::new())
                    .unwrap();
                channels.insert(m.topic.clone(), id);
                id
            }
        };
        let header = mcap::records::MessageHeader {
            channel_id: id,
            sequence: seq as u32,
            log_time: m.log_time,
            publish_time: m.log_time,
        };
        w.write_to_known_channel(&header, &m.data).unwrap();
    }
    for (name, kv) in metadata {
        w.write_metadata(&mcap::records::Metadata {
            name: name.to_string(),
            metadata: kv
                .iter()
                .map(|(k, v)| (k.to_string(), v.to_string()))
                .collect(),
        })
        .unwrap();
    }
    w.finish().unwrap();
}

/// Marker frames at 100 Hz: marker A on a line, B on a parabola; exact decimal values.
pub fn marker_msgs(n: usize) -> Vec<Msg> {
    (0..n)
        .map(|k| {
            let t = k as f64 * 0.01;
            msg(
                "/markers",
                schema::MARKER_FRAME,
                T0 + k as u64 * 10_000_000,
                &format!(
                    r#"{{"A": {{"x": {}, "y": 0.5, "z": 1}}, "B": {{"x": {}, "y": -0.25, "z": {}}}}}"#,
                    t,
                    t * t,
                    1.0 + t
                ),
            )
        })
        .collect()
}

/// Plate samples at 200 Hz on /plates/FP1.
pub fn plate_msgs(n: usize) -> Vec<Msg> {
    (0..n)
        .map(|k| {
            msg(
                "/plates/FP1",
                schema::FORCE_PLATE_SAMPLE,
                T0 + k as u64 * 5_000_000,
                &format!(
                    r#"{{"plate": "FP1", "force": {{"x": 1, "y": 2, "z": {}}}, "moment": {{"x": 0, "y": 0, "z": {}}}}}"#,
                    700 + k,
                    k
                ),
            )
        })
        .collect()
}

/// Top-level records of an MCAP file: (offset, opcode, total length), walked independently of
/// the library (opcode u8, length u64 LE, body).
pub fn records(bytes: &[u8]) -> Vec<(usize, u8, usize)> {
    let mut out = Vec::new();
    let mut i = 8;
    while i + 9 <= bytes.len() {
        let op = bytes[i];
        let len = u64::from_le_bytes(bytes[i + 1..i + 9].try_into().unwrap()) as usize;
        out.push((i, op, 9 + len));
        if op == 0x02 {
            break;
        }
        i += 9 + len;
    }
    out
}

/// Error text of a failing result.
pub fn err_text<T: std::fmt::Debug>(r: bodyload::Result<T>) -> String {
    match r {
        Ok(v) => panic!("expected an error, got {v:?}"),
        Err(e) => e.to_string(),
    }
}
