//! `diff` alignment on hand-made files whose signals are known in closed form: different
//! rate and offset, missing values, bool leaves.

use std::path::Path;

use bodyload::diff::{diff_files, DiffOptions, FieldKind};
use bodyload::io::OutputWriter;

const T0: u64 = 1_000_000_000;

/// Write one JSON channel `/test/signal` sampled at `times_s` (s after T0) with `f(t)`.
fn write(path: &Path, times_s: &[f64], f: impl Fn(usize, f64) -> serde_json::Value) {
    let mut w = OutputWriter::create(path, None).unwrap();
    let ch = w.add_channel("/test/signal", "test.Signal", "{}").unwrap();
    for (k, &t) in times_s.iter().enumerate() {
        let ns = T0 + (t * 1e9).round() as u64;
        // The signal at the instant actually stored (whole ns), so only alignment errs.
        let t = (ns - T0) as f64 * 1e-9;
        w.write(ch, ns, &serde_json::to_vec(&f(k, t)).unwrap())
            .unwrap();
    }
    w.finish().unwrap();
}

/// A at 100 Hz on [0, 1] s; B at 30 Hz starting 3 ms later. Linear interpolation is exact for
/// a linear signal (v = 2t + 1: |Δ| ≤ 1e-9, round-off only) and errs by at most h²/8·max|f''|
/// for q = t² (h = 1/30 s: ≤ 2.78e-4, and > 0 since most instants fall between samples).
/// A's instants before B's first / after B's last sample are left out and counted. A null in
/// A is skipped and counted as one-sided missing; a bool that B flips after 0.5 s counts
/// unequal instants (B's value held from its latest sample).
#[test]
fn different_rate_and_offset_interpolate_b_onto_a() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a.mcap"), dir.path().join("b.mcap"));
    let ta: Vec<f64> = (0..=100).map(|k| k as f64 * 0.01).collect();
    let tb: Vec<f64> = (0..30).map(|k| 0.003 + k as f64 / 30.0).collect();
    write(&a, &ta, |k, t| {
        let v = if k == 40 {
            serde_json::Value::Null
        } else {
            (2.0 * t + 1.0).into()
        };
        serde_json::json!({"j": {"v": v, "q": t * t, "on": true}})
    });
    write(
        &b,
        &tb,
        |_, t| serde_json::json!({"j": {"v": 2.0 * t + 1.0, "q": t * t, "on": t < 0.5}}),
    );
    let r = diff_files(&a, &b, &DiffOptions::default()).unwrap();
    let c = &r.channels[0];
    assert!(c.resampled);
    // B spans [0.003, 0.9697]: A's 0.00 and 0.97..1.00 are outside.
    let last_b = *tb.last().unwrap();
    let outside = ta.iter().filter(|&&t| t < 0.003 || t > last_b).count();
    assert_eq!(c.outside_overlap, outside);
    let get = |p: &str| r.fields.iter().find(|f| f.path == p).unwrap();
    let v = get("/test/signal.j.v");
    assert!(v.max_abs < 1e-9, "{}", v.max_abs);
    assert_eq!((v.missing, v.missing_one_side), (1, 1));
    assert_eq!(v.samples, ta.len() - outside - 1);
    assert!(!v.within_tolerance, "a one-sided null is a difference");
    let q = get("/test/signal.j.q");
    let h = 1.0 / 30.0;
    assert!(
        q.max_abs > 0.0 && q.max_abs <= h * h / 8.0 * 2.0 + 1e-12,
        "{}",
        q.max_abs
    );
    assert!(q.correlation > 0.9999);
    let on = get("/test/signal.j.on");
    assert_eq!(on.kind, FieldKind::Text);
    // A instants in the overlap whose latest B sample is at t ≥ 0.5.
    let expected = ta
        .iter()
        .filter(|&&t| (0.003..=last_b).contains(&t))
        .filter(|&&t| {
            let j = tb.iter().rposition(|&s| s <= t + 1e-12).unwrap();
            tb[j] >= 0.5
        })
        .count();
    assert_eq!(on.unequal, expected);
    // Sorted: numbers by RMS (q's interpolation error > v's round-off), text last.
    assert_eq!(r.fields[2].path, "/test/signal.j.on");
    assert!(!r.same);
    assert!(r.to_string().contains("linearly interpolated"), "{r}");
}
