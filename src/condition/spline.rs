//! Interpolating cubic splines with not-a-knot end conditions, and linear interpolation, on
//! strictly increasing (possibly non-uniform) knots.
//!
//! Why not-a-knot rather than natural: the natural spline forces `s'' = 0` at the ends, an
//! `O(h²)` error there for any curved signal; not-a-knot (third derivative continuous at the
//! second and last-but-one knots) keeps the interpolation error `O(h⁴)` everywhere:
//! `|f − s| ≲ (5/384) h⁴ max|f⁗|` in the interior (the clamped-spline bound; not-a-knot is
//! of the same order, with a constant about twice as large in the two end intervals, where
//! the end condition stands in for data). It reproduces cubics exactly, and constants bit-exactly.
//! On smooth (low-passed) data it does not ring; on data with steps it overshoots like any
//! cubic — use linear interpolation there.

use crate::{Error, Result};

/// A cubic spline through `(x_i, y_i)`, stored as knots, values and second derivatives `M_i`.
#[derive(Debug, Clone, PartialEq)]
pub struct CubicSpline {
    x: Vec<f64>,
    y: Vec<f64>,
    m: Vec<f64>,
}

fn check_knots(x: &[f64], y: &[f64]) -> Result<()> {
    if x.len() != y.len() {
        return Err(Error::BadOption(format!(
            "interpolation: {} knots but {} values",
            x.len(),
            y.len()
        )));
    }
    if x.len() < 2 {
        return Err(Error::BadOption(format!(
            "interpolation needs at least 2 samples, got {}",
            x.len()
        )));
    }
    for (i, w) in x.windows(2).enumerate() {
        if !(w[0].is_finite() && w[1].is_finite() && w[1] > w[0]) {
            return Err(Error::BadOption(format!(
                "interpolation: knots must be finite and strictly increasing, but x[{i}] = {} \
                 and x[{}] = {}",
                w[0],
                i + 1,
                w[1]
            )));
        }
    }
    Ok(())
}

impl CubicSpline {
    /// The not-a-knot cubic spline through `(x, y)`. Two samples give the straight line,
    /// three the parabola, four or more the not-a-knot spline (one tridiagonal solve, `O(n)`).
    ///
    /// Errors (`Error::BadOption`) if the lengths differ, there are fewer than 2 samples, or
    /// the knots are not finite and strictly increasing.
    pub fn not_a_knot(x: &[f64], y: &[f64]) -> Result<CubicSpline> {
        check_knots(x, y)?;
        let n = x.len();
        let mut m = vec![0.0; n];
        if n == 3 {
            // The parabola: constant second derivative, twice the second divided difference.
            let d0 = (y[1] - y[0]) / (x[1] - x[0]);
            let d1 = (y[2] - y[1]) / (x[2] - x[1]);
            let c = 2.0 * (d1 - d0) / (x[2] - x[0]);
            m.fill(c);
        } else if n >= 4 {
            // Unknowns M_1..M_{n-2}; row i: h_{i-1} M_{i-1} + 2(h_{i-1}+h_i) M_i + h_i M_{i+1}
            // = 6 (δ_i − δ_{i-1}), with M_0 and M_{n-1} eliminated by the not-a-knot
            // conditions (M_1 − M_0)/h_0 = (M_2 − M_1)/h_1 and likewise at the right end.
            let k = n - 2;
            let h = |i: usize| x[i + 1] - x[i];
            let mut sub = vec![0.0; k];
            let mut diag = vec![0.0; k];
            let mut sup = vec![0.0; k];
            let mut rhs = vec![0.0; k];
            for r in 0..k {
                let i = r + 1;
                let (h0, h1) = (h(i - 1), h(i));
                sub[r] = h0;
                diag[r] = 2.0 * (h0 + h1);
                sup[r] = h1;
                rhs[r] = 6.0 * ((y[i + 1] - y[i]) / h1 - (y[i] - y[i - 1]) / h0);
            }
            let (h0, h1) = (h(0), h(1));
            diag[0] = (h0 + h1) * (h0 + 2.0 * h1) / h1;
            sup[0] = (h1 * h1 - h0 * h0) / h1;
            let (a, b) = (h(n - 3), h(n - 2));
            diag[k - 1] = (a + b) * (2.0 * a + b) / a;
            sub[k - 1] = (a * a - b * b) / a;
            // Thomas algorithm.
            for r in 1..k {
                let w = sub[r] / diag[r - 1];
                diag[r] -= w * sup[r - 1];
                rhs[r] -= w * rhs[r - 1];
            }
            m[k] = rhs[k - 1] / diag[k - 1];
            for r in (0..k - 1).rev() {
                m[r + 1] = (rhs[r] - sup[r] * m[r + 2]) / diag[r];
            }
            m[0] = ((h0 + h1) * m[1] - h0 * m[2]) / h1;
            m[n - 1] = ((a + b) * m[n - 2] - b * m[n - 3]) / a;
        }
        Ok(CubicSpline {
            x: x.to_vec(),
            y: y.to_vec(),
            m,
        })
    }

    /// The knots' span `[x_0, x_{n−1}]`.
    pub fn span(&self) -> (f64, f64) {
        (self.x[0], self.x[self.x.len() - 1])
    }

