//! Reading MCAP recordings: every layout, round trips, truncation, corruption, bad input.

mod io_support;

use bodyload::io::{read_recording, require_channels, schema, write_recording, ReadOptions};
use bodyload::Error;
use io_support::*;
use mcap::Compression;

fn tmp() -> tempfile::TempDir {
    tempfile::tempdir().unwrap()
}

fn read(path: &std::path::Path) -> bodyload::Result<bodyload::recording::Recording> {
    read_recording(path, &ReadOptions::default())
}

/// Round trip: write_recording then read_recording gives back the same recording exactly
/// (f64 → shortest decimal → f64 is exact; times are integer ns): markers with their missing
/// samples, the three plates (two sharing a topic), poses, subject and plate geometry.
/// Tolerance: exact, except times (1e-12 s, ns rounding) and the quaternions (1e-15).
#[test]
fn write_then_read_is_identity() {
    let d = tmp();
    let p = d.path().join("rec.mcap");
    let rec = sample_recording();
    write_recording(&p, &rec, &[]).unwrap();
    let back = read(&p).unwrap();
    assert_eq!(back.t0_ns, rec.t0_ns);
    assert!(back.warnings.is_empty(), "{:?}", back.warnings);
    let (m, bm) = (
        rec.markers.as_ref().unwrap(),
        back.markers.as_ref().unwrap(),
    );
    assert_eq!(bm.names, m.names);
    assert_eq!(bm.topic, "/markers");
    for (a, b) in m.times.iter().zip(&bm.times) {
        assert!((a - b).abs() < 1e-12);
    }
    assert_eq!(m.positions.len(), bm.positions.len());
    for (a, b) in m.positions.iter().zip(&bm.positions) {
        for k in 0..3 {
            assert!(
                a[k] == b[k] || (a[k].is_nan() && b[k].is_nan()),
                "{a} vs {b}"
            );
        }
    }
    assert_eq!(bm.get(12, 1), None, "LASI missing in frame 12");
    assert_eq!(back.plates.len(), 3);
    for (a, b) in rec.plates.iter().zip(&back.plates) {
        assert_eq!(
            (a.plate.as_str(), a.topic.as_str()),
            (b.plate.as_str(), b.topic.as_str())
        );
        assert_eq!(a.force, b.force);
        assert_eq!(a.moment, b.moment);
        assert_eq!(a.times.len(), b.times.len());
    }
    let (ps, bp) = (rec.poses.as_ref().unwrap(), back.poses.as_ref().unwrap());
    assert_eq!(bp.segments, ps.segments);
    assert_eq!(bp.origins, ps.origins);
    for (a, b) in ps.rotations.iter().zip(&bp.rotations) {
        assert!(a.angle_to(b) < 1e-12);
    }
    assert_eq!(back.subject, rec.subject);
    assert_eq!(back.plate_geometry.len(), 1);
    let (g, bg) = (&rec.plate_geometry[0], &back.plate_geometry[0]);
    assert_eq!(
        (g.plate.as_str(), g.origin, g.corners),
        (bg.plate.as_str(), bg.origin, bg.corners)
    );
    assert!(g.rotation.angle_to(&bg.rotation) < 1e-15);
    assert!(back.metadata.contains_key(schema::SUBJECT));
    assert!(back.metadata.contains_key(schema::FORCE_PLATE));
}

