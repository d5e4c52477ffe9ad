//! `bodyload inspect` on an output (issue 7, item 6): the provenance (version, variant, model
//! hash, options) is shown, and the per-field min/max/mean of the derived channels agree with
//! an independent computation over the same file's series (`io::read_series`) — exact, since
//! both see the same f64 values — with min ≤ mean ≤ max.

use std::path::PathBuf;

use bodyload::pipeline::{process, NoProgress, ProcessOptions};

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

#[test]
fn inspect_shows_provenance_and_derived_summary() {
    let input = PathBuf::from(format!("{ROOT}/fixtures/walking.mcap"));
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("out.mcap");
    let opts = ProcessOptions {
        variant: "gait".into(),
        scene: false,
        ..Default::default()
    };
    process(&input, &out, &opts, &[], &NoProgress).expect("processes");
    let ins = bodyload::io::inspect(&out).expect("inspects");
    let p = ins.provenance.as_ref().expect("provenance");
    assert_eq!(p.bodyload_version.as_deref(), Some(bodyload::VERSION));
    assert_eq!(p.model_variant.as_deref(), Some("gait"));
    assert_eq!(p.model_hash.as_ref().map(|h| h.len()), Some(64));
    assert_eq!(
        p.options.get("variant").map(String::as_str),
        Some("\"gait\"")
    );

    let series = bodyload::io::read_series(&out, &|t| t == "/joint/torque").expect("series");
    let ch = &series.channels["/joint/torque"];
    let torque = ins
        .derived
        .iter()
        .find(|d| d.topic == "/joint/torque")
        .expect("torque summary");
    assert_eq!(torque.fields.len(), ch.numbers.len());
    for (name, values) in &ch.numbers {
        let s = torque
            .fields
            .iter()
            .find(|f| &f.field == name)
            .expect("field");
        let v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
        assert_eq!(s.count as usize, v.len());
        assert_eq!(s.min, v.iter().copied().fold(f64::INFINITY, f64::min));
        assert_eq!(s.max, v.iter().copied().fold(f64::NEG_INFINITY, f64::max));
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        assert!((s.mean - mean).abs() <= 1e-12 * mean.abs().max(1.0));
        assert!(s.min <= s.mean && s.mean <= s.max);
    }
    // Input-schema channels are not "derived"; the text and JSON forms both carry it all.
    assert!(ins
        .derived
        .iter()
        .all(|d| !d.topic.starts_with("/segments")));
    let text = ins.to_string();
    assert!(text.contains("provenance:  bodyload") && text.contains("variant gait"));
    assert!(text.contains("derived values") && text.contains("/joint/torque ("));
    let json = serde_json::to_value(&ins).expect("json");
    assert!(json["derived"].as_array().is_some_and(|a| !a.is_empty()));
    assert_eq!(json["provenance"]["model_variant"], "gait");
}
