//! Muscle geometry per frame (Eq. 4–6): all muscles of the whole-body model, lengths and lever
//! arms, single thread. Baseline in the same run: forward kinematics of the same posture (the
//! step that produces the poses), so the figure can be compared across machines.

use bodyload::geometry::MuscleGeometry;
use bodyload::kinematics::{forward_kinematics, rotation_from_angles};
use bodyload::model::{build, parse_model, Variant, STANDARD_MODEL, STANDARD_MODEL_ORIGIN};
use bodyload::recording::{Sex, Subject};
use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::UnitQuaternion;

fn bench(c: &mut Criterion) {
    let data = parse_model(STANDARD_MODEL, STANDARD_MODEL_ORIGIN).expect("model");
    let subject = Subject {
        stature: 1.75,
        mass: 70.0,
        sex: Sex::Male,
    };
    let model = build(&data, &subject, &Variant::default()).expect("build");
    let q: Vec<UnitQuaternion<f64>> = (0..model.joints.len())
        .map(|j| rotation_from_angles([0.2 * (j as f64).sin(), 0.1, -0.1]))
        .collect();
    let poses = forward_kinematics(&model, &model.standing_root, &q);
    let geo = MuscleGeometry::new(&model);
    let mut frame = geo.frame();
    c.bench_function("baseline: forward kinematics (19 segments)", |b| {
        b.iter(|| forward_kinematics(&model, &model.standing_root, std::hint::black_box(&q)))
    });
    let name = format!(
        "geometry: {} muscles, lengths + lever arms",
        model.muscles.len()
    );
    c.bench_function(&name, |b| {
        b.iter(|| {
            geo.compute(std::hint::black_box(&poses), &mut frame)
                .expect("geometry")
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
