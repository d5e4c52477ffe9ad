//! The zero-lag Butterworth low-pass: pass band, stop band, edges, and anti-aliasing of fast
//! plate data before decimation.

mod condition_support;

use bodyload::condition::butterworth::{double_pass_correction, ZeroLagLowPass};
use bodyload::condition::{condition, ConditionOptions};
use bodyload::recording::Recording;
use condition_support::*;
use nalgebra::Vector3;
use std::f64::consts::PI;

/// Least-squares amplitude and phase of the `f` Hz component of `x` sampled at `t`
/// (fits `a sin(ωt) + b cos(ωt) + c`).
fn fit(t: &[f64], x: &[f64], f: f64) -> (f64, f64) {
    let w = 2.0 * PI * f;
    // Normal equations of the 3-parameter fit.
    let mut m = [[0.0f64; 3]; 3];
    let mut r = [0.0f64; 3];
    for (&ti, &xi) in t.iter().zip(x) {
        let phi = [(w * ti).sin(), (w * ti).cos(), 1.0];
        for i in 0..3 {
            for j in 0..3 {
                m[i][j] += phi[i] * phi[j];
            }
            r[i] += phi[i] * xi;
        }
    }
    let m = nalgebra::Matrix3::from_fn(|i, j| m[i][j]);
    let s = m.lu().solve(&nalgebra::Vector3::from(r)).unwrap();
    (s[0].hypot(s[1]), s[1].atan2(s[0]))
}

#[test]
fn sine_below_cutoff_keeps_amplitude_and_phase() {
    // 1 Hz sine through the 6 Hz zero-lag filter at 100 Hz: the designed double-pass gain is
    // 1/(1 + (1/7.48)⁴) = 0.99968, so the amplitude must stay within ±1 % of the input and
    // the peaks must not move (zero phase): each peak, located by parabolic interpolation of
    // the three highest samples, within 0.05 sample of the true peak. Checked away from the
    // edges (1 s each side; edges are tested separately).
    let rate = 100.0;
    let f = ZeroLagLowPass::new(6.0, rate).unwrap();
    let t = uniform(0.0, rate, 1000);
    let phase = 0.7;
    let mut x: Vec<f64> = t.iter().map(|&ti| (2.0 * PI * ti + phase).sin()).collect();
    let mut scratch = Vec::new();
    f.apply(&mut x, &mut scratch);
    let (lo, hi) = (100, 900);
    let (amp, ph) = fit(&t[lo..hi], &x[lo..hi], 1.0);
    assert!((amp - 1.0).abs() < 0.01, "amplitude {amp}");
    assert!(
        (amp - f.gain(1.0)).abs() < 1e-6,
        "amplitude {amp} vs design {}",
        f.gain(1.0)
    );
    assert!((ph - phase).abs() < 1e-6, "phase {ph} vs {phase}");
    // Peaks of sin(2πt + 0.7) at t = 0.25 − 0.7/2π + k.
    let mut checked = 0;
    for k in 1..9 {
        let tp = 0.25 - phase / (2.0 * PI) + k as f64;
        let i = (lo..hi)
            .filter(|&i| (t[i] - tp).abs() < 0.05)
            .max_by(|&a, &b| x[a].total_cmp(&x[b]))
            .unwrap();
        let (ym, y0, yp) = (x[i - 1], x[i], x[i + 1]);
        let di = 0.5 * (ym - yp) / (ym - 2.0 * y0 + yp);
        let t_peak = t[i] + di / rate;
        assert!(
            ((t_peak - tp) * rate).abs() < 0.05,
            "peak {k} moved by {} samples",
            (t_peak - tp) * rate
        );
        checked += 1;
    }
    assert_eq!(checked, 8);
}

#[test]
fn sine_above_cutoff_is_attenuated_as_designed() {
    // Double-pass amplitude gain of the 2nd-order Butterworth pair: analog design
    // 1/(1 + (f/f_d)⁴), f_d = f_c / (√2 − 1)^(1/4) (its power gain |H|² is that squared).
    // At 1 kHz the bilinear warping changes (f/f_d)⁴ by at most 1.2 % up to 30 Hz, so the
    // measured amplitude must match the analog formula within 2 % and the exact digital
    // response (tan-warped) within 0.1 %.
    let rate = 1000.0;
    let fc = 6.0;
    let filt = ZeroLagLowPass::new(fc, rate).unwrap();
    let fd = fc / double_pass_correction();
    assert!((fd - 7.4790).abs() < 1e-3, "design {fd}");
    let t = uniform(0.0, rate, 10_000);
    let mut scratch = Vec::new();
    for f in [12.0, 20.0, 30.0] {
        let mut x: Vec<f64> = t
            .iter()
            .map(|&ti| (2.0 * PI * f * ti + 0.3).sin())
            .collect();
        filt.apply(&mut x, &mut scratch);
        let (amp, _) = fit(&t[1000..9000], &x[1000..9000], f);
        let analog = 1.0 / (1.0 + (f / fd).powi(4));
        let c = double_pass_correction();
        let digital = 1.0 / (1.0 + ((PI * f / rate).tan() * c / (PI * fc / rate).tan()).powi(4));
        assert!(
            (amp / analog - 1.0).abs() < 0.02,
            "{f} Hz: {amp} vs analog {analog}"
        );
        assert!(
            (amp / digital - 1.0).abs() < 1e-3,
            "{f} Hz: {amp} vs digital {digital}"
        );
        assert!((filt.gain(f) / digital - 1.0).abs() < 1e-9);
    }
    // The −3 dB point of the double pass is the requested cutoff.
    assert!((filt.gain(fc) - 0.5f64.sqrt()).abs() < 1e-12);
}

