//! Reconstruction throughput (issue 9): marker-instants per second from three cameras,
//! linear triangulation only vs linear + Gauss–Newton refinement (the default), same run.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use nalgebra::Vector3;

use bodyload::cameras::{reconstruct, ReconstructOptions};
use bodyload::synth::cameras::{observe, virtual_cameras, CameraSynthOptions};
use bodyload::synth::{analytic_marker, MARKER_NAMES};

const FRAMES: usize = 500;

fn bench(c: &mut Criterion) {
    let cams = virtual_cameras(
        3,
        Vector3::new(0.5, 0.2, 1.0),
        Vector3::new(1.5, 0.8, 1.0),
        1000.0,
    )
    .expect("cameras");
    let names: Vec<String> = MARKER_NAMES.iter().map(|s| s.to_string()).collect();
    let times: Vec<f64> = (0..FRAMES).map(|i| i as f64 / 100.0).collect();
    let opts = CameraSynthOptions {
        noise: 0.0005,
        ..Default::default()
    };
    let obs = observe(
        &cams,
        &names,
        &times,
        |t| Ok((0..names.len()).map(|k| analytic_marker(k, t).0).collect()),
        &opts,
    )
    .expect("observations");
    let mut g = c.benchmark_group("reconstruct");
    g.throughput(Throughput::Elements((FRAMES * names.len()) as u64));
    for (name, refine) in [("linear", false), ("refined", true)] {
        let ro = ReconstructOptions {
            refine,
            ..Default::default()
        };
        g.bench_function(name, |b| {
            b.iter(|| reconstruct(&obs.tracks, &cams, &ro).expect("reconstruct"))
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
