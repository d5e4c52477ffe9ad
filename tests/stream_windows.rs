//! Windowed processing (issue 8, item 1): `process` conditions and folds the recording window
//! by window on one global clock. Identity checked here: the outputs of small windows (0.5–0.7
//! s, so window edges fall inside marker gaps, plate impacts and steps) equal those of one
//! window covering the file, channel by channel, every numeric field within 1e-9 of that
//! field's peak over the channel; and a windowed run is byte-for-byte deterministic.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use bodyload::io::write_recording_with_metadata;
use bodyload::pipeline::{process, synth_marker_walk, synth_recording, NoProgress, ProcessOptions};
use serde_json::Value;

/// Messages of every JSON channel: topic → [(log time, payload)] in file order per topic.
fn json_channels(path: &Path) -> BTreeMap<String, Vec<(u64, Value)>> {
    let bytes = std::fs::read(path).unwrap();
    let mut out: BTreeMap<String, Vec<(u64, Value)>> = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        if m.channel.message_encoding != "json" {
            continue;
        }
        let v: Value = serde_json::from_slice(&m.data).unwrap();
        out.entry(m.channel.topic.clone())
            .or_default()
            .push((m.log_time, v));
    }
    for v in out.values_mut() {
        v.sort_by_key(|(t, _)| *t);
    }
    out
}

/// Every leaf of a JSON value with its path.
fn leaves<'a>(prefix: String, v: &'a Value, out: &mut Vec<(String, &'a Value)>) {
    match v {
        Value::Object(m) => {
            for (k, x) in m {
                leaves(format!("{prefix}.{k}"), x, out);
            }
        }
        Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                leaves(format!("{prefix}[{i}]"), x, out);
            }
        }
        other => out.push((prefix, other)),
    }
}

/// The largest difference between two outputs over all JSON channels, relative to each
/// field's peak |value| over its channel (at least 1e-6), with the number of numeric values
/// compared and how many differ at all; panics on any structural difference (topics,
/// message counts and times, non-numeric leaves).
fn worst_relative_difference(a: &Path, b: &Path, skip: &[&str]) -> (f64, String, usize, usize) {
    let (ca, cb) = (json_channels(a), json_channels(b));
    assert_eq!(
        ca.keys().collect::<Vec<_>>(),
        cb.keys().collect::<Vec<_>>(),
        "topics differ"
    );
    let mut worst = (0.0f64, String::new());
    let (mut compared, mut differing) = (0usize, 0usize);
    for (topic, ma) in &ca {
        let mb = &cb[topic];
        let mut topic_worst = 0.0f64;
        assert_eq!(ma.len(), mb.len(), "{topic}: message counts differ");
        let mut peak: BTreeMap<String, f64> = BTreeMap::new();
        let mut pairs = Vec::new();
        for ((ta, va), (tb, vb)) in ma.iter().zip(mb) {
            assert_eq!(ta, tb, "{topic}: log times differ");
            let (mut la, mut lb) = (Vec::new(), Vec::new());
            leaves(String::new(), va, &mut la);
            leaves(String::new(), vb, &mut lb);
            assert_eq!(la.len(), lb.len(), "{topic} at {ta}: fields differ");
            for ((pa, xa), (pb, xb)) in la.into_iter().zip(lb) {
                assert_eq!(pa, pb, "{topic} at {ta}");
                match (xa.as_f64(), xb.as_f64()) {
                    (Some(x), Some(y)) => {
                        let p = peak.entry(pa.clone()).or_default();
                        *p = p.max(y.abs());
                        pairs.push((pa, x, y));
                    }
                    _ => assert_eq!(xa, xb, "{topic}{pa} at {ta}"),
                }
            }
        }
        for (path, x, y) in pairs {
            // Fields that are zero up to round-off (a plate's centre of pressure height,
            // the z of a planar quantity) are compared against a floor of 1e-6 instead.
            let d = (x - y).abs() / peak[&path].max(1e-6);
            if skip.iter().any(|s| format!("{topic}{path}").starts_with(s)) {
                continue;
            }
            compared += 1;
            differing += usize::from(x != y);
            topic_worst = topic_worst.max(d);
            if d > worst.0 {
                worst = (d, format!("{topic}{path}"));
            }
        }
        eprintln!("  {topic}: worst relative difference {topic_worst:.3e}");
    }
    (worst.0, worst.1, compared, differing)
}

fn run(input: &Path, out: &Path, opts: &ProcessOptions) {
    process(input, out, opts, &["bodyload".into()], &NoProgress).unwrap();
}

