//! Gaps in a sampled signal: finding them, and filling short interior ones.
//!
//! A gap is a maximal run of missing samples. Its length, compared with the maximum gap to
//! fill, is the unobserved interval between the valid samples on either side
//! (`t_after − t_before`; for a run of `m` missing samples at interval `h`, `(m + 1) h`).
//! Gaps at the start or end of a recording have a valid sample on one side only and are never
//! filled (that would be extrapolation).
//!
//! Filling (cubic): a not-a-knot cubic spline through the [`GAP_CONTEXT`] nearest valid
//! samples on each side, evaluated across the gap. Its error for a gap of length `L` in a
//! smooth signal is of the order of the spline bound `(5/384) L⁴ max|f⁗|` (the gap is the
//! spline's widest interval). Linear: the chord between the two neighbours, error
//! `(L²/8) max|f''|`.

use super::resample::Interpolation;
use super::spline::{linear_sorted, CubicSpline};
use crate::Result;

/// Valid samples used on each side of a gap by the cubic fill.
pub const GAP_CONTEXT: usize = 4;

/// A maximal run of missing samples, indices `first..=last`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Gap {
    /// Index of the first missing sample.
    pub first: usize,
    /// Index of the last missing sample.
    pub last: usize,
}

impl Gap {
    /// Whether there is a valid sample on both sides (`n` = number of samples).
    pub fn is_interior(&self, n: usize) -> bool {
        self.first > 0 && self.last + 1 < n
    }
    /// The unobserved interval `t_after − t_before`, s; `None` for a gap at either end.
    pub fn length(&self, times: &[f64]) -> Option<f64> {
        self.is_interior(times.len())
            .then(|| times[self.last + 1] - times[self.first - 1])
    }
}

/// The gaps (maximal runs of `false`) of a validity mask, in order.
pub fn find_gaps(valid: &[bool]) -> Vec<Gap> {
    let mut gaps = Vec::new();
    let mut i = 0;
    while i < valid.len() {
        if valid[i] {
            i += 1;
            continue;
        }
        let first = i;
        while i < valid.len() && !valid[i] {
            i += 1;
        }
        gaps.push(Gap { first, last: i - 1 });
    }
    gaps
}

/// Fill the interior gap `gap` of every column in `cols` (each `times.len()` long) from the
/// originally valid samples (`valid`) around it, by `method` (see the module docs).
/// `knots` and `vals` are scratch buffers. A gap at either end is left untouched.
///
/// Errors (`Error::BadOption`) only if `times` is not strictly increasing.
pub fn fill_gap(
    times: &[f64],
    valid: &[bool],
    gap: Gap,
    method: Interpolation,
    cols: &mut [Vec<f64>],
    knots: &mut Vec<usize>,
    vals: &mut Vec<f64>,
) -> Result<()> {
    let n = times.len();
    if !gap.is_interior(n) || valid.len() != n || cols.iter().any(|c| c.len() != n) {
        return Ok(());
    }
    let context = match method {
        Interpolation::Cubic => GAP_CONTEXT,
        Interpolation::Linear => 1,
    };
    knots.clear();
    knots.extend(
        (0..gap.first)
            .rev()
            .filter(|&i| valid[i])
            .take(context)
            .collect::<Vec<_>>()
            .into_iter()
            .rev(),
    );
    knots.extend((gap.last + 1..n).filter(|&i| valid[i]).take(context));
    let x: Vec<f64> = knots.iter().map(|&i| times[i]).collect();
    let ts = &times[gap.first..=gap.last];
    for col in cols.iter_mut() {
        vals.clear();
        vals.extend(knots.iter().map(|&i| col[i]));
        let out = &mut col[gap.first..=gap.last];
        match method {
            Interpolation::Cubic => CubicSpline::not_a_knot(&x, vals)?.eval_sorted(ts, out),
            Interpolation::Linear => linear_sorted(&x, vals, ts, out)?,
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_gaps_and_fills_a_cubic_exactly() {
        // A cubic polynomial is reproduced exactly by the not-a-knot fill (tolerance 1e-9);
        // end gaps are left NaN.
        let times: Vec<f64> = (0..20).map(|k| k as f64 * 0.01).collect();
        let f = |t: f64| 0.2 + t - 3.0 * t * t + 5.0 * t * t * t;
        let mut col: Vec<f64> = times.iter().map(|&t| f(t)).collect();
        let valid: Vec<bool> = (0..20).map(|k| !(k < 2 || (8..12).contains(&k))).collect();
        for (v, ok) in col.iter_mut().zip(&valid) {
            if !ok {
                *v = f64::NAN;
            }
        }
        let gaps = find_gaps(&valid);
        assert_eq!(
            gaps,
            vec![Gap { first: 0, last: 1 }, Gap { first: 8, last: 11 }]
        );
        assert_eq!(gaps[0].length(&times), None);
        assert!((gaps[1].length(&times).unwrap() - 0.05).abs() < 1e-12);
        let mut cols = vec![col];
        let (mut k, mut v) = (Vec::new(), Vec::new());
        for g in gaps {
            fill_gap(
                &times,
                &valid,
                g,
                Interpolation::Cubic,
                &mut cols,
                &mut k,
                &mut v,
            )
            .unwrap();
        }
        assert!(cols[0][0].is_nan() && cols[0][1].is_nan());
        for i in 8..12 {
            assert!((cols[0][i] - f(times[i])).abs() < 1e-9);
        }
    }
}