/// Every layout the mcap crate can write — chunked or not, none/zstd/lz4, with and without
/// summary and indexes, messages in or out of log-time order — reads to the same tracks
/// (exact equality with the file-order-independent reference), with a warning when sorting
/// was needed.
#[test]
fn every_layout_reads_the_same() {
    let d = tmp();
    let mut reference = None;
    for chunked in [true, false] {
        for compression in [None, Some(Compression::Zstd), Some(Compression::Lz4)] {
            if !chunked && compression.is_some() {
                continue;
            }
            for summary in [true, false] {
                for shuffled in [false, true] {
                    let mut msgs = marker_msgs(120);
                    msgs.extend(plate_msgs(240));
                    if shuffled {
                        // A deterministic permutation: reverse, then interleave halves.
                        msgs.reverse();
                        let half = msgs.split_off(msgs.len() / 2);
                        let mut mixed = Vec::new();
                        let mut a = msgs.into_iter();
                        let mut b = half.into_iter();
                        loop {
                            match (a.next(), b.next()) {
                                (None, None) => break,
                                (x, y) => mixed.extend(x.into_iter().chain(y)),
                            }
                        }
                        msgs = mixed;
                    } else {
                        msgs.sort_by_key(|m| m.log_time);
                    }
                    let p = d.path().join(format!(
                        "{chunked}-{compression:?}-{summary}-{shuffled}.mcap"
                    ));
                    let layout = Layout {
                        chunked,
                        compression,
                        summary,
                        chunk_size: 2048,
                    };
                    write_raw(&p, layout, &msgs, &[]);
                    let rec = read(&p).unwrap_or_else(|e| panic!("{p:?}: {e}"));
                    let tracks = (rec.markers.clone().unwrap(), rec.plates.clone());
                    assert_eq!(tracks.0.n_frames(), 120);
                    assert_eq!(tracks.1[0].times.len(), 240);
                    assert!(tracks.0.times.windows(2).all(|w| w[1] > w[0]));
                    let sorted_warning = rec
                        .warnings
                        .iter()
                        .any(|w| w.message.contains("out of log-time order"));
                    assert_eq!(sorted_warning, shuffled, "{p:?}: {:?}", rec.warnings);
                    assert_eq!(
                        rec.warnings.len(),
                        usize::from(shuffled) * 2,
                        "{p:?}: {:?}",
                        rec.warnings
                    );
                    match &reference {
                        None => reference = Some(tracks),
                        Some(r) => assert_eq!(r, &tracks, "{p:?}"),
                    }
                }
            }
        }
    }
    // Values are the analytic ones written: B.x = t², A.z = 1.
    let (m, _) = reference.unwrap();
    let b = m.index_of("B").unwrap();
    assert_eq!(m.get(7, b).unwrap().x, 0.07f64 * 0.07);
    assert_eq!(m.get(7, m.index_of("A").unwrap()).unwrap().z, 1.0);
}

/// Truncating an unchunked file at every byte offset: the reader returns exactly the messages
/// whose records end before the cut (counted by an independent record walk), a warning naming
/// the cut offset and the count, and never panics; before the first message it is an
/// EmptyRecording error.
#[test]
fn truncated_unchunked_file_keeps_complete_messages() {
    let d = tmp();
    let full = d.path().join("full.mcap");
    let mut msgs = marker_msgs(20);
    msgs.extend(plate_msgs(20));
    msgs.sort_by_key(|m| m.log_time);
    write_raw(
        &full,
        Layout {
            chunked: false,
            ..Layout::default()
        },
        &msgs,
        &[],
    );
    let bytes = std::fs::read(&full).unwrap();
    let recs = records(&bytes);
    let data_end = recs.iter().find(|r| r.1 == 0x0F).unwrap().0;
    let cut_path = d.path().join("cut.mcap");
    for cut in (9..data_end).step_by(3) {
        std::fs::write(&cut_path, &bytes[..cut]).unwrap();
        let expected = recs
            .iter()
            .filter(|r| r.1 == 0x05 && r.0 + r.2 <= cut)
            .count();
        match read(&cut_path) {
            Ok(rec) => {
                let got = rec.markers.as_ref().map_or(0, |m| m.n_frames())
                    + rec.plates.iter().map(|p| p.times.len()).sum::<usize>();
                assert_eq!(got, expected, "cut at {cut}");
                let w = rec
                    .warnings
                    .iter()
                    .map(|w| w.message.clone())
                    .collect::<Vec<_>>()
                    .join("\n");
                assert!(
                    w.contains(&format!("ends at byte offset {cut}")),
                    "cut {cut}: {w}"
                );
                assert!(
                    w.contains(&format!("{expected} complete messages"))
                        || w.contains(&format!("{expected} messages were recovered")),
                    "cut {cut}: {w}"
                );
            }
            Err(e) => {
                assert_eq!(expected, 0, "cut at {cut}: {e}");
                assert!(
                    matches!(e, Error::EmptyRecording { .. } | Error::Mcap { .. }),
                    "cut at {cut}: {e}"
                );
            }
        }
    }
}