/// Process `input` in `window`-second windows and as one window; compare.
fn compare(
    input: &Path,
    dir: &Path,
    opts: ProcessOptions,
    window: f64,
    label: &str,
    skip: &[&str],
    tol: f64,
) {
    let (small, whole) = (dir.join("small.mcap"), dir.join("whole.mcap"));
    run(
        input,
        &small,
        &ProcessOptions {
            window,
            ..opts.clone()
        },
    );
    run(
        input,
        &whole,
        &ProcessOptions {
            window: 1e6,
            ..opts
        },
    );
    let (d, at, n, differ) = worst_relative_difference(&small, &whole, skip);
    eprintln!(
        "{label}: windows of {window} s vs one window: {n} values, {differ} differ, worst \
         relative difference {d:.3e} ({at})"
    );
    assert!(n > 1000, "{label}: only {n} values compared");
    assert!(d <= tol, "{label}: {d:e} at {at}");
}

/// The default options without the muscle stage, which `recruitment_windowed_equals_whole`
/// checks on its own (its outputs are solver results, not an identity to round-off).
fn no_muscles() -> ProcessOptions {
    ProcessOptions {
        recruitment: false,
        ..Default::default()
    }
}

fn synth(dir: &Path, motion: &str, seconds: f64) -> PathBuf {
    let p = dir.join(format!("{motion}.mcap"));
    write_recording_with_metadata(
        &p,
        &synth_recording(motion, seconds, 100.0, 1, 0.0, true).unwrap(),
    )
    .unwrap();
    p
}

#[test]
fn synthetic_walk_with_poses_windowed_equals_whole() {
    // Identity (see the file docs): the walking synthetic (segment poses, two 1 kHz plates
    // with heel-strike impacts), inverse dynamics, geometry and the scene; 0.7 s windows.
    let d = tempfile::tempdir().unwrap();
    let input = synth(d.path(), "walking", 4.0);
    // Without the muscle stage (its own test is `recruitment_windowed_equals_whole`).
    let opts = ProcessOptions {
        geometry: true,
        recruitment: false,
        ..Default::default()
    };
    compare(&input, d.path(), opts, 0.7, "walk", &[], 1e-9);
}

#[test]
fn markers_and_plates_windowed_equal_whole() {
    // Identity: the analytic synthetic (markers with deliberate gaps, some filled, one too
    // long; plates), conditioned only; 0.5 s windows, so edges fall inside the gaps.
    let d = tempfile::tempdir().unwrap();
    let input = synth(d.path(), "analytic", 6.0);
    compare(&input, d.path(), no_muscles(), 0.5, "analytic", &[], 1e-9);
}

#[test]
fn markers_to_ik_windowed_equals_whole() {
    // Identity: a marker session (the synthetic walk's markers with 1 mm noise, plates, no
    // poses) → calibration on the first 0.5 s → inverse kinematics window by window → fitted
    // poses conditioned → dynamics, in 0.7 s windows vs one window. The inverse kinematics
    // solves each marker sample once, in order, with its warm start carried across windows,
    // so `/quality/kinematics` (its direct output: RMS, worst marker, iterations, every
    // marker's error) is identical, message for message; every other channel agrees within
    // 1e-9 of its peak (measured ~1e-12: the pose filters' round-off, as for recorded poses).
    // Marker gaps straddle window edges (0.7, 1.4, 2.1, 2.8 s): 0.08 s ones are filled, 0.3 s
    // ones stay missing, a marker missing in one frame drops out of that frame's fit.
    let d = tempfile::tempdir().unwrap();
    let mut rec = synth_marker_walk(4.0, 100.0, 7, 1e-3).unwrap();
    let m = rec.markers.as_mut().unwrap();
    let n = m.names.len();
    for (marker, from, to) in [
        (3, 0.66, 0.74),
        (10, 1.25, 1.55),
        (20, 2.05, 2.13),
        (40, 2.6, 2.9),
        (60, 1.4, 1.4),
    ] {
        for (f, &t) in m.times.iter().enumerate() {
            if t >= from - 1e-9 && t <= to + 1e-9 {
                m.positions[f * n + marker] = nalgebra::Vector3::repeat(f64::NAN);
            }
        }
    }
    let input = d.path().join("markers.mcap");
    write_recording_with_metadata(&input, &rec).unwrap();
    compare(
        &input,
        d.path(),
        no_muscles(),
        0.7,
        "marker walk",
        &[],
        1e-9,
    );
    let (small, whole) = (
        json_channels(&d.path().join("small.mcap")),
        json_channels(&d.path().join("whole.mcap")),
    );
    let q = "/quality/kinematics";
    assert_eq!(small[q].len(), 401, "one quality message per marker sample");
    assert!(
        small[q] == whole[q],
        "{q} differs between windowed and whole"
    );
    // The fit did work: sub-millimetre RMS on the noisy markers, more than one iteration.
    let rms = small[q][200].1["fit"]["rms"].as_f64().unwrap();
    let iterations = small[q][200].1["fit"]["iterations"].as_f64().unwrap();
    assert!(
        rms > 1e-4 && rms < 3e-3 && iterations >= 1.0,
        "{rms} {iterations}"
    );
}

