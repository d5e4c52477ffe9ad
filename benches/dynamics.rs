//! Inverse dynamics of the whole-body (19-segment) model per frame, single thread, on the
//! synthetic walk (exact motion, two plate wrenches per frame).
//!
//! Baseline, same run: a straightforward version of the same recursion that allocates per
//! frame (children lists, per-segment force/moment vectors, outputs) and does its 3-vector
//! and 3×3 algebra in nalgebra's dynamic `DVector`/`DMatrix` (heap, runtime sizes), with the
//! same outputs (net torques, forces, passive split). Its results are checked against the
//! library's before timing.

use std::hint::black_box;

use bodyload::dynamics::{inverse_dynamics, DynamicsFrame, ExternalWrench, SegmentMotion};
use bodyload::kinematics::angles_from_rotation;
use bodyload::model::{
    build, parse_model, passive_torque, Model, Variant, STANDARD_MODEL, STANDARD_MODEL_ORIGIN,
};
use bodyload::synth::{walking, WalkOptions};
use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use nalgebra::{DMatrix, DVector, Rotation3, UnitQuaternion};

fn dv(v: &nalgebra::Vector3<f64>) -> DVector<f64> {
    DVector::from_column_slice(v.as_slice())
}
fn dm(m: &nalgebra::Matrix3<f64>) -> DMatrix<f64> {
    DMatrix::from_column_slice(3, 3, m.as_slice())
}
fn cross(a: &DVector<f64>, b: &DVector<f64>) -> DVector<f64> {
    DVector::from_vec(vec![
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ])
}

/// Per joint (net torque, reaction force, muscular torque per axis) — the baseline's output.
type BaselineOut = Vec<(DVector<f64>, DVector<f64>, [f64; 3])>;

/// The straightforward baseline: same physics, allocating, dynamic matrices.
fn baseline(model: &Model, motion: &[SegmentMotion], external: &[ExternalWrench]) -> BaselineOut {
    let n = model.segments.len();
    let mut children: Vec<Vec<usize>> = vec![Vec::new(); n];
    for (i, s) in model.segments.iter().enumerate() {
        if let Some(p) = s.parent {
            children[p].push(i);
        }
    }
    let g = dv(&model.gravity);
    let mut f: Vec<DVector<f64>> = vec![DVector::zeros(3); n];
    let mut tau: Vec<DVector<f64>> = vec![DVector::zeros(3); n];
    let mut centre: Vec<DVector<f64>> = vec![DVector::zeros(3); n];
    for i in (1..n).rev() {
        let seg = &model.segments[i];
        let m = &motion[i];
        let t = dm(&m.rotation);
        let r = &t * dv(&seg.com);
        let (w, a) = (dv(&m.omega), dv(&m.alpha));
        let c = dv(&m.origin) + &r;
        let a_c = dv(&m.origin_acc) + cross(&a, &r) + cross(&w, &cross(&w, &r));
        let joint = &model.joints[seg.joint.unwrap()];
        let rj = dv(&m.origin) + &t * dv(&joint.in_child);
        let mut fi = (&a_c - &g) * seg.mass;
        let inertia = &t * dm(&seg.inertia) * t.transpose();
        let mut ti = &inertia * &a + cross(&w, &(&inertia * &w));
        for &k in &children[i] {
            fi += &f[k];
            ti += &tau[k] + cross(&(&centre[k] - &c), &f[k]);
        }
        for e in external.iter().filter(|e| e.segment == i) {
            fi -= dv(&e.force);
            ti -= cross(&(dv(&e.point) - &c), &dv(&e.force)) + dv(&e.moment);
        }
        ti -= cross(&(&rj - &c), &fi);
        f[i] = fi;
        tau[i] = ti;
        centre[i] = rj;
    }
    model
        .joints
        .iter()
        .map(|j| {
            let tp = dm(&motion[j.parent].rotation);
            let local = tp.transpose() * &tau[j.child];
            let rel = tp.transpose()
                * dm(&motion[j.child].rotation)
                * dm(&j.rest.to_rotation_matrix().into_inner()).transpose();
            let rel3 = nalgebra::Matrix3::from_iterator(rel.iter().copied());
            let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(rel3));
            let ang = angles_from_rotation(&q);
            let w_rel = tp.transpose() * (dv(&motion[j.child].omega) - dv(&motion[j.parent].omega));
            let w3 = nalgebra::Vector3::new(w_rel[0], w_rel[1], w_rel[2]);
            let rates = bodyload::dynamics::cardan_rates(&ang, &w3);
            let axes = [local[1], local[0], local[2]];
            let mut musc = axes;
            for k in 0..3 {
                if let Some(el) = &j.passive[k] {
                    musc[k] -= passive_torque(el, ang[k], rates[k]);
                }
            }
            (tau[j.child].clone(), f[j.child].clone(), musc)
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let data = parse_model(STANDARD_MODEL, STANDARD_MODEL_ORIGIN).expect("standard model");
    let opts = WalkOptions {
        duration: 1.0,
        ..WalkOptions::default()
    };
    let model = build(&data, &opts.subject, &Variant::default()).expect("whole-body model");
    let truth = walking(&model, &opts).expect("walk");
    let frames = truth.n_frames();
    let mut out = DynamicsFrame::new(&model).expect("workspace");

    // The baseline computes the same thing.
    for f in 0..frames {
        let (m, e) = truth.frame(f);
        inverse_dynamics(&model, m, e, &mut out).expect("id");
        for (j, (t, force, musc)) in baseline(&model, m, e).iter().enumerate() {
            let jl = &out.joints[j];
            assert!((t - dv(&jl.torque)).norm() < 1e-9 && (force - dv(&jl.force)).norm() < 1e-9);
            assert!((0..3).all(|k| (musc[k] - jl.muscular[k]).abs() < 1e-9 * (1.0 + musc[k].abs())));
        }
    }

    let mut group = c.benchmark_group("inverse_dynamics_whole_body");
    group.throughput(Throughput::Elements(1));
    let mut f = 0;
    group.bench_function("library (preallocated, fixed-size)", |b| {
        b.iter(|| {
            let (m, e) = truth.frame(f);
            f = (f + 1) % frames;
            inverse_dynamics(&model, black_box(m), black_box(e), &mut out).expect("id");
            black_box(&out.residual);
        })
    });
    let mut fast = DynamicsFrame::new(&model).expect("workspace");
    fast.all_angles = false;
    let mut f = 0;
    group.bench_function(
        "library, angles only where passive elements need them",
        |b| {
            b.iter(|| {
                let (m, e) = truth.frame(f);
                f = (f + 1) % frames;
                inverse_dynamics(&model, black_box(m), black_box(e), &mut fast).expect("id");
                black_box(&fast.residual);
            })
        },
    );
    let mut f = 0;
    group.bench_function("baseline (allocating, DMatrix)", |b| {
        b.iter(|| {
            let (m, e) = truth.frame(f);
            f = (f + 1) % frames;
            black_box(baseline(&model, black_box(m), black_box(e)));
        })
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