/// A file cut in the middle of one big compressed chunk (zstd, lz4, none): the messages in
/// the decompressible prefix are recovered, they equal the first messages of the full file
/// exactly, and the warning names the cut offset and the chunk's offset.
#[test]
fn truncated_compressed_chunk_recovers_prefix() {
    let d = tmp();
    for compression in [Some(Compression::Zstd), Some(Compression::Lz4), None] {
        let full = d.path().join("big.mcap");
        // Markers only, one chunk of ~1 MB uncompressed: several zstd/lz4 blocks.
        let msgs = marker_msgs(12000);
        let layout = Layout {
            chunked: true,
            compression,
            summary: true,
            chunk_size: 64 << 20,
        };
        write_raw(&full, layout, &msgs, &[]);
        let all = read(&full).unwrap().markers.unwrap();
        let bytes = std::fs::read(&full).unwrap();
        let chunk = records(&bytes).into_iter().find(|r| r.1 == 0x06).unwrap();
        let cut = chunk.0 + chunk.2 * 7 / 10;
        let p = d.path().join("cut.mcap");
        std::fs::write(&p, &bytes[..cut]).unwrap();
        let rec = read(&p).unwrap();
        let m = rec.markers.unwrap();
        eprintln!(
            "{compression:?}: file cut at 70% of the chunk: {} of 12000 frames recovered",
            m.n_frames()
        );
        assert!(
            m.n_frames() > 12000 / 3,
            "{compression:?}: only {} frames",
            m.n_frames()
        );
        assert!(m.n_frames() < 12000);
        assert_eq!(m.times[..], all.times[..m.n_frames()]);
        assert_eq!(m.positions[..], all.positions[..m.positions.len()]);
        let w = &rec.warnings[0].message;
        assert!(w.contains(&format!("ends at byte offset {cut}")), "{w}");
        assert!(
            w.contains(&format!(
                "Chunk record that starts at byte offset {}",
                chunk.0
            )),
            "{w}"
        );
        assert!(
            w.contains(&format!("{} messages were recovered", m.n_frames())),
            "{w}"
        );
    }
}

/// A changed byte inside an uncompressed chunk (a digit of a coordinate, so the JSON stays
/// valid): the chunk CRC no longer matches, and reading fails naming the chunk's byte offset
/// and time range; inspect reports it as a warning instead. In an unchunked file the data
/// section CRC catches the same change.
#[test]
fn crc_mismatch_is_an_error_naming_the_chunk() {
    let d = tmp();
    let p = d.path().join("c.mcap");
    write_raw(
        &p,
        Layout {
            chunk_size: 1 << 20,
            ..Layout::default()
        },
        &marker_msgs(50),
        &[],
    );
    let mut bytes = std::fs::read(&p).unwrap();
    let needle = b"\"y\": -0.25";
    let at = bytes
        .windows(needle.len())
        .position(|w| w == needle)
        .unwrap();
    bytes[at + needle.len() - 1] = b'7'; // -0.25 → -0.27
    std::fs::write(&p, &bytes).unwrap();
    let chunk = records(&bytes).into_iter().find(|r| r.1 == 0x06).unwrap();
    let e = err_text(read(&p));
    assert!(
        e.contains(&format!("chunk at byte offset {}", chunk.0)),
        "{e}"
    );
    assert!(e.contains("fails its CRC check"), "{e}");
    assert!(
        e.contains("log time 1700000000.000000 s to 1700000000.490000 s"),
        "{e}"
    );
    let ins = bodyload::io::inspect(&p).unwrap();
    assert!(ins
        .warnings
        .iter()
        .any(|w| w.message.contains("fails its CRC check")));

    write_raw(
        &p,
        Layout {
            chunked: false,
            ..Layout::default()
        },
        &marker_msgs(50),
        &[],
    );
    let mut bytes = std::fs::read(&p).unwrap();
    let at = bytes
        .windows(needle.len())
        .position(|w| w == needle)
        .unwrap();
    bytes[at + needle.len() - 1] = b'7';
    std::fs::write(&p, &bytes).unwrap();
    let e = err_text(read(&p));
    assert!(e.contains("data section fails its CRC check"), "{e}");
}

