//! `bodyload synth --treadmill`: the walk seen from a frame moving with the walker.

use bodyload::diff::{diff_files, DiffOptions};
use bodyload::io::write_recording_with_metadata;
use bodyload::pipeline::{process, synth_recording, NoProgress, ProcessOptions};
use bodyload::synth::{on_treadmill, WalkOptions};

/// Galilean invariance: moving every position back by v·t changes no acceleration, and the
/// plate moments are moved with their points of application, so the inverse dynamics of the
/// treadmill walk equals the over-ground one — joint torques and forces to round-off (1e-6
/// absolute on values of 10–1000; the positions differ by up to v·t = 2.6 m, so round-off in
/// them reaches the torques) — while the walker's pelvis stays within 0.5 m of where it
/// started. Compared without the low-pass filter: filtering does not commute with the
/// time-growing moment shift (filt(t·F) ≠ t·filt(F) at impacts: ≈ 3 N·m at 6 Hz), while
/// differences of the ramp are exact. (Muscle tensions are left out: on frames where reserves carry a degree of freedom
/// the recruitment optimum is flat to ~1e-2 in q, so round-off moves them within the solver's
/// tolerance; see tests/tension_fastpath.rs.)
#[test]
fn treadmill_walk_has_the_over_ground_dynamics() {
    let dir = tempfile::tempdir().unwrap();
    let ground = synth_recording("walking", 2.0, 100.0, 1, 0.0, false).unwrap();
    let mut belt = ground.clone();
    on_treadmill(&mut belt, WalkOptions::default().speed).unwrap();
    let poses = belt.poses.as_ref().unwrap();
    let n = poses.segments.len();
    let pelvis = poses.segments.iter().position(|s| s == "pelvis").unwrap();
    let x0 = poses.origins[pelvis].x;
    let drift = (0..poses.times.len())
        .map(|k| (poses.origins[k * n + pelvis].x - x0).abs())
        .fold(0.0, f64::max);
    assert!(drift < 0.5, "pelvis moves {drift} m on the treadmill");

    let (a, b) = (dir.path().join("ground.mcap"), dir.path().join("belt.mcap"));
    write_recording_with_metadata(&a, &ground).unwrap();
    write_recording_with_metadata(&b, &belt).unwrap();
    let opts = ProcessOptions {
        scene: false,
        recruitment: false,
        condition: bodyload::condition::ConditionOptions {
            filter: false,
            ..Default::default()
        },
        ..ProcessOptions::default()
    };
    let (oa, ob) = (dir.path().join("a.out.mcap"), dir.path().join("b.out.mcap"));
    process(&a, &oa, &opts, &[], &NoProgress).unwrap();
    process(&b, &ob, &opts, &[], &NoProgress).unwrap();
    let d = DiffOptions {
        tolerance: 1e-6,
        topics: vec!["/joint/torque".into(), "/joint/force".into()],
        ..DiffOptions::default()
    };
    let r = diff_files(&oa, &ob, &d).unwrap();
    assert!(r.fields.len() > 100, "{} fields compared", r.fields.len());
    assert!(r.same, "{r}");
}
