//! The files bodyload writes open in the official MCAP tooling (the PyPI `mcap` package) with
//! no error and no warning: `tests/official_reader.py` reads them with CRC validation, reads
//! the summary, and cross-checks message counts against the statistics.
//!
//! Needs `python3` with `pip install mcap`; without it the test FAILS (CI installs it).

mod io_support;

use std::path::Path;
use std::process::Command;

use bodyload::io::{schema, write_recording, OutputWriter, Provenance};

fn official_reader(file: &Path) -> (bool, String) {
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/official_reader.py");
    let out = match Command::new("python3").arg(script).arg(file).output() {
        Ok(o) => o,
        Err(e) => panic!("cannot run python3 ({e}); install Python 3 and then `pip install mcap`"),
    };
    if out.status.code() == Some(2) {
        panic!(
            "the official MCAP reader is not installed: run `pip install mcap`\n{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    (out.status.success(), text)
}

/// OutputWriter and write_recording outputs pass the official reader; a file with one changed
/// byte inside a chunk does not (so the check can fail).
#[test]
fn outputs_open_in_official_reader() {
    let d = tempfile::tempdir().unwrap();
    let derived = d.path().join("derived.mcap");
    let mut w = OutputWriter::create(&derived, None).unwrap();
    let c = w
        .add_channel(
            schema::topics::CONDITIONED_WRENCHES,
            schema::CONDITIONED_WRENCHES,
            schema::CONDITIONED_WRENCHES_SCHEMA,
        )
        .unwrap();
    for k in 0..500u64 {
        let v = serde_json::json!({"FP1": {"force": {"x": 0.0, "y": k as f64, "z": 700.0},
            "moment": {"x": 0.0, "y": 0.0, "z": 0.5}}});
        w.write(c, io_support::T0 + k * 1_000_000, v.to_string().as_bytes())
            .unwrap();
    }
    w.add_provenance(&Provenance::new(["bodyload", "test"]))
        .unwrap();
    w.finish().unwrap();
    let (ok, text) = official_reader(&derived);
    assert!(ok, "{text}");
    assert!(text.contains("500 messages"), "{text}");

    let rec_path = d.path().join("recording.mcap");
    write_recording(&rec_path, &io_support::sample_recording(), &[]).unwrap();
    let (ok, text) = official_reader(&rec_path);
    assert!(ok, "{text}");
    // 50 marker frames + 3 × 100 plate samples + 50 pose frames; subject + 1 plate record.
    assert!(
        text.contains("400 messages on 4 channels, 2 metadata records"),
        "{text}"
    );

    // Negative control: flip a byte in the middle of the first chunk's compressed data.
    let mut bytes = std::fs::read(&rec_path).unwrap();
    let chunk = io_support::records(&bytes)
        .into_iter()
        .find(|r| r.1 == 0x06)
        .unwrap();
    bytes[chunk.0 + chunk.2 / 2] ^= 0x55;
    let bad = d.path().join("bad.mcap");
    std::fs::write(&bad, &bytes).unwrap();
    let (ok, text) = official_reader(&bad);
    assert!(!ok, "a corrupted file passed the official reader: {text}");
}