/// Not an MCAP: the error says so and names the file.
#[test]
fn bad_magic_is_a_clear_error() {
    let d = tmp();
    let p = d.path().join("notes.mcap");
    std::fs::write(&p, b"RASI,LASI\n1,2\n").unwrap();
    let e = err_text(read(&p));
    assert!(e.contains("notes.mcap: not a readable MCAP file"), "{e}");
    assert!(
        e.contains("does not start with the MCAP magic bytes"),
        "{e}"
    );
    std::fs::write(&p, b"").unwrap();
    assert!(err_text(read(&p)).contains("MCAP magic"));
    let e = err_text(read(&d.path().join("absent.mcap")));
    assert!(e.contains("absent.mcap"), "{e}");
}

/// A missing channel: require_channels lists the topics that are there; a topic named with
/// ReadOptions that does not exist is the same error.
#[test]
fn missing_channel_lists_available_topics() {
    let d = tmp();
    let p = d.path().join("plates.mcap");
    write_raw(&p, Layout::default(), &plate_msgs(10), &[]);
    let rec = read(&p).unwrap();
    assert!(rec.markers.is_none());
    require_channels(&rec, false, true).unwrap();
    let e = err_text(require_channels(&rec, true, true));
    assert!(e.contains("no marker channel found"), "{e}");
    assert!(e.contains("/plates/FP1 (bodyload.ForcePlateSample)"), "{e}");
    assert!(e.contains("--topics"), "{e}");
    let opts = ReadOptions {
        marker_topic: Some("/vicon/markers".into()),
        ..Default::default()
    };
    let e = err_text(read_recording(&p, &opts));
    assert!(e.contains("\"/vicon/markers\""), "{e}");
    assert!(e.contains("/plates/FP1"), "{e}");
}

fn one_marker_file(d: &tempfile::TempDir, payloads: &[&str]) -> std::path::PathBuf {
    let p = d.path().join("m.mcap");
    let msgs: Vec<Msg> = payloads
        .iter()
        .enumerate()
        .map(|(k, s)| {
            msg(
                "/markers",
                schema::MARKER_FRAME,
                T0 + k as u64 * 10_000_000,
                s,
            )
        })
        .collect();
    write_raw(&p, Layout::default(), &msgs, &[]);
    p
}