    /// The interval index `i` with `x_i ≤ t < x_{i+1}` (clamped to the end intervals).
    fn interval(&self, t: f64) -> usize {
        let i = self.x.partition_point(|&xi| xi <= t);
        i.saturating_sub(1).min(self.x.len() - 2)
    }

    /// Value, first and second derivative on interval `i` at `t`.
    fn eval_on(&self, i: usize, t: f64) -> (f64, f64, f64) {
        let h = self.x[i + 1] - self.x[i];
        let u = t - self.x[i];
        let (m0, m1) = (self.m[i], self.m[i + 1]);
        let slope = (self.y[i + 1] - self.y[i]) / h - h * (2.0 * m0 + m1) / 6.0;
        let c3 = (m1 - m0) / (6.0 * h);
        let v = self.y[i] + u * (slope + u * (0.5 * m0 + u * c3));
        let d1 = slope + u * (m0 + 3.0 * u * c3);
        let d2 = m0 + 6.0 * u * c3;
        (v, d1, d2)
    }

    /// `s(t)`; beyond the span the end cubics are continued (callers that must not
    /// extrapolate use [`crate::condition::resample::resample`]).
    pub fn eval(&self, t: f64) -> f64 {
        self.eval_on(self.interval(t), t).0
    }

    /// `(s(t), s'(t), s''(t))`.
    pub fn eval_derivatives(&self, t: f64) -> (f64, f64, f64) {
        self.eval_on(self.interval(t), t)
    }

    /// Evaluate at sorted `ts` into `out` (same length), walking the knots once: `O(n + m)`.
    pub fn eval_sorted(&self, ts: &[f64], out: &mut [f64]) {
        let mut i = 0;
        let last = self.x.len() - 2;
        for (t, o) in ts.iter().zip(out.iter_mut()) {
            while i < last && self.x[i + 1] <= *t {
                i += 1;
            }
            *o = self.eval_on(i, *t).0;
        }
    }
}

/// Linear interpolation of `(x, y)` at sorted `ts` into `out`, continuing the end segments
/// beyond the span. Error `(h²/8) max|f''|`.
///
/// Errors (`Error::BadOption`) as [`CubicSpline::not_a_knot`].
pub fn linear_sorted(x: &[f64], y: &[f64], ts: &[f64], out: &mut [f64]) -> Result<()> {
    check_knots(x, y)?;
    let mut i = 0;
    let last = x.len() - 2;
    for (t, o) in ts.iter().zip(out.iter_mut()) {
        while i < last && x[i + 1] <= *t {
            i += 1;
        }
        let h = x[i + 1] - x[i];
        *o = y[i] + (t - x[i]) * ((y[i + 1] - y[i]) / h);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reproduces_a_cubic_exactly_on_nonuniform_knots() {
        // Not-a-knot splines reproduce any cubic polynomial: value, f' and f'' to 1e-9.
        let f = |t: f64| 1.0 - 2.0 * t + 0.5 * t * t + 0.3 * t * t * t;
        let x: Vec<f64> = [0.0, 0.3, 0.35, 1.0, 1.7, 2.0, 2.9].to_vec();
        let y: Vec<f64> = x.iter().map(|&t| f(t)).collect();
        let s = CubicSpline::not_a_knot(&x, &y).unwrap();
        for k in 0..=60 {
            let t = -0.2 + 3.3 * k as f64 / 60.0;
            let (v, d1, d2) = s.eval_derivatives(t);
            assert!((v - f(t)).abs() < 1e-9, "t={t} {v} {}", f(t));
            assert!((d1 - (-2.0 + t + 0.9 * t * t)).abs() < 1e-9);
            assert!((d2 - (1.0 + 1.8 * t)).abs() < 1e-9);
        }
        // n = 4: the single interpolating cubic.
        let s4 = CubicSpline::not_a_knot(&x[..4], &y[..4]).unwrap();
        assert!((s4.eval(0.7) - f(0.7)).abs() < 1e-9);
        // n = 3: the parabola through the points; n = 2: the line.
        let g = |t: f64| 2.0 + t - 3.0 * t * t;
        let x3 = [0.0, 0.4, 1.0];
        let y3: Vec<f64> = x3.iter().map(|&t| g(t)).collect();
        let s3 = CubicSpline::not_a_knot(&x3, &y3).unwrap();
        assert!((s3.eval(0.7) - g(0.7)).abs() < 1e-12);
        let s2 = CubicSpline::not_a_knot(&[0.0, 2.0], &[1.0, 5.0]).unwrap();
        assert!((s2.eval(0.5) - 2.0).abs() < 1e-12);
    }

    #[test]
    fn rejects_bad_knots() {
        // Never panics on bad input: errors name the problem.
        assert!(CubicSpline::not_a_knot(&[0.0], &[1.0]).is_err());
        assert!(CubicSpline::not_a_knot(&[0.0, 0.0, 1.0], &[1.0, 2.0, 3.0]).is_err());
        assert!(CubicSpline::not_a_knot(&[0.0, f64::NAN], &[1.0, 2.0]).is_err());
        assert!(CubicSpline::not_a_knot(&[0.0, 1.0], &[1.0]).is_err());
    }
}
