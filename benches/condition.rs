//! Conditioning throughput: a synthetic 60-marker, 10-minute, 100 Hz recording (analytic
//! trajectories, a few short and long gaps), in frames per second.
//!
//! Baseline in the same run: one forward pass of the same 2nd-order IIR section over the same
//! data laid out as contiguous f64 columns (60 markers × 3 coordinates × 60 000 samples) —
//! the floor of touching every sample once with the filter. Conditioning does that pass four
//! times (forward and backward, over padding) plus gap detection, the copy onto the clock and
//! two derivatives, and the frame-major gather and scatter, so a ratio of a few × the
//! baseline means no hidden per-sample overhead.

use std::hint::black_box;
use std::time::Duration;

use bodyload::condition::butterworth::ZeroLagLowPass;
use bodyload::condition::{condition, ConditionOptions};
use bodyload::recording::{MarkerTrack, Recording};
use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use nalgebra::Vector3;

const MARKERS: usize = 60;
const RATE: f64 = 100.0;
const FRAMES: usize = 60_000; // 10 min at 100 Hz

fn recording() -> Recording {
    let times: Vec<f64> = (0..FRAMES).map(|k| k as f64 / RATE).collect();
    let mut positions = Vec::with_capacity(FRAMES * MARKERS);
    for &t in &times {
        for m in 0..MARKERS {
            let p = m as f64 * 0.37;
            let s = |f: f64, a: f64, ph: f64| a * (2.0 * std::f64::consts::PI * f * t + ph).sin();
            positions.push(Vector3::new(
                0.1 * m as f64 + s(0.9, 0.2, p) + s(2.3, 0.02, 2.0 * p),
                s(0.9, 0.05, p + 1.0) + s(1.7, 0.01, p),
                1.0 + s(1.8, 0.03, p + 2.0) + s(3.1, 0.005, p),
            ));
        }
    }
    // Every 6th marker: a 0.05 s gap every minute (filled) and one 0.4 s gap (left missing).
    for m in (0..MARKERS).step_by(6) {
        for minute in 0..10 {
            let start = minute * 6000 + 1000 + m * 7;
            for i in start..start + 5 {
                positions[i * MARKERS + m] = Vector3::repeat(f64::NAN);
            }
        }
        let start = 30_000 + m * 11;
        for i in start..start + 40 {
            positions[i * MARKERS + m] = Vector3::repeat(f64::NAN);
        }
    }
    Recording {
        source: "bench".into(),
        markers: Some(MarkerTrack {
            topic: "/markers".into(),
            names: (0..MARKERS).map(|m| format!("M{m:02}")).collect(),
            times,
            positions,
        }),
        ..Default::default()
    }
}

fn bench(c: &mut Criterion) {
    let rec = recording();
    let opts = ConditionOptions::default();
    let mut g = c.benchmark_group("condition_60_markers_10_min_100hz");
    g.sample_size(10)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(8))
        .throughput(Throughput::Elements(FRAMES as u64));
    g.bench_function("condition", |b| {
        b.iter(|| {
            let out = condition(black_box(&rec), black_box(&opts)).expect("conditions");
            black_box(out.markers.map(|m| m.position.len()))
        })
    });
    // Baseline: one forward IIR pass over the same samples as contiguous columns.
    let section = ZeroLagLowPass::new(6.0, RATE).expect("design").section;
    let m = rec.markers.as_ref().expect("markers");
    let mut columns: Vec<Vec<f64>> = (0..MARKERS * 3)
        .map(|j| {
            (0..FRAMES)
                .map(|i| m.positions[i * MARKERS + j / 3][j % 3])
                .map(|v| if v.is_finite() { v } else { 0.0 })
                .collect()
        })
        .collect();
    g.bench_function("baseline_forward_iir_pass", |b| {
        b.iter(|| {
            for col in columns.iter_mut() {
                section.forward(black_box(col));
            }
            black_box(columns[0][FRAMES - 1])
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
