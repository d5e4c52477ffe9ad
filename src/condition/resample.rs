//! Resampling a sampled signal at other instants, without extrapolation.
//!
//! Cubic: the not-a-knot spline of [`super::spline`] (error `O(h⁴ f⁗)`, no ringing on smooth
//! filtered data, constants reproduced bit-exactly). Linear: error `(h²/8) max|f''|`.
//! Instants outside the samples' span (beyond a slack of 10⁻⁶ of the mean sample interval,
//! which absorbs clock rounding) get NaN: a channel is never extrapolated.

use super::spline::{linear_sorted, CubicSpline};
use crate::{Error, Result};

/// How samples are interpolated between knots.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Interpolation {
    /// Not-a-knot cubic spline (the default): `O(h⁴)` error, for smooth signals.
    #[default]
    Cubic,
    /// Straight lines between samples: `O(h²)` error, never overshoots (for signals with steps).
    Linear,
}

impl std::str::FromStr for Interpolation {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.trim().to_ascii_lowercase().as_str() {
            "cubic" => Ok(Interpolation::Cubic),
            "linear" => Ok(Interpolation::Linear),
            other => Err(format!(
                "interpolation must be \"cubic\" or \"linear\", not {other:?}"
            )),
        }
    }
}

/// The index range `lo..hi` of sorted `ts` lying within `[a − slack, b + slack]`.
pub fn range_within(ts: &[f64], a: f64, b: f64, slack: f64) -> std::ops::Range<usize> {
    let lo = ts.partition_point(|&t| t < a - slack);
    let hi = ts.partition_point(|&t| t <= b + slack);
    lo..hi.max(lo)
}

/// Interpolate samples `(x, y)` at sorted instants `ts` into `out` (same length as `ts`):
/// NaN outside `[x_0, x_{n−1}]` (see the module docs for the slack).
///
/// Errors (`Error::BadOption`) if `x` and `y` differ in length, have fewer than 2 samples,
/// `x` is not finite and strictly increasing, `ts` is not sorted, or `out` has the wrong
/// length.
pub fn resample(
    x: &[f64],
    y: &[f64],
    ts: &[f64],
    method: Interpolation,
    out: &mut [f64],
) -> Result<()> {
    if out.len() != ts.len() {
        return Err(Error::BadOption(format!(
            "resample: {} instants but an output of {}",
            ts.len(),
            out.len()
        )));
    }
    if ts.iter().any(|t| t.is_nan()) || ts.windows(2).any(|w| w[1] < w[0]) {
        return Err(Error::BadOption(
            "resample: the instants to resample at must be sorted and finite".into(),
        ));
    }
    if x.len() < 2 {
        return Err(Error::BadOption(format!(
            "resample needs at least 2 samples, got {}",
            x.len()
        )));
    }
    let (a, b) = (x[0], x[x.len() - 1]);
    let slack = 1e-6 * (b - a) / (x.len() - 1) as f64;
    let r = range_within(ts, a, b, slack);
    out[..r.start].fill(f64::NAN);
    out[r.end..].fill(f64::NAN);
    let (ts, out) = (&ts[r.clone()], &mut out[r]);
    match method {
        Interpolation::Cubic => CubicSpline::not_a_knot(x, y)?.eval_sorted(ts, out),
        Interpolation::Linear => linear_sorted(x, y, ts, out)?,
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn no_extrapolation() {
        // Instants before the first and after the last sample are NaN; inside, a straight
        // line is reproduced by both methods (exact for linear data, tolerance 1e-12).
        let x = [0.0, 0.1, 0.2, 0.3, 0.4];
        let y: Vec<f64> = x.iter().map(|t| 3.0 * t - 1.0).collect();
        let ts = [-0.05, 0.0, 0.15, 0.4, 0.45];
        for m in [Interpolation::Cubic, Interpolation::Linear] {
            let mut out = [0.0; 5];
            resample(&x, &y, &ts, m, &mut out).unwrap();
            assert!(out[0].is_nan() && out[4].is_nan());
            for k in 1..4 {
                assert!((out[k] - (3.0 * ts[k] - 1.0)).abs() < 1e-12);
            }
        }
        let mut out = [0.0; 2];
        assert!(resample(&x, &y, &[0.2, 0.1], Interpolation::Cubic, &mut out).is_err());
    }
}
