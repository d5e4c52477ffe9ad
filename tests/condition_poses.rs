//! Poses: angular velocity and acceleration recovered from quaternion series.

mod condition_support;

use bodyload::condition::{condition, ConditionOptions};
use bodyload::recording::Recording;
use condition_support::*;
use nalgebra::{Unit, UnitQuaternion, Vector3};
use std::f64::consts::PI;

fn pose_recording(q: impl Fn(f64) -> UnitQuaternion<f64>, flip_signs: bool) -> Recording {
    let t = uniform(0.0, 100.0, 500);
    let mut track = pose_track(&t, q, |s| Vector3::new(0.1 * s, s.sin(), 1.0));
    if flip_signs {
        // q and −q are the same rotation; a recorder may deliver either.
        for (k, r) in track.rotations.iter_mut().enumerate() {
            if k % 3 == 1 {
                *r = UnitQuaternion::new_unchecked(-r.into_inner());
            }
        }
    }
    Recording {
        source: "poses.mcap".into(),
        poses: Some(track),
        ..Default::default()
    }
}

#[test]
fn constant_spin_recovers_omega_and_zero_alpha() {
    // q(t) = exp(ω t / 2) q0 with ω = (1, −2, 0.5) rad/s (lab frame), signs flipped on every
    // third sample. Central differences of q give ω with relative error (|ω|h)²/24
    // (one-sided ends: twice that), i.e. |δω| ≤ h²|ω|³/24 (× 2 at the ends) — the tolerance,
    // × 1.1. α is 0 up to rounding in the interior (tolerance 1e-6 rad/s²); at the two ends
    // the one-sided formula Σc_k sin(kθ)/h² (c = 2, −5, 4, −1; θ = |ω|h/2) leaves
    // |α| = 2θ⁵/h² = |ω|⁵h³/16 (≈ 4e-6 rad/s²; tolerance × 1.1). With the 6 Hz filter on,
    // the quaternion components (0.18 Hz) are scaled uniformly by the filter gain and
    // renormalised, so in the interior (0.5 s from each end) the same bounds hold + 1e-6.
    // The origin o = (0.1 t, sin t, 1) gives v = (0.1, cos t, 0) within (h²/6)·1 + 1e-6.
    let w = Vector3::new(1.0, -2.0, 0.5);
    let q0 = UnitQuaternion::from_euler_angles(0.3, -0.2, 1.0);
    let q = |t: f64| UnitQuaternion::from_scaled_axis(w * t) * q0;
    let h: f64 = 0.01;
    let rel = (w.norm() * h).powi(2) / 24.0;
    for filter in [false, true] {
        let rec = pose_recording(q, true);
        let out = condition(
            &rec,
            &ConditionOptions {
                filter,
                ..Default::default()
            },
        )
        .unwrap();
        let p = out.poses.unwrap();
        let n = out.times.len();
        assert_eq!(n, 500);
        let range = if filter { 50..n - 50 } else { 0..n };
        for k in range {
            let end = k == 0 || k == n - 1;
            let tol = w.norm() * rel * if end { 2.0 } else { 1.0 } * 1.1
                + if filter { 1e-6 } else { 0.0 };
            let err = (p.angular_velocity[k] - w).norm();
            assert!(err <= tol, "filter {filter} k {k}: |δω| {err} > {tol}");
            let tol_a = if end {
                w.norm().powi(5) * h.powi(3) / 16.0 * 1.1
            } else {
                1e-6
            };
            assert!(
                p.angular_acceleration[k].norm() < tol_a,
                "α at {k}: {}",
                p.angular_acceleration[k]
            );
            let tq = q(out.times[k]);
            assert!(p.rotation[k].angle_to(&tq) < 1e-6, "rotation at {k}");
            let v = p.origin_velocity[k];
            let tv = Vector3::new(0.1, out.times[k].cos(), 0.0);
            let tol_v = if end { h * h / 3.0 } else { h * h / 6.0 } * 1.1 + 1e-6;
            assert!((v - tv).norm() < tol_v, "origin velocity at {k}");
        }
    }
}