#[test]
fn constants_and_ramps_pass_unchanged_at_the_edges() {
    // Odd reflection continues a straight line exactly and the steady-state start absorbs
    // the offset, so a zero-phase, unit-DC-gain filter returns a constant and a ramp
    // unchanged, ends included: tolerance 1e-9 m on a 0.5 m + 2 m/s ramp (the leftover edge
    // transient after a 3-settling-length pad is ~1e-10 of the ramp's lag). Short runs
    // (pad clamped to n − 1) must still keep a constant exact to 1e-12.
    let rate = 100.0;
    let f = ZeroLagLowPass::new(6.0, rate).unwrap();
    let mut scratch = Vec::new();
    let t = uniform(0.0, rate, 300);
    let mut c = vec![3.7; 300];
    f.apply(&mut c, &mut scratch);
    assert!(c.iter().all(|v| (v - 3.7).abs() < 1e-12));
    let mut ramp: Vec<f64> = t.iter().map(|&ti| 0.5 + 2.0 * ti).collect();
    f.apply(&mut ramp, &mut scratch);
    for (i, (&v, &ti)) in ramp.iter().zip(&t).enumerate() {
        assert!((v - (0.5 + 2.0 * ti)).abs() < 1e-9, "ramp sample {i}: {v}");
    }
    let mut short = vec![-1.25; 12];
    f.apply(&mut short, &mut scratch);
    assert!(short.iter().all(|v| (v + 1.25).abs() < 1e-12));
    // And a 1 Hz sine's edges do not ring: no sample deviates from the truth by more than
    // 2 % of the amplitude (an unpadded filter start from zero state is off by ~100 %).
    let mut s: Vec<f64> = t.iter().map(|&ti| (2.0 * PI * ti + 0.7).sin()).collect();
    f.apply(&mut s, &mut scratch);
    let worst = s
        .iter()
        .zip(&t)
        .map(|(v, ti)| (v - (2.0 * PI * ti + 0.7).sin()).abs())
        .fold(0.0, f64::max);
    assert!(worst < 0.02, "edge error {worst}");
}

#[test]
fn kilohertz_plate_is_antialiased_before_decimation() {
    // A 1 kHz plate with a 2 Hz (100 N) and a 40 Hz (50 N) vertical component, conditioned
    // with the 6 Hz default onto a 100 Hz clock: the filter runs at 1 kHz before
    // resampling, so the 2 Hz component keeps its designed gain (0.9949; tolerance 0.3 N) and
    // the 40 Hz one — which a 100 Hz clock would otherwise keep at full amplitude — is
    // reduced to its designed gain 50 × 0.0012 ≈ 0.06 N (tolerance 0.05 N).
    // A 100 Hz marker track starting 0.5 ms earlier sets the clock's phase; the clock starts
    // at the first marker instant after the plate's first sample.
    let plate_t = uniform(0.0005, 1000.0, 5000);
    let fz =
        |t: f64| 700.0 + 100.0 * (2.0 * PI * 2.0 * t).sin() + 50.0 * (2.0 * PI * 40.0 * t).sin();
    let mut rec: Recording = marker_recording(
        &uniform(0.0, 100.0, 500),
        &[[Sines::human(0.0), Sines::human(1.0), Sines::human(2.0)]],
    );
    rec.plates.push(plate(
        "/plate1",
        &plate_t,
        |t| Vector3::new(0.0, 0.0, fz(t)),
        |t| Vector3::new(0.1 * fz(t), 0.0, 0.0),
    ));
    let out = condition(&rec, &ConditionOptions::default()).unwrap();
    assert_eq!(out.rate, 100.0);
    assert!(
        (out.times[0] - 0.01).abs() < 1e-12,
        "clock starts at {}",
        out.times[0]
    );
    assert!(*out.times.last().unwrap() <= 4.9995 + 1e-9);
    let p = &out.plates[0];
    let fzs: Vec<f64> = p.force.iter().map(|f| f.z).collect();
    assert!(fzs.iter().all(|v| v.is_finite()));
    let (lo, hi) = (100, out.times.len() - 100);
    let filt = ZeroLagLowPass::new(6.0, 1000.0).unwrap();
    let (a2, _) = fit(&out.times[lo..hi], &fzs[lo..hi], 2.0);
    let (a40, _) = fit(&out.times[lo..hi], &fzs[lo..hi], 40.0);
    assert!((a2 - 100.0 * filt.gain(2.0)).abs() < 0.3, "2 Hz: {a2}");
    assert!((a40 - 50.0 * filt.gain(40.0)).abs() < 0.05, "40 Hz: {a40}");
    assert!(a40 < 0.2, "40 Hz leaks: {a40}");
    // Moment channel conditioned identically (linear map of the same signal).
    for (f, m) in p.force.iter().zip(&p.moment) {
        assert!((m.x - 0.1 * f.z).abs() < 1e-9);
    }
}
