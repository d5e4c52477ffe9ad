//! First and second derivatives of a uniformly sampled signal by finite differences.
//!
//! Interior (central, `O(h²)`):
//! * `f'_k ≈ (f_{k+1} − f_{k−1}) / 2h`, error `−(h²/6) f‴`;
//! * `f''_k ≈ (f_{k+1} − 2f_k + f_{k−1}) / h²`, error `−(h²/12) f⁗`.
//!
//! Ends (one-sided, second order):
//! * `f'_0 ≈ (−3f_0 + 4f_1 − f_2) / 2h`, error `(h²/3) f‴`;
//! * `f''_0 ≈ (2f_0 − 5f_1 + 4f_2 − f_3) / h²`, error `(11h²/12) f⁗`;
//!   mirrored at the last samples.
//!
//! Each contiguous run of finite samples is differentiated on its own; runs shorter than 4
//! samples (too short for the second-order end formulas) get NaN derivatives.

/// Write `f'` and `f''` of `x` (sample interval `h`, s) into `vel` and `acc` (same length as
/// `x`), run by run; NaN where `x` is NaN or its run is shorter than 4 samples.
/// If the lengths differ, only the common prefix is written.
pub fn derivatives(x: &[f64], h: f64, vel: &mut [f64], acc: &mut [f64]) {
    let n = x.len().min(vel.len()).min(acc.len());
    let mut i = 0;
    while i < n {
        if !x[i].is_finite() {
            vel[i] = f64::NAN;
            acc[i] = f64::NAN;
            i += 1;
            continue;
        }
        let start = i;
        while i < n && x[i].is_finite() {
            i += 1;
        }
        run_derivatives(&x[start..i], h, &mut vel[start..i], &mut acc[start..i]);
    }
}

/// Derivatives of one finite run (see the module docs).
fn run_derivatives(x: &[f64], h: f64, vel: &mut [f64], acc: &mut [f64]) {
    let n = x.len();
    if n < 4 {
        vel.fill(f64::NAN);
        acc.fill(f64::NAN);
        return;
    }
    let (i2h, ih2) = (0.5 / h, 1.0 / (h * h));
    for k in 1..n - 1 {
        vel[k] = (x[k + 1] - x[k - 1]) * i2h;
        acc[k] = (x[k + 1] - 2.0 * x[k] + x[k - 1]) * ih2;
    }
    vel[0] = (-3.0 * x[0] + 4.0 * x[1] - x[2]) * i2h;
    acc[0] = (2.0 * x[0] - 5.0 * x[1] + 4.0 * x[2] - x[3]) * ih2;
    let l = n - 1;
    vel[l] = (3.0 * x[l] - 4.0 * x[l - 1] + x[l - 2]) * i2h;
    acc[l] = (2.0 * x[l] - 5.0 * x[l - 1] + 4.0 * x[l - 2] - x[l - 3]) * ih2;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_on_quadratics_and_nan_on_short_runs() {
        // All formulas are exact for polynomials of degree 2 (their error terms involve f‴
        // and f⁗, which vanish except f⁗ — zero too): tolerance 1e-9.
        let h = 0.01;
        let x: Vec<f64> = (0..10)
            .map(|k| {
                let t = k as f64 * h;
                1.0 + 2.0 * t - 4.0 * t * t
            })
            .collect();
        let (mut v, mut a) = (vec![0.0; 10], vec![0.0; 10]);
        derivatives(&x, h, &mut v, &mut a);
        for k in 0..10 {
            let t = k as f64 * h;
            assert!((v[k] - (2.0 - 8.0 * t)).abs() < 1e-9, "{k} {}", v[k]);
            assert!((a[k] + 8.0).abs() < 1e-6, "{k} {}", a[k]);
        }
        // A run of 3 samples between NaNs: NaN derivatives there.
        let y = [f64::NAN, 1.0, 2.0, 3.0, f64::NAN, 1.0, 2.0, 3.0, 4.0];
        let (mut v, mut a) = (vec![0.0; 9], vec![0.0; 9]);
        derivatives(&y, 1.0, &mut v, &mut a);
        assert!(v[..5].iter().all(|q| q.is_nan()));
        assert!(v[5..].iter().all(|q| (q - 1.0).abs() < 1e-12));
        assert!(a[5..].iter().all(|q| q.abs() < 1e-12));
    }
}
