//! The whole per-frame fold — inverse dynamics (Eq. 1–3), muscle geometry (Eq. 4–6),
//! recruitment of every chain group (Eq. 21–25), muscle state (Eq. 17–20) and energy
//! (Eq. 26–30) — on the exact synthetic walk (2.3 s at 100 Hz), single thread, whole-body and
//! `gait` variants. Throughput is in frames ("elements") per second. Baseline in the same run:
//! the inverse dynamics alone over the same frames, so the ratio fold / dynamics can be
//! compared across machines. Each fold iteration starts from a fresh stage (its first frame
//! includes the isometric initial state).

use bodyload::dynamics::{inverse_dynamics, DynamicsFrame, ExternalWrench, SegmentMotion};
use bodyload::model::{build, parse_model, Model, Variant, STANDARD_MODEL, STANDARD_MODEL_ORIGIN};
use bodyload::synth::{merged_joints, variant_frame, walking, WalkOptions};
use bodyload::tension::{TensionOptions, TensionStage};
use criterion::{criterion_group, criterion_main, BatchSize, Criterion, Throughput};
use nalgebra::{Isometry3, Rotation3, Translation3, UnitQuaternion};
use std::time::Instant;

struct Frames {
    model: Model,
    times: Vec<f64>,
    motion: Vec<Vec<SegmentMotion>>,
    external: Vec<Vec<ExternalWrench>>,
    poses: Vec<Vec<Isometry3<f64>>>,
}

fn model(variant: &str) -> Model {
    let data = parse_model(STANDARD_MODEL, STANDARD_MODEL_ORIGIN).expect("model");
    build(
        &data,
        &WalkOptions::default().subject,
        &variant.parse::<Variant>().expect("variant"),
    )
    .expect("build")
}

fn frames(variant: &str) -> Frames {
    let whole = model("whole-body");
    let v = model(variant);
    let o = WalkOptions {
        duration: 2.3,
        rate: 100.0,
        plate_rate: 500.0,
        fixed_joints: merged_joints(&v, &whole),
        ..WalkOptions::default()
    };
    let truth = walking(&whole, &o).expect("walk");
    let (mut motion, mut external, mut poses) = (Vec::new(), Vec::new(), Vec::new());
    for k in 0..truth.n_frames() {
        let (m, e) = truth.frame(k);
        let (mut mo, mut ex) = (Vec::new(), Vec::new());
        variant_frame(&v, &whole, m, e, &mut mo, &mut ex).expect("variant frame");
        poses.push(
            mo.iter()
                .map(|s| {
                    Isometry3::from_parts(
                        Translation3::from(s.origin),
                        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(
                            s.rotation,
                        )),
                    )
                })
                .collect(),
        );
        motion.push(mo);
        external.push(ex);
    }
    Frames {
        model: v,
        times: truth.times,
        motion,
        external,
        poses,
    }
}

fn bench(c: &mut Criterion) {
    let mass = WalkOptions::default().subject.mass;
    let mut rates = Vec::new();
    for variant in ["whole-body", "gait"] {
        let f = frames(variant);
        let n = f.times.len();
        let mut g = c.benchmark_group(format!("fold {variant}"));
        g.sample_size(10);
        g.throughput(Throughput::Elements(n as u64));
        let mut dynf = DynamicsFrame::new(&f.model).expect("dynamics");
        g.bench_function("dynamics only", |b| {
            b.iter(|| {
                for k in 0..n {
                    inverse_dynamics(&f.model, &f.motion[k], &f.external[k], &mut dynf)
                        .expect("dynamics");
                }
            })
        });
        let stage0 = TensionStage::new(&f.model, mass, &TensionOptions::default()).expect("stage");
        let name = format!(
            "dynamics + geometry + recruitment + state + energy ({} muscles, {} groups)",
            f.model.muscles.len(),
            stage0.groups().len()
        );
        g.bench_function(&name, |b| {
            b.iter_batched(
                || stage0.clone(),
                |mut stage| {
                    for k in 0..n {
                        inverse_dynamics(&f.model, &f.motion[k], &f.external[k], &mut dynf)
                            .expect("dynamics");
                        stage.step(f.times[k], &f.poses[k], &dynf).expect("step");
                    }
                    stage
                },
                BatchSize::LargeInput,
            )
        });
        g.finish();
        // One more pass outside criterion, for the solver counters and the same-run figure.
        let mut stage = stage0.clone();
        let t0 = Instant::now();
        for k in 0..n {
            inverse_dynamics(&f.model, &f.motion[k], &f.external[k], &mut dynf).expect("dynamics");
            stage.step(f.times[k], &f.poses[k], &dynf).expect("step");
        }
        let fps = n as f64 / t0.elapsed().as_secs_f64();
        rates.push((variant, fps));
        println!("{variant}: {fps:.0} frames/s (one pass, wall clock)");
        for gs in stage.summary().groups {
            println!(
                "  {}: {:.1} iterations/frame, {} hand-overs to the SQP, {} frames with reserves, {} failures",
                gs.group, gs.mean_iterations, gs.handovers, gs.frames_with_reserve, gs.failures
            );
        }
    }
    if let [(_, whole), (_, gait)] = rates[..] {
        println!("same run: gait / whole-body = {:.2}", gait / whole);
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
