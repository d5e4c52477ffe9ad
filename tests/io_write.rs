//! Writing MCAP: determinism, atomicity, refusing to overwrite the input, inspect.

mod io_support;

use std::collections::BTreeMap;

use bodyload::io::{inspect, schema, write_recording, OutputWriter, Provenance};
use bodyload::Error;
use io_support::*;

/// Write a small derived file: two channels (conditioned markers and wrenches), 200 messages,
/// provenance.
fn write_derived(path: &std::path::Path, input: Option<&std::path::Path>) -> bodyload::Result<()> {
    let mut w = OutputWriter::create(path, input)?;
    let m = w.add_channel(
        schema::topics::CONDITIONED_MARKERS,
        schema::CONDITIONED_MARKERS,
        schema::CONDITIONED_MARKERS_SCHEMA,
    )?;
    let f = w.add_channel(
        schema::topics::CONDITIONED_WRENCHES,
        schema::CONDITIONED_WRENCHES,
        schema::CONDITIONED_WRENCHES_SCHEMA,
    )?;
    for k in 0..100u64 {
        let t = k as f64 / 100.0;
        let v = serde_json::json!({"RASI": {"position": {"x": t, "y": 0.0, "z": 1.0},
            "velocity": {"x": 1.0, "y": 0.0, "z": 0.0}, "acceleration": {"x": 0.0, "y": 0.0, "z": 0.0},
            "filled": k % 7 == 0}, "LASI": null});
        w.write(m, T0 + k * 10_000_000, v.to_string().as_bytes())?;
        let v = serde_json::json!({"FP1": {"force": {"x": 0.0, "y": 0.0, "z": 700.0 + t}, "moment": {"x": 0.0, "y": 0.0, "z": 0.0}}});
        w.write(f, T0 + k * 10_000_000, v.to_string().as_bytes())?;
    }
    let prov = Provenance::new(["bodyload", "process", "in.mcap", "-o", "out.mcap"])
        .option("rate_hz", 100)
        .option("cutoff_hz", 6);
    w.add_provenance(&prov)?;
    w.finish()
}

/// Same input → same bytes, for both writers (fixed library string, chunk size, zstd level and
/// zero zstd worker threads; nothing time-dependent). Checked byte for byte.
#[test]
fn output_is_deterministic() {
    let d = tempfile::tempdir().unwrap();
    let (a, b) = (d.path().join("a.mcap"), d.path().join("b.mcap"));
    write_derived(&a, None).unwrap();
    write_derived(&b, None).unwrap();
    assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
    let rec = sample_recording();
    let extra = vec![(
        "bodyload.note".to_string(),
        BTreeMap::from([("k".to_string(), "v".to_string())]),
    )];
    write_recording(&a, &rec, &extra).unwrap();
    write_recording(&b, &rec, &extra).unwrap();
    let bytes = std::fs::read(&a).unwrap();
    assert_eq!(bytes, std::fs::read(&b).unwrap());
    let ins = inspect(&a).unwrap();
    assert_eq!(
        ins.library.as_deref(),
        Some(format!("bodyload {}", bodyload::VERSION).as_str())
    );
    assert_eq!(ins.compressions, ["zstd"]);
    // Several chunks (> CHUNK_SIZE of messages): still byte-identical.
    let big = |path: &std::path::Path| {
        let mut w = OutputWriter::create(path, None).unwrap();
        let c = w
            .add_channel(
                "/x",
                schema::CONDITIONED_WRENCHES,
                schema::CONDITIONED_WRENCHES_SCHEMA,
            )
            .unwrap();
        for k in 0..30_000u64 {
            let v = format!(
                r#"{{"FP1": {{"force": {{"x": {}, "y": 0, "z": 700}}, "moment": {{"x": 0, "y": 0, "z": {}}}}}}}"#,
                (k as f64).sin(),
                k
            );
            w.write(c, T0 + k * 1_000_000, v.as_bytes()).unwrap();
        }
        w.finish().unwrap();
    };
    big(&a);
    big(&b);
    assert!(inspect(&a).unwrap().chunk_count > 1);
    assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
    // The committed schema text is what is written.
    assert!(bytes
        .windows(schema::MARKER_FRAME_SCHEMA.len())
        .any(|w| w == schema::MARKER_FRAME_SCHEMA.as_bytes()));
}

/// The writer refuses to write over its input: the same path, a hard link to it, a symlink to
/// it; the error says which file and what to do. The input is untouched.
#[test]
fn refuses_to_overwrite_input() {
    let d = tempfile::tempdir().unwrap();
    let input = d.path().join("in.mcap");
    write_recording(&input, &sample_recording(), &[]).unwrap();
    let before = std::fs::read(&input).unwrap();
    let hard = d.path().join("hard.mcap");
    std::fs::hard_link(&input, &hard).unwrap();
    let soft = d.path().join("soft.mcap");
    std::os::unix::fs::symlink(&input, &soft).unwrap();
    let dotted = d.path().join(".").join("in.mcap");
    for out in [&input, &hard, &soft, &dotted] {
        let e = write_derived(out, Some(&input)).unwrap_err();
        assert!(matches!(e, Error::OutputIsInput(_)), "{out:?}: {e}");
        let text = e.to_string();
        assert!(
            text.contains("refusing to write the output over the input file")
                && text.contains("in.mcap"),
            "{text}"
        );
    }
    assert_eq!(std::fs::read(&input).unwrap(), before);
    // Another name in the same folder is fine.
    write_derived(&d.path().join("out.mcap"), Some(&input)).unwrap();
}

