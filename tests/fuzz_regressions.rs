//! Inputs that crashed a fuzz target (`make fuzz`, targets under fuzz/), kept so the fix stays:
//! each goes through the same call as its target and must give an orderly `Result` — never a
//! panic (integer overflow, out-of-range slice) — and a malformed file must be an error.

use std::path::{Path, PathBuf};

fn inputs(target: &str) -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fuzz_regressions")
        .join(target);
    let mut v: Vec<PathBuf> = std::fs::read_dir(&dir)
        .map(|d| d.filter_map(|e| e.ok().map(|e| e.path())).collect())
        .unwrap_or_default();
    v.sort();
    v
}

/// The same scratch-file route as the fuzz targets (the importers take paths and dispatch on
/// the extension).
fn with_ext(dir: &Path, src: &Path, ext: &str) -> PathBuf {
    let p = dir.join(format!(
        "{}.{ext}",
        src.file_name().unwrap().to_string_lossy()
    ));
    std::fs::copy(src, &p).unwrap();
    p
}

/// C3D: a parameter section whose dimensions multiply past usize (255 dimensions of 255)
/// overflowed in the parameter parser; now an error naming the parameter. A second file
/// (`crash-ce9e…`) overflowed the same way inside `c3dio`, on a record our parser never
/// reaches because `c3dio` walks the section differently (unsigned next offsets, section taken
/// from block 2); the importer now walks it as `c3dio` does first.
#[test]
fn c3d_import_regressions() {
    let d = tempfile::tempdir().unwrap();
    let files = inputs("c3d_import");
    assert!(!files.is_empty(), "the kept crash inputs are missing");
    for f in files {
        let p = with_ext(d.path(), &f, "c3d");
        let r = bodyload::import::import_any(&[p], &Default::default());
        assert!(r.is_err(), "{}: a garbled C3D imported", f.display());
    }
}

/// Every other target's kept inputs (none yet: the other targets found no crash in their
/// runs, see fuzz/run.sh) go through their calls without panicking.
#[test]
fn other_targets_regressions() {
    let d = tempfile::tempdir().unwrap();
    for f in inputs("mcap_read") {
        let p = with_ext(d.path(), &f, "mcap");
        if let Ok(rec) = bodyload::io::read_recording(&p, &Default::default()) {
            let _ = bodyload::condition::condition(&rec, &Default::default());
        }
        let _ = bodyload::io::inspect(&p);
    }
    for (target, ext) in [("trc_import", "trc"), ("ros_bag", "bag")] {
        for f in inputs(target) {
            let p = with_ext(d.path(), &f, ext);
            match ext {
                "bag" => drop(bodyload::io::ros::read_bag(&p, &Default::default())),
                _ => drop(bodyload::import::import_any(&[p], &Default::default())),
            }
        }
    }
    for f in inputs("model_parse") {
        if let Ok(text) = std::fs::read_to_string(&f) {
            let _ = bodyload::model::parse_model(&text, "regression");
        }
    }
}
