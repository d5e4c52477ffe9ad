//! Derivatives on the analysis clock, against analytic trajectories; irregular sampling.

mod condition_support;

use bodyload::condition::butterworth::ZeroLagLowPass;
use bodyload::condition::derivative::derivatives;
use bodyload::condition::{condition, ConditionOptions};
use condition_support::*;

#[test]
fn central_differences_match_analytic_derivatives() {
    // x(t) = Σ A sin(2πft + φ) (0.5, 1.3, 2.1 Hz) at h = 10 ms. Truncation error of the
    // central differences: |δv| ≤ (h²/6) max|x‴|, |δa| ≤ (h²/12) max|x⁗| in the interior;
    // of the one-sided end formulas (h²/3) max|x‴| and (11h²/12) max|x⁗|. Tolerances are
    // these bounds × 1.05 (higher-order terms are < 1 % of them at this h).
    let s = Sines::human(0.4);
    let h = 0.01;
    let t = uniform(0.0, 100.0, 400);
    let x: Vec<f64> = t.iter().map(|&ti| s.d(0, ti)).collect();
    let (mut v, mut a) = (vec![0.0; 400], vec![0.0; 400]);
    derivatives(&x, h, &mut v, &mut a);
    let (m3, m4) = (s.bound(3), s.bound(4));
    for k in 0..400 {
        let end = k == 0 || k == 399;
        let tv = if end {
            h * h / 3.0 * m3
        } else {
            h * h / 6.0 * m3
        } * 1.05;
        let ta = if end {
            11.0 * h * h / 12.0 * m4
        } else {
            h * h / 12.0 * m4
        } * 1.05
            + 1e-9;
        assert!((v[k] - s.d(1, t[k])).abs() <= tv, "v[{k}]");
        assert!((a[k] - s.d(2, t[k])).abs() <= ta, "a[{k}]");
    }
    // The bound is not vacuous: it is below 1 % of the signal's velocity and acceleration.
    assert!(h * h / 6.0 * m3 < 0.01 * s.bound(1));
}

#[test]
fn conditioned_markers_carry_analytic_velocity_and_acceleration() {
    // Through condition(): with filtering off, 100 Hz markers are copied onto the 100 Hz
    // clock, so position equals the truth to rounding (1e-12 m) and the derivatives obey the
    // finite-difference bounds above. With the 6 Hz filter on, each sine component is scaled
    // by the designed gain g(f) (zero phase), so away from the edges (1 s each side) the
    // result must match the analytic derivatives of Σ g(f) A sin(…) within the same bounds
    // plus 1e-6.
    let traj = [[Sines::human(0.0), Sines::human(1.0), Sines::human(2.0)]];
    let t = uniform(0.0, 100.0, 600);
    let rec = marker_recording(&t, &traj);
    let h: f64 = 0.01;
    for filter in [false, true] {
        let opts = ConditionOptions {
            filter,
            ..Default::default()
        };
        let out = condition(&rec, &opts).unwrap();
        assert_eq!(out.times.len(), 600);
        let m = out.markers.as_ref().unwrap();
        let g = ZeroLagLowPass::new(6.0, 100.0).unwrap();
        for c in 0..3 {
            let truth = if filter {
                traj[0][c].scaled(|f| g.gain(f))
            } else {
                traj[0][c].clone()
            };
            let (m3, m4) = (truth.bound(3), truth.bound(4));
            let offset = [0.0, 0.5, 1.0][c];
            let range = if filter { 100..500 } else { 0..600 };
            for k in range {
                let tk = out.times[k];
                let end = k == 0 || k == 599;
                let tp = if filter { 1e-6 } else { 1e-12 };
                let tv = if end { h * h / 3.0 } else { h * h / 6.0 } * m3 * 1.05 + tp / h;
                let ta = if end {
                    11.0 * h * h / 12.0
                } else {
                    h * h / 12.0
                } * m4
                    * 1.05
                    + tp / h / h;
                assert!(
                    (m.position[k][c] - truth.d(0, tk) - offset).abs() < tp,
                    "x {filter} {k}"
                );
                assert!(
                    (m.velocity[k][c] - truth.d(1, tk)).abs() < tv,
                    "v {filter} {k}"
                );
                assert!(
                    (m.acceleration[k][c] - truth.d(2, tk)).abs() < ta,
                    "a {filter} {k}"
                );
            }
        }
    }
}

#[test]
fn irregular_sampling_is_regularised_and_warned_about() {
    // Markers sampled with ±20 % jitter of a 10 ms interval (deterministic pattern): the
    // channel is resampled onto its mean 100 Hz grid and then onto the clock, two not-a-knot
    // spline interpolations with widest interval 14 ms, each within (5/384) h⁴ max|x⁗|; the
    // tolerance is twice that bound, × 2 for the non-uniform knots (≈ 2e-6 m). The jitter
    // (intervals 6–14 ms) exceeds the 25 % warning threshold, so a warning names the topic.
    let traj = [[Sines::human(0.0), Sines::human(1.0), Sines::human(2.0)]];
    let n = 500;
    let t: Vec<f64> = (0..n)
        .map(|k| {
            let j = if k == 0 || k == n - 1 {
                0.0
            } else {
                0.2 * ((k * 7919) % 11) as f64 / 5.0 - 0.2
            };
            (k as f64 + j) / 100.0
        })
        .collect();
    let rec = marker_recording(&t, &traj);
    let opts = ConditionOptions {
        filter: false,
        rate: Some(100.0),
        ..Default::default()
    };
    let out = condition(&rec, &opts).unwrap();
    assert!(
        out.warnings
            .iter()
            .any(|w| w.topic.as_deref() == Some("/markers")
                && w.message.contains("irregular sampling")),
        "{:?}",
        out.warnings
    );
    let m = out.markers.unwrap();
    let hmax: f64 = 0.014;
    for c in 0..3 {
        let tol = 2.0 * 2.0 * 5.0 / 384.0 * hmax.powi(4) * traj[0][c].bound(4);
        let offset = [0.0, 0.5, 1.0][c];
        for (k, &tk) in out.times.iter().enumerate() {
            let err = (m.position[k][c] - traj[0][c].d(0, tk) - offset).abs();
            assert!(err < tol, "coord {c} at {tk}: {err} > {tol}");
        }
    }
}