/// Two sinusoidal rotations about different axes, composed: q = exp(n1 θ1/2) exp(n2 θ2/2).
/// Returns q, ω and α (lab frame) at t.
fn wobble(t: f64) -> (UnitQuaternion<f64>, Vector3<f64>, Vector3<f64>) {
    let (a1, w1, a2, w2, p2) = (0.8, 2.0 * PI * 0.7, 0.5, 2.0 * PI * 1.1, 0.4);
    let n1 = Unit::new_normalize(Vector3::new(0.0, 0.3, 1.0));
    let n2 = Unit::new_normalize(Vector3::new(1.0, 0.0, 0.2));
    let th1 = a1 * (w1 * t).sin();
    let (d1, dd1) = (a1 * w1 * (w1 * t).cos(), -a1 * w1 * w1 * (w1 * t).sin());
    let th2 = a2 * (w2 * t + p2).sin();
    let (d2, dd2) = (
        a2 * w2 * (w2 * t + p2).cos(),
        -a2 * w2 * w2 * (w2 * t + p2).sin(),
    );
    let r1 = UnitQuaternion::from_axis_angle(&n1, th1);
    let q = r1 * UnitQuaternion::from_axis_angle(&n2, th2);
    // ω = n1 θ̇1 + R1 n2 θ̇2; α = n1 θ̈1 + R1 n2 θ̈2 + (n1 θ̇1) × (R1 n2 θ̇2).
    let m2 = r1 * n2.into_inner();
    let om1 = n1.into_inner() * d1;
    let omega = om1 + m2 * d2;
    let alpha = n1.into_inner() * dd1 + m2 * dd2 + om1.cross(&(m2 * d2));
    (q, omega, alpha)
}

#[test]
fn sinusoidal_spin_recovers_omega_and_alpha() {
    // Analytic ω(t), α(t) of a composed two-axis wobble (0.7 and 1.1 Hz). Finite-difference
    // bounds: |δω| ≤ 2|δq̇| ≤ (h²/3) max|q‴| (ends 2×), |δα| ≤ 2|δq̈| ≤ (h²/6) max|q⁗| (ends
    // 11×), with max|q‴|, max|q⁗| of the analytic q estimated on a 1 ms grid by finite
    // differences; tolerances are those bounds × 1.2. With the filter on (interior, 0.5 s
    // from each end): the components' spectra lie below ≈ 3 Hz where the 6 Hz double pass
    // loses < 2.5 %, so tolerances 2 % of max|ω| and 5 % of max|α|.
    let h: f64 = 0.01;
    let (mut m3, mut m4, mut wmax, mut amax) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    let e = 1e-3;
    for i in 0..5000 {
        let t = i as f64 * 1e-3;
        let c = |k: f64| wobble(t + k * e).0.into_inner().coords;
        let d3 = (c(2.0) - 2.0 * c(1.0) + 2.0 * c(-1.0) - c(-2.0)) / (2.0 * e * e * e);
        let d4 = (c(2.0) - 4.0 * c(1.0) + 6.0 * c(0.0) - 4.0 * c(-1.0) + c(-2.0)) / e.powi(4);
        // q and −q: the stencil must not straddle a sign change (from_axis_angle is smooth).
        m3 = m3.max(d3.norm());
        m4 = m4.max(d4.norm());
        let (_, w, a) = wobble(t);
        wmax = wmax.max(w.norm());
        amax = amax.max(a.norm());
    }
    for filter in [false, true] {
        let rec = pose_recording(|t| wobble(t).0, false);
        let out = condition(
            &rec,
            &ConditionOptions {
                filter,
                ..Default::default()
            },
        )
        .unwrap();
        let p = out.poses.unwrap();
        let n = out.times.len();
        let range = if filter { 50..n - 50 } else { 0..n };
        let (mut worst_w, mut worst_a) = (0.0f64, 0.0f64);
        for k in range {
            let (_, w, a) = wobble(out.times[k]);
            let end = k == 0 || k == n - 1;
            let (tw, ta) = if filter {
                (0.02 * wmax, 0.05 * amax)
            } else if end {
                (2.0 * h * h / 3.0 * m3 * 1.2, 11.0 * h * h / 6.0 * m4 * 1.2)
            } else {
                (h * h / 3.0 * m3 * 1.2, h * h / 6.0 * m4 * 1.2)
            };
            let (ew, ea) = (
                (p.angular_velocity[k] - w).norm(),
                (p.angular_acceleration[k] - a).norm(),
            );
            assert!(ew <= tw, "filter {filter} k {k}: |δω| {ew} > {tw}");
            assert!(ea <= ta, "filter {filter} k {k}: |δα| {ea} > {ta}");
            worst_w = worst_w.max(ew / wmax);
            worst_a = worst_a.max(ea / amax);
        }
        // The tolerances are meaningful: well below the signal.
        assert!(worst_w < 0.02 && worst_a < 0.05, "{worst_w} {worst_a}");
    }
}