#[test]
fn recruitment_windowed_equals_whole() {
    // With the muscle stage on (its state, warm starts and cumulative energy carried across
    // windows): 4.5 s of the synthetic walk in 0.6 s windows (shorter recordings fit in one
    // window's 1.3 s overlap, set by the 1 kHz plates' filter, and would prove nothing).
    // Identity to 1e-9 for every channel the muscle stage does not produce (its inputs:
    // conditioning, angles, inverse dynamics). The muscle channels are solver outputs: the
    // windowed inputs differ from the whole pass by ~1e-12 (round-off), which changes the
    // recruitment's iteration counts and lands on another point within its tolerance of a
    // flat optimum — measured 2.6e-2 of peak tension, 3.0e-2 activation, 3.9e-4 cumulative
    // energy, 5.0e-5 recruited torque. Those are checked at 5e-2 (a windowing error, a lost
    // state or energy carried wrongly, gives O(1)).
    let d = tempfile::tempdir().unwrap();
    let input = synth(d.path(), "walking", 4.5);
    let opts = ProcessOptions {
        recruitment: true,
        ..Default::default()
    };
    let muscle = [
        "/muscle/",
        "/energy/",
        "/joint/recruited_torque",
        "/quality/recruitment",
    ];
    compare(
        &input,
        d.path(),
        opts.clone(),
        0.6,
        "recruitment (inputs)",
        &muscle,
        1e-9,
    );
    let (small, whole) = (d.path().join("small.mcap"), d.path().join("whole.mcap"));
    let (dm, at, _, _) = worst_relative_difference(
        &small,
        &whole,
        &[
            "/quality/recruitment.left_leg.iterations",
            "/quality/recruitment",
        ],
    );
    eprintln!("recruitment (muscle channels): worst relative difference {dm:.3e} ({at})");
    assert!(dm <= 5e-2, "recruitment: {dm:e} at {at}");
}

#[test]
fn windowed_output_is_deterministic() {
    // Determinism: the same input and options (0.7 s windows) give byte-identical files.
    let d = tempfile::tempdir().unwrap();
    let input = synth(d.path(), "walking", 3.0);
    let opts = ProcessOptions {
        window: 0.7,
        ..Default::default()
    };
    let (a, b) = (d.path().join("a.mcap"), d.path().join("b.mcap"));
    run(&input, &a, &opts);
    run(&input, &b, &opts);
    assert!(std::fs::read(&a).unwrap() == std::fs::read(&b).unwrap());
}

/// Rewrite an MCAP without chunks, summary or indexes (a streamed recording), metadata kept.
fn unindexed_copy(input: &Path, output: &Path) {
    let bytes = std::fs::read(input).unwrap();
    let opts = mcap::WriteOptions::new()
        .use_chunks(false)
        .emit_summary_records(false)
        .emit_summary_offsets(false)
        .emit_message_indexes(false)
        .emit_chunk_indexes(false)
        .emit_statistics(false)
        .emit_metadata_indexes(false);
    let mut w = opts
        .create(std::io::BufWriter::new(
            std::fs::File::create(output).unwrap(),
        ))
        .unwrap();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        w.write(&m.unwrap()).unwrap();
    }
    for (name, kv) in bodyload::io::read_metadata(input).unwrap() {
        w.write_metadata(&mcap::records::Metadata { name, metadata: kv })
            .unwrap();
    }
    w.finish().unwrap();
}

#[test]
fn unindexed_recording_streams_to_the_same_result() {
    // Identity: the same messages in a chunked, indexed file and in an unchunked file without
    // summary or indexes are read by the same windowed reader (block map from the scan, not
    // the index), so the outputs agree exactly (0 difference) in 0.7 s windows.
    let d = tempfile::tempdir().unwrap();
    let input = synth(d.path(), "walking", 3.0);
    let flat = d.path().join("flat.mcap");
    unindexed_copy(&input, &flat);
    let opts = ProcessOptions {
        window: 0.7,
        ..Default::default()
    };
    let (a, b) = (d.path().join("a.mcap"), d.path().join("b.mcap"));
    run(&input, &a, &opts);
    run(&flat, &b, &opts);
    let (diff, at, n, _) = worst_relative_difference(&a, &b, &[]);
    assert!(n > 1000);
    assert_eq!(diff, 0.0, "{at}");
}
