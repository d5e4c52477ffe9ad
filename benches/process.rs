//! The whole `process` job, file to file, on a synthetic walk (4 s at 100 Hz, 400 frames,
//! segment poses and two plates): reading, conditioning, inverse dynamics, the muscle stage
//! when on, the scene when on, writing. Throughput is in frames per second of the recording.
//!
//! Baseline in the same run: reading the input alone (`io::read_recording`), so each ratio says
//! how many reads one whole job costs. A second group runs a batch of four such files with one
//! and with two workers (`--jobs`, parallelism across files; each file stays a fold in time).
//! The stages one by one are in the other benches (condition, ik, dynamics, geometry,
//! recruitment, fold).

use std::path::{Path, PathBuf};
use std::time::Duration;

use bodyload::io::write_recording_with_metadata;
use bodyload::io::{read_recording, ReadOptions};
use bodyload::pipeline::{
    process, process_batch, synth_recording, BatchOptions, NoProgress, ProcessOptions,
};
use criterion::{criterion_group, criterion_main, Criterion, Throughput};

const SECONDS: f64 = 4.0;
const RATE: f64 = 100.0;
const FRAMES: u64 = (SECONDS * RATE) as u64;

fn walk(dir: &Path, name: &str) -> PathBuf {
    let path = dir.join(name);
    let rec = synth_recording("walking", SECONDS, RATE, 1, 0.0, false).expect("synthetic walk");
    write_recording_with_metadata(&path, &rec).expect("write");
    path
}

fn options(variant: &str, recruitment: bool, scene: bool) -> ProcessOptions {
    ProcessOptions {
        variant: variant.into(),
        recruitment,
        scene,
        ..ProcessOptions::default()
    }
}

fn bench(c: &mut Criterion) {
    let dir = tempfile::tempdir().expect("temp dir");
    let input = walk(dir.path(), "walk.mcap");
    let output = dir.path().join("out.mcap");

    let mut g = c.benchmark_group("process walk 4 s 100 Hz");
    g.throughput(Throughput::Elements(FRAMES));
    g.sample_size(10);
    g.warm_up_time(Duration::from_secs(1));
    g.measurement_time(Duration::from_secs(8));
    g.bench_function("baseline: read the input", |b| {
        b.iter(|| read_recording(&input, &ReadOptions::default()).expect("read"))
    });
    // (name, variant, recruitment, scene); "dynamics" = inverse dynamics without the muscles.
    let cases = [
        ("whole-body dynamics", "whole-body", false, false),
        ("whole-body dynamics + scene", "whole-body", false, true),
        ("whole-body recruitment", "whole-body", true, false),
        ("gait dynamics", "gait", false, false),
        ("gait recruitment", "gait", true, false),
    ];
    for (name, variant, recruitment, scene) in cases {
        let opts = options(variant, recruitment, scene);
        g.bench_function(name, |b| {
            b.iter(|| process(&input, &output, &opts, &[], &NoProgress).expect("process"))
        });
    }
    g.finish();

    // Four files, one and two at a time: the speed-up of `--jobs` on this machine.
    let inputs: Vec<PathBuf> = (0..4)
        .map(|i| walk(dir.path(), &format!("walk{i}.mcap")))
        .collect();
    let out_dir = dir.path().join("batch");
    std::fs::create_dir_all(&out_dir).expect("batch folder");
    let opts = options("whole-body", false, false);
    let mut g = c.benchmark_group("batch 4 walks, whole-body, dynamics only");
    g.throughput(Throughput::Elements(4 * FRAMES));
    g.sample_size(10);
    g.warm_up_time(Duration::from_secs(1));
    g.measurement_time(Duration::from_secs(10));
    for jobs in [1, 2] {
        let name = if jobs == 1 {
            "baseline: --jobs 1".to_string()
        } else {
            format!("--jobs {jobs}")
        };
        let batch = BatchOptions {
            out_dir: out_dir.clone(),
            jobs,
            force: true,
        };
        g.bench_function(&name, |b| {
            b.iter(|| process_batch(&inputs, &opts, &batch, &[]).expect("batch"))
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