/// A missing output folder is an Io error naming the folder.
#[test]
fn missing_folder_names_the_folder() {
    let d = tempfile::tempdir().unwrap();
    let folder = d.path().join("no/such/dir");
    let e = write_derived(&folder.join("out.mcap"), None).unwrap_err();
    assert!(matches!(e, Error::Io { .. }));
    let text = e.to_string();
    assert!(
        text.contains(&folder.display().to_string())
            && text.contains("output folder does not exist"),
        "{text}"
    );
}

/// Atomic: until finish() nothing exists under the output name (only the temporary file);
/// dropping the writer removes the temporary file and leaves an existing output untouched;
/// finish() replaces the output in one rename.
#[test]
fn atomic_write_and_drop_cleanup() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("out.mcap");
    std::fs::write(&out, b"old contents").unwrap();
    {
        let mut w = OutputWriter::create(&out, None).unwrap();
        let c = w
            .add_channel(
                "/x",
                schema::CONDITIONED_MARKERS,
                schema::CONDITIONED_MARKERS_SCHEMA,
            )
            .unwrap();
        w.write(c, 1, b"{}").unwrap();
        let tmp = d
            .path()
            .join(format!(".out.mcap.tmp-{}", std::process::id()));
        assert!(tmp.exists());
        assert_eq!(std::fs::read(&out).unwrap(), b"old contents");
        // Dropped here without finish().
    }
    let names: Vec<_> = std::fs::read_dir(d.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names, ["out.mcap"]);
    assert_eq!(std::fs::read(&out).unwrap(), b"old contents");
    write_derived(&out, None).unwrap();
    let names: Vec<_> = std::fs::read_dir(d.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names, ["out.mcap"]);
    assert_eq!(inspect(&out).unwrap().message_count, 200);
}

/// inspect on a known file: channel counts, rates, durations and the largest gap computed
/// independently from the construction (100 Hz markers with one frame removed → largest gap
/// 0.02 s at t = 0.29 s), metadata records, layout; the table and the JSON form contain them.
#[test]
fn inspect_reports_channels_and_gaps() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join("i.mcap");
    let mut msgs = marker_msgs(100);
    msgs.remove(30);
    msgs.extend(plate_msgs(200));
    write_raw(
        &p,
        Layout {
            compression: Some(mcap::Compression::Lz4),
            ..Layout::default()
        },
        &msgs,
        &[(
            schema::SUBJECT,
            &[("mass_kg", "70"), ("stature_m", "1.8"), ("sex", "male")],
        )],
    );
    let ins = inspect(&p).unwrap();
    assert_eq!(ins.message_count, 299);
    assert!(ins.chunked && ins.has_summary && ins.has_chunk_index && ins.has_message_index);
    assert_eq!(ins.compressions, ["lz4"]);
    let m = ins.channels.iter().find(|c| c.topic == "/markers").unwrap();
    assert_eq!(
        (
            m.message_count,
            m.schema_name.as_str(),
            m.schema_encoding.as_str(),
            m.message_encoding.as_str()
        ),
        (99, schema::MARKER_FRAME, "jsonschema", "json")
    );
    assert!((m.duration_s.unwrap() - 0.99).abs() < 1e-12);
    assert!((m.mean_rate_hz.unwrap() - 98.0 / 0.99).abs() < 1e-9);
    assert!((m.largest_gap_s.unwrap() - 0.02).abs() < 1e-12);
    assert!((m.largest_gap_at_s.unwrap() - 0.29).abs() < 1e-12);
    let f = ins
        .channels
        .iter()
        .find(|c| c.topic == "/plates/FP1")
        .unwrap();
    assert!((f.mean_rate_hz.unwrap() - 200.0).abs() < 1e-9);
    assert_eq!(ins.metadata[0].name, schema::SUBJECT);
    let table = ins.to_string();
    assert!(
        table.contains("/markers")
            && table.contains("bodyload.MarkerFrame")
            && table.contains("0.0200"),
        "{table}"
    );
    assert!(table.contains("mass_kg"), "{table}");
    // Aligned: every table row is as long as its header row or shorter, columns start together.
    let lines: Vec<&str> = table.lines().collect();
    let h = lines.iter().position(|l| l.starts_with("topic")).unwrap();
    let col = lines[h].find("messages").unwrap();
    assert!(lines[h + 2][..col].ends_with(' '), "{table}");
    let json = serde_json::to_value(&ins).unwrap();
    assert_eq!(json["channels"][0]["message_count"], 99);
    println!("{table}");
}

/// Provenance: the record carries version, command line (JSON array), options (JSON object),
/// input name (no folder) and size, and no time.
#[test]
fn provenance_record() {
    let d = tempfile::tempdir().unwrap();
    let input = d.path().join("walk.mcap");
    std::fs::write(&input, vec![0u8; 1234]).unwrap();
    let p = Provenance::new(["bodyload", "process", "walk.mcap"])
        .with_input(&input)
        .unwrap()
        .option("cutoff_hz", 6.0);
    let m = p.to_metadata();
    assert_eq!(m["bodyload_version"], bodyload::VERSION);
    assert_eq!(m["command_line"], r#"["bodyload","process","walk.mcap"]"#);
    assert_eq!(m["options"], r#"{"cutoff_hz":"6"}"#);
    assert_eq!(
        (m["input_file"].as_str(), m["input_size_bytes"].as_str()),
        ("walk.mcap", "1234")
    );
    let out = d.path().join("o.mcap");
    write_derived(&out, Some(&input)).unwrap();
    let ins = inspect(&out).unwrap();
    let rec = ins
        .metadata
        .iter()
        .find(|r| r.name == schema::PROVENANCE)
        .unwrap();
    assert_eq!(rec.map["options"], r#"{"cutoff_hz":"6","rate_hz":"100"}"#);
}
