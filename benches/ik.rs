//! Global inverse kinematics of the whole-body model (issue 4, performance): the synthetic
//! walk with 2 mm noise, one frame after another on one thread, with 58 markers (the issue's
//! 40–60: the synth protocol without its 10 hand markers and without the 20 extra leg,
//! pelvis, arm and foot markers; the hands are then held by the prior) and with the full
//! 88-marker synth protocol.
//!
//! Measured: the 101 frames of a 1 s walk — frames/s = 101 / time — solved (1) warm-started
//! from the previous frame (the default), (2) warm-started from the constant-velocity
//! prediction of the two previous frames where it fits a segment better (`predict`), and
//! the same-run baseline (3) cold (every frame from the standing posture with the root fitted
//! to its markers), which is what a solver without a warm start pays. The mean Gauss–Newton iterations per frame are printed (all
//! frames, and the warm frames after the first).

use bodyload::kinematics::ik::{IkOptions, IkSolver};
use bodyload::kinematics::protocol::{synth_protocol, SYNTH_58_DROPPED};
use bodyload::model::{build, parse_model, STANDARD_MODEL, STANDARD_MODEL_ORIGIN};
use bodyload::synth::markers::walking_marker_track;
use bodyload::synth::{walking, WalkOptions};
use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::Vector3;

fn bench(c: &mut Criterion) {
    let opts = WalkOptions {
        duration: 1.0,
        ..WalkOptions::default()
    };
    let data = parse_model(STANDARD_MODEL, STANDARD_MODEL_ORIGIN).expect("model");
    let model = build(&data, &opts.subject, &"whole-body".parse().expect("v")).expect("build");
    let full = synth_protocol()
        .expect("protocol")
        .bind(&model)
        .expect("bind");
    let set = full.without_sided(&SYNTH_58_DROPPED);
    assert!((40..=60).contains(&set.len()), "{} markers", set.len());
    let truth = walking(&model, &opts).expect("walk");
    let track = walking_marker_track(&set, &truth, 0.002, 5).expect("markers");
    let nm = track.n_markers();
    let frames: Vec<Vec<Vector3<f64>>> = (0..track.n_frames())
        .map(|f| track.positions[f * nm..(f + 1) * nm].to_vec())
        .collect();
    let track = walking_marker_track(&full, &truth, 0.002, 5).expect("markers");
    let nm = track.n_markers();
    let frames_full: Vec<Vec<Vector3<f64>>> = (0..track.n_frames())
        .map(|f| track.positions[f * nm..(f + 1) * nm].to_vec())
        .collect();
    let mut group = c.benchmark_group("ik");
    group.sample_size(10);
    let modes = [
        ("previous-frame warm start", true, false),
        ("predicted warm start", true, true),
        ("baseline: cold start", false, false),
    ];
    for (set, frames) in [(&set, &frames), (&full, &frames_full)] {
        for (label, warm, predict) in modes {
            let ik = IkOptions {
                warm_start: warm,
                predict,
                ..IkOptions::default()
            };
            let name = format!("{label}, {} markers, {} frames", set.len(), frames.len());
            group.bench_function(&name, |b| {
                b.iter(|| {
                    let mut s = IkSolver::new(&model, set, ik.clone()).expect("solver");
                    let mut iterations = 0;
                    for y in frames {
                        iterations += s.solve(std::hint::black_box(y)).expect("solve").iterations;
                    }
                    iterations
                })
            });
            let mut s = IkSolver::new(&model, set, ik.clone()).expect("solver");
            let it: Vec<usize> = frames
                .iter()
                .map(|y| s.solve(y).expect("solve").iterations)
                .collect();
            let mean = |x: &[usize]| x.iter().sum::<usize>() as f64 / x.len() as f64;
            println!(
                "{name}: {:.2} iterations/frame ({:.2} after the first frame)",
                mean(&it),
                mean(&it[1..])
            );
        }
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
