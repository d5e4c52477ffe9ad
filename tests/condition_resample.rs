//! Resampling: round trips, constants, and linearity of the whole conditioning.

mod condition_support;

use bodyload::condition::resample::resample;
use bodyload::condition::{condition, ConditionOptions, Interpolation};
use bodyload::recording::Recording;
use condition_support::*;
use nalgebra::Vector3;
use proptest::prelude::*;

#[test]
fn resampling_to_another_rate_and_back_preserves_a_smooth_signal() {
    // 100 Hz → 73 Hz → 100 Hz by not-a-knot splines: each step errs by at most about
    // (5/384) h⁴ max|x⁗| with h the coarser interval (1/73 s); tolerance twice that,
    // ≈ 8e-7 m, and twice again within two coarse intervals of the span's ends, where the
    // not-a-knot condition replaces end data (measured: < 0.3 of the tolerance inside,
    // 0.52 of the doubled one at the ends). Linear: each step within (h²/8) max|x''|, tolerance twice that.
    // Instants of the 100 Hz grid beyond the 73 Hz grid's span are NaN (no extrapolation).
    let s = Sines::human(0.2);
    let t100 = uniform(0.0, 100.0, 500);
    let x: Vec<f64> = t100.iter().map(|&t| s.d(0, t)).collect();
    let t73 = uniform(0.0, 73.0, (4.99f64 * 73.0) as usize + 1);
    let h: f64 = 1.0 / 73.0;
    for (method, tol) in [
        (
            Interpolation::Cubic,
            2.0 * 5.0 / 384.0 * h.powi(4) * s.bound(4),
        ),
        (Interpolation::Linear, 2.0 * h * h / 8.0 * s.bound(2)),
    ] {
        let mut y = vec![0.0; t73.len()];
        resample(&t100, &x, &t73, method, &mut y).unwrap();
        let mut back = vec![0.0; t100.len()];
        resample(&t73, &y, &t100, method, &mut back).unwrap();
        let t73_end = *t73.last().unwrap();
        for (k, &t) in t100.iter().enumerate() {
            if t > t73_end + 1e-9 {
                assert!(back[k].is_nan(), "extrapolated at {t}");
            } else {
                let near_end = t < 2.0 * h || t > t73_end - 2.0 * h;
                let tol = if near_end { 2.0 * tol } else { tol };
                assert!(
                    (back[k] - x[k]).abs() < tol,
                    "{method:?} at {t}: {} > {tol}",
                    (back[k] - x[k]).abs()
                );
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn resampling_preserves_constants_exactly(
        steps in prop::collection::vec(0.001f64..0.05, 2..40),
        c in -1e3f64..1e3,
        q in prop::collection::vec(0.0f64..1.0, 1..30),
    ) {
        // A constant is reproduced bit-exactly by the spline (its second derivatives solve to
        // exactly 0) and by linear interpolation, on any strictly increasing knots.
        let mut x = vec![0.0];
        for s in &steps { let l = *x.last().unwrap(); x.push(l + s); }
        let y = vec![c; x.len()];
        let span = *x.last().unwrap();
        let mut ts: Vec<f64> = q.iter().map(|u| u * span).collect();
        ts.sort_by(f64::total_cmp);
        for m in [Interpolation::Cubic, Interpolation::Linear] {
            let mut out = vec![0.0; ts.len()];
            resample(&x, &y, &ts, m, &mut out).unwrap();
            prop_assert!(out.iter().all(|&v| v == c), "{:?} {:?}", m, out);
        }
    }

    #[test]
    fn conditioning_is_linear(
        a in -3.0f64..3.0,
        b in -3.0f64..3.0,
        p1 in 0.0f64..6.0,
        p2 in 0.0f64..6.0,
        gap_at in 20usize..150,
        gap_len in 1usize..30,
    ) {
        // Gap filling, filtering, resampling and differencing are all linear in the data for
        // a fixed missing pattern and clock, so cond(a·x + b·y) = a·cond(x) + b·cond(y)
        // (markers incl. derivatives, and 1 kHz plates onto the 100 Hz clock) to 1e-9
        // relative (rounding only).
        let t = uniform(0.0, 100.0, 200);
        let tp = uniform(0.0, 1000.0, 2000);
        let make = |ph: f64, scale: f64| -> Recording {
            let tr = [[Sines::human(ph), Sines::human(ph + 1.0), Sines::human(ph + 2.0)]];
            let mut r = marker_recording(&t, &tr);
            let m = r.markers.as_mut().unwrap();
            for p in m.positions.iter_mut() { *p *= scale; }
            for i in gap_at..(gap_at + gap_len).min(200) { m.positions[i] = Vector3::repeat(f64::NAN); }
            r.plates.push(plate("/plate", &tp,
                |s| Vector3::new(ph * s, (9.0 * s + ph).sin(), 700.0 + 50.0 * (40.0 * s).cos() * ph),
                |s| Vector3::new((3.0 * s).cos() * ph, 0.0, 1.0)));
            r
        };
        let (x, y) = (make(p1, 1.0), make(p2, 0.5));
        let mut z = x.clone();
        {
            let (zm, ym) = (z.markers.as_mut().unwrap(), y.markers.as_ref().unwrap());
            for (p, q) in zm.positions.iter_mut().zip(&ym.positions) { *p = *p * a + *q * b; }
            let (zp, yp) = (&mut z.plates[0], &y.plates[0]);
            for (f, g) in zp.force.iter_mut().zip(&yp.force) { *f = *f * a + *g * b; }
            for (f, g) in zp.moment.iter_mut().zip(&yp.moment) { *f = *f * a + *g * b; }
        }
        let opts = ConditionOptions { rate: Some(100.0), ..Default::default() };
        let (cx, cy, cz) = (condition(&x, &opts).unwrap(), condition(&y, &opts).unwrap(), condition(&z, &opts).unwrap());
        let close = |u: &[Vector3<f64>], v: &[Vector3<f64>], w: &[Vector3<f64>]| -> Result<(), TestCaseError> {
            for ((p, q), r) in u.iter().zip(v).zip(w) {
                for c in 0..3 {
                    let expect = a * p[c] + b * q[c];
                    if expect.is_nan() { prop_assert!(r[c].is_nan()); continue; }
                    let scale = 1.0 + a.abs() * p[c].abs() + b.abs() * q[c].abs();
                    prop_assert!((r[c] - expect).abs() <= 1e-9 * scale, "{} vs {}", r[c], expect);
                }
            }
            Ok(())
        };
        let (mx, my, mz) = (cx.markers.unwrap(), cy.markers.unwrap(), cz.markers.unwrap());
        close(&mx.position, &my.position, &mz.position)?;
        close(&mx.velocity, &my.velocity, &mz.velocity)?;
        close(&mx.acceleration, &my.acceleration, &mz.acceleration)?;
        close(&cx.plates[0].force, &cy.plates[0].force, &cz.plates[0].force)?;
        close(&cx.plates[0].moment, &cy.plates[0].moment, &cz.plates[0].moment)?;
    }
}