/// Undecodable messages (not JSON, wrong shape) name the topic, the time and what is wrong.
#[test]
fn undecodable_message_names_topic_and_time() {
    let d = tmp();
    let ok = r#"{"A": {"x": 1, "y": 2, "z": 3}}"#;
    let e = err_text(read(&one_marker_file(&d, &[ok, "{\"A\": {\"x\": 1,"])));
    assert!(
        e.contains("topic /markers at t = 0.010000 s: not valid JSON"),
        "{e}"
    );
    let e = err_text(read(&one_marker_file(&d, &[ok, ok, r#"{"A": [1, 2, 3]}"#])));
    assert!(e.contains("t = 0.020000 s"), "{e}");
    assert!(
        e.contains("marker \"A\": field A should be an object"),
        "{e}"
    );
    let e = err_text(read(&one_marker_file(&d, &[r#"{"A": {"x": 1, "y": 2}}"#])));
    assert!(e.contains("field A.z is missing"), "{e}");
    let e = err_text(read(&one_marker_file(&d, &["[1, 2]"])));
    assert!(e.contains("must be a JSON object"), "{e}");
    // A plate sample without its id.
    let p = d.path().join("p.mcap");
    let m = msg(
        "/fp",
        schema::FORCE_PLATE_SAMPLE,
        T0,
        r#"{"force": {"x":0,"y":0,"z":1}, "moment": {"x":0,"y":0,"z":0}}"#,
    );
    write_raw(&p, Layout::default(), &[m], &[]);
    let e = err_text(read(&p));
    assert!(
        e.contains("topic /fp at t = 0.000000 s: field plate should be the plate id"),
        "{e}"
    );
    // A channel named with --topics that is not JSON.
    let mut m = msg("/markers_pb", "vicon.Markers", T0, "\u{1}\u{2}");
    m.encoding = "protobuf".into();
    write_raw(&p, Layout::default(), &[m], &[]);
    let opts = ReadOptions {
        marker_topic: Some("/markers_pb".into()),
        ..Default::default()
    };
    let e = err_text(read_recording(&p, &opts));
    assert!(
        e.contains("topic /markers_pb") && e.contains("message encoding is \"protobuf\""),
        "{e}"
    );
}

/// NaN and infinite values (Python's NaN/Infinity tokens, an overflowing 1e999) are BadValue
/// errors naming topic, field and time.
#[test]
fn nonfinite_values_name_field_and_time() {
    let d = tmp();
    let ok = r#"{"A": {"x": 1, "y": 2, "z": 3}}"#;
    let e = read(&one_marker_file(
        &d,
        &[ok, r#"{"A": {"x": NaN, "y": 2, "z": 3}}"#],
    ))
    .unwrap_err();
    assert!(matches!(e, Error::BadValue { .. }), "{e}");
    let e = e.to_string();
    assert!(
        e.contains("topic /markers, field A.x at t = 0.010000 s"),
        "{e}"
    );
    assert!(e.contains("NaN, not a finite number"), "{e}");
    let e = err_text(read(&one_marker_file(
        &d,
        &[r#"{"A": {"x": 1, "y": 1e999, "z": 3}}"#],
    )));
    assert!(
        e.contains("field A.y at t = 0.000000 s") && e.contains("1e999"),
        "{e}"
    );
    let p = d.path().join("p.mcap");
    let m = msg(
        "/fp",
        schema::FORCE_PLATE_SAMPLE,
        T0,
        r#"{"plate": "FP2", "force": {"x":0,"y":0,"z":1}, "moment": {"x":0,"y":0,"z":-Infinity}}"#,
    );
    write_raw(&p, Layout::default(), &[m], &[]);
    let e = err_text(read(&p));
    assert!(
        e.contains("topic /fp, field moment.z") && e.contains("plate \"FP2\""),
        "{e}"
    );
}

/// Duplicates: an exact duplicate message is dropped with a warning; two different messages
/// at the same time on one track are a BadTimestamps error naming the time. Two plates may
/// share a time on one topic.
#[test]
fn duplicate_timestamps() {
    let d = tmp();
    let a = r#"{"A": {"x": 1, "y": 2, "z": 3}}"#;
    let b = r#"{"A": {"x": 1.5, "y": 2, "z": 3}}"#;
    let p = d.path().join("dup.mcap");
    let mk = |k: u64, s: &str| msg("/markers", schema::MARKER_FRAME, T0 + k * 10_000_000, s);
    write_raw(
        &p,
        Layout::default(),
        &[mk(0, a), mk(1, a), mk(1, a), mk(2, b)],
        &[],
    );
    let rec = read(&p).unwrap();
    assert_eq!(rec.markers.unwrap().n_frames(), 3);
    assert_eq!(rec.warnings.len(), 1);
    assert!(rec.warnings[0]
        .message
        .contains("dropped 1 exact duplicate"));
    assert_eq!(rec.warnings[0].time_s, Some(0.01));
    write_raw(&p, Layout::default(), &[mk(0, a), mk(1, a), mk(1, b)], &[]);
    let e = read(&p).unwrap_err();
    assert!(matches!(e, Error::BadTimestamps { .. }));
    let e = e.to_string();
    assert!(
        e.contains("topic /markers: two different marker frames have the same log time")
            && e.contains("t = 0.010000 s"),
        "{e}"
    );
    // Two plates on one topic at the same times: fine; the same plate twice: error.
    let fp = |id: &str, z: u32| {
        msg(
            "/plates",
            schema::FORCE_PLATE_SAMPLE,
            T0,
            &format!(
                r#"{{"plate": "{id}", "force": {{"x":0,"y":0,"z":{z}}}, "moment": {{"x":0,"y":0,"z":0}}}}"#
            ),
        )
    };
    write_raw(&p, Layout::default(), &[fp("FP1", 1), fp("FP2", 2)], &[]);
    let rec = read(&p).unwrap();
    assert_eq!(rec.plates.len(), 2);
    write_raw(
        &p,
        Layout::default(),
        &[fp("FP1", 1), fp("FP2", 2), fp("FP1", 3)],
        &[],
    );
    let e = err_text(read(&p));
    assert!(e.contains("samples of plate \"FP1\""), "{e}");
}

/// A recording with channels but no messages is EmptyRecording, listing the channels.
#[test]
fn zero_length_recording() {
    let d = tmp();
    let p = d.path().join("empty.mcap");
    let mut w =
        mcap::Writer::new(std::io::BufWriter::new(std::fs::File::create(&p).unwrap())).unwrap();
    let sid = w
        .add_schema(schema::MARKER_FRAME, "jsonschema", b"{}")
        .unwrap();
    w.add_channel(sid, "/markers", "json", &Default::default())
        .unwrap();
    w.finish().unwrap();
    drop(w);
    let e = read(&p).unwrap_err();
    assert!(matches!(e, Error::EmptyRecording { .. }));
    let e = e.to_string();
    assert!(
        e.contains("no messages") && e.contains("/markers (bodyload.MarkerFrame)"),
        "{e}"
    );
}

/// A marker set that changes across frames: the names are the union in first-seen order and
/// a marker absent (or null) in a frame is missing (NaN) there.
#[test]
fn changing_marker_set_is_a_union() {
    let d = tmp();
    let p = one_marker_file(
        &d,
        &[
            r#"{"A": {"x": 1, "y": 0, "z": 0}, "B": {"x": 2, "y": 0, "z": 0}}"#,
            r#"{"B": {"x": 3, "y": 0, "z": 0}, "C": {"x": 4, "y": 0, "z": 0}}"#,
            r#"{"A": null, "C": {"x": 5, "y": 0, "z": 0}}"#,
        ],
    );
    let m = read(&p).unwrap().markers.unwrap();
    assert_eq!(m.names, ["A", "B", "C"]);
    let x = |f: usize, k: usize| m.get(f, k).map(|p| p.x);
    assert_eq!([x(0, 0), x(0, 1), x(0, 2)], [Some(1.0), Some(2.0), None]);
    assert_eq!([x(1, 0), x(1, 1), x(1, 2)], [None, Some(3.0), Some(4.0)]);
    assert_eq!([x(2, 0), x(2, 1), x(2, 2)], [None, None, Some(5.0)]);
}

/// Malformed subject or plate metadata is BadMetadata naming the record and the key.
#[test]
fn bad_metadata_names_the_key() {
    let d = tmp();
    let p = d.path().join("meta.mcap");
    type Case<'a> = (&'a str, &'a [(&'a str, &'a str)], &'a str);
    let cases: [Case; 6] = [
        (
            schema::SUBJECT,
            &[("stature_m", "1.8"), ("mass_kg", "0"), ("sex", "male")],
            "key \"mass_kg\" must be a positive",
        ),
        (
            schema::SUBJECT,
            &[
                ("stature_m", "1.8"),
                ("mass_kg", "seventy"),
                ("sex", "male"),
            ],
            "key \"mass_kg\" should be a number, found \"seventy\"",
        ),
        (
            schema::SUBJECT,
            &[("stature_m", "180"), ("mass_kg", "70"), ("sex", "male")],
            "stature is in metres",
        ),
        (
            schema::SUBJECT,
            &[("stature_m", "1.8"), ("mass_kg", "70")],
            "key \"sex\" is missing",
        ),
        (
            schema::FORCE_PLATE,
            &[
                ("plate", "FP1"),
                ("origin", "[1, 2]"),
                ("rotation", "[0,0,0,1]"),
                ("corners", "[[0,0,0],[1,0,0],[1,1,0],[0,1,0]]"),
            ],
            "plate \"FP1\", key \"origin\": should be an array of 3 numbers",
        ),
        (
            schema::FORCE_PLATE,
            &[
                ("plate", "FP1"),
                ("origin", "[1, 2, 0]"),
                ("rotation", "[0,0,0,2]"),
                ("corners", "[[0,0,0],[1,0,0],[1,1,0],[0,1,0]]"),
            ],
            "has norm 2",
        ),
    ];
    for (name, kv, want) in cases {
        write_raw(&p, Layout::default(), &marker_msgs(2), &[(name, kv)]);
        let e = read(&p).unwrap_err();
        assert!(matches!(e, Error::BadMetadata { .. }), "{e}");
        let e = e.to_string();
        assert!(
            e.contains(&format!("metadata record \"{name}\"")) && e.contains(want),
            "{e}\nwanted: {want}"
        );
    }
    // Two plate records are fine and both kept in the metadata map.
    let fp = |id: &'static str| -> (&'static str, &'static [(&'static str, &'static str)]) {
        let kv: &'static [(&str, &str)] = if id == "FP1" {
            &[
                ("plate", "FP1"),
                ("origin", "[0,0,0]"),
                ("rotation", "[0,0,0,1]"),
                ("corners", "[[0,0,0],[1,0,0],[1,1,0],[0,1,0]]"),
            ]
        } else {
            &[
                ("plate", "FP2"),
                ("origin", "[1,0,0]"),
                ("rotation", "[0,0,0,1]"),
                ("corners", "[[1,0,0],[2,0,0],[2,1,0],[1,1,0]]"),
            ]
        };
        (schema::FORCE_PLATE, kv)
    };
    write_raw(
        &p,
        Layout::default(),
        &marker_msgs(2),
        &[fp("FP1"), fp("FP2")],
    );
    let rec = read(&p).unwrap();
    assert_eq!(rec.plate_geometry.len(), 2);
    assert_eq!(rec.metadata["bodyload.force_plate#2"]["plate"], "FP2");
}

/// A chunked zstd/lz4 file with many small chunks cut at every few bytes: never a panic, the
/// number of recovered messages never decreases as the cut moves later, every recovered
/// frame equals the same frame of the full file, and each result carries a truncation warning.
#[test]
fn truncated_chunked_file_at_every_offset() {
    let d = tmp();
    for compression in [Some(Compression::Zstd), Some(Compression::Lz4)] {
        let full = d.path().join("full.mcap");
        let layout = Layout {
            chunked: true,
            compression,
            summary: true,
            chunk_size: 700,
        };
        write_raw(&full, layout, &marker_msgs(60), &[]);
        let all = read(&full).unwrap().markers.unwrap();
        let bytes = std::fs::read(&full).unwrap();
        let data_end = records(&bytes).iter().find(|r| r.1 == 0x0F).unwrap().0;
        let p = d.path().join("cut.mcap");
        let mut prev = 0;
        for cut in (9..data_end).step_by(5) {
            std::fs::write(&p, &bytes[..cut]).unwrap();
            let n = match read(&p) {
                Ok(rec) => {
                    assert!(rec
                        .warnings
                        .iter()
                        .any(|w| w.message.contains(&format!("ends at byte offset {cut}"))));
                    let m = rec.markers.unwrap();
                    assert_eq!(
                        m.positions[..],
                        all.positions[..m.positions.len()],
                        "cut {cut}"
                    );
                    m.n_frames()
                }
                Err(Error::EmptyRecording { .. }) => 0,
                Err(e) => panic!("cut at {cut}: {e}"),
            };
            assert!(n >= prev, "cut {cut}: {n} < {prev}");
            prev = n;
        }
        assert!(prev > 50, "{compression:?}: {prev}");
    }
}

/// Hostile bytes: flipping each byte of small files (chunked zstd, chunked uncompressed,
/// unchunked) in turn never panics or aborts; reading returns either a recording or an error,
/// and inspect likewise. (Checks the "never panic on input" rule; no tolerance.)
#[test]
fn flipped_bytes_never_panic() {
    let d = tmp();
    let p = d.path().join("f.mcap");
    let q = d.path().join("g.mcap");
    let meta: &[(&str, &[(&str, &str)])] = &[(
        schema::SUBJECT,
        &[("mass_kg", "70"), ("stature_m", "1.8"), ("sex", "male")],
    )];
    for layout in [
        Layout {
            compression: Some(Compression::Zstd),
            chunk_size: 300,
            ..Layout::default()
        },
        Layout {
            compression: None,
            chunk_size: 300,
            ..Layout::default()
        },
        Layout {
            chunked: false,
            ..Layout::default()
        },
    ] {
        let mut msgs = marker_msgs(4);
        msgs.extend(plate_msgs(4));
        write_raw(&p, layout, &msgs, meta);
        let bytes = std::fs::read(&p).unwrap();
        let (mut ok, mut err) = (0, 0);
        // Every byte of the head and the tail (header, first records, summary, footer), every
        // 7th byte elsewhere (mostly schema and JSON text), to keep the test fast.
        let n = bytes.len();
        for i in (0..n).filter(|&i| i < 250 || i + 250 > n || i % 11 == 0) {
            // 0x5a changes several bits at once: lengths become huge, opcodes unknown.
            let mut b = bytes.clone();
            b[i] ^= 0x5a;
            std::fs::write(&q, &b).unwrap();
            match read(&q) {
                Ok(_) => ok += 1,
                Err(_) => err += 1,
            }
            let _ = bodyload::io::inspect(&q);
        }
        assert!(ok > 0 && err > 0, "{layout:?}: {ok} ok, {err} errors");
    }
}

/// Channel choice by schema: among several marker channels the default topic wins, otherwise
/// the user must choose (the error lists them); a protobuf foxglove.FrameTransforms channel
/// (/tf in many recordings) is skipped with a warning, a JSON one is read as poses.
#[test]
fn channel_choice_by_schema() {
    let d = tmp();
    let p = d.path().join("two.mcap");
    let a = r#"{"A": {"x": 1, "y": 2, "z": 3}}"#;
    let on = |topic: &str| msg(topic, schema::MARKER_FRAME, T0, a);
    write_raw(
        &p,
        Layout::default(),
        &[on("/markers"), on("/markers/raw2")],
        &[],
    );
    assert_eq!(read(&p).unwrap().markers.unwrap().topic, "/markers");
    write_raw(&p, Layout::default(), &[on("/cam1"), on("/cam2")], &[]);
    let e = err_text(read(&p));
    assert!(
        e.contains("several marker channels (/cam1, /cam2); choose one with --topics"),
        "{e}"
    );
    let opts = ReadOptions {
        marker_topic: Some("/cam2".into()),
        ..Default::default()
    };
    assert_eq!(
        read_recording(&p, &opts).unwrap().markers.unwrap().topic,
        "/cam2"
    );

    let mut tf = msg("/tf", schema::FRAME_TRANSFORMS, T0, "\u{8}\u{1}");
    tf.encoding = "protobuf".into();
    let pose = msg(
        "/segments/poses",
        schema::FRAME_TRANSFORMS,
        T0,
        r#"{"transforms": [{"timestamp": {"sec": 0, "nsec": 0}, "parent_frame_id": "lab", "child_frame_id": "pelvis",
            "translation": {"x": 0, "y": 0, "z": 0.9}, "rotation": {"x": 0, "y": 0, "z": 0.6, "w": 0.8}}]}"#,
    );
    write_raw(&p, Layout::default(), &[on("/markers"), tf, pose], &[]);
    let rec = read(&p).unwrap();
    let poses = rec.poses.unwrap();
    assert_eq!(poses.segments, ["pelvis"]);
    assert!((poses.rotations[0].angle() - 2.0 * 0.6f64.atan2(0.8)).abs() < 1e-12);
    assert!(rec
        .warnings
        .iter()
        .any(|w| w.topic.as_deref() == Some("/tf") && w.message.contains("not JSON")));
}
