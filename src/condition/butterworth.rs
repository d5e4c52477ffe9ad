//! Zero-lag Butterworth low-pass: a 2nd-order Butterworth section run forward and backward
//! (4th-order magnitude, zero phase), designed by the bilinear transform with frequency
//! pre-warping, with Winter's cutoff correction for the double pass and odd-reflection edge
//! padding with steady-state initial conditions (the scheme of scipy's `filtfilt`,
//! `padtype='odd'`).
//!
//! The correction is applied in the pre-warped domain, as Winter does
//! (`K = tan(π f_c/f_s) / C`, `C = (2^(1/2) − 1)^(1/4)`), so the double pass is −3 dB exactly at
//! `f_c`. The combined amplitude response is exactly
//! `|H(f)|² = 1 / (1 + (tan(π f/f_s) / K)⁴)` — the analog `1 / (1 + (f/f_d)⁴)` with
//! `f_d = f_c / C`, warped by the bilinear transform, from which it differs by
//! `O((f/f_s)²)` relative. Edge transients decay to below 10⁻⁹ of the
//! initial mismatch inside the padding (pad = 3 × the 10⁻³ settling length) when the run is
//! long enough; a constant or a straight line passes through unchanged (odd reflection
//! continues linear trends, the steady-state start absorbs the offset).

use crate::{Error, Result};

/// Winter's correction for a 2nd-order filter run twice: the single-pass design cutoff is
/// `f_c / C` with `C = (2^(1/2) − 1)^(1/4) ≈ 0.802`, so that the double pass is −3 dB at `f_c`
/// (Winter, *Biomechanics and Motor Control of Human Movement*, 4th ed., §3.4.4.3).
pub fn double_pass_correction() -> f64 {
    (2f64.sqrt() - 1.0).powf(0.25)
}

/// One second-order IIR section, `H(z) = (b0 + b1 z⁻¹ + b2 z⁻²) / (1 + a1 z⁻¹ + a2 z⁻²)`,
/// run in transposed direct form II.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Biquad {
    /// Numerator `b0, b1, b2`.
    pub b: [f64; 3],
    /// Denominator `a1, a2` (`a0 = 1`).
    pub a: [f64; 2],
}

impl Biquad {
    /// 2nd-order Butterworth low-pass with its −3 dB point at `cutoff_hz` for samples at
    /// `rate_hz`: analog prototype `1 / (s² + √2 s + 1)`, bilinear transform with the cutoff
    /// pre-warped (`K = tan(π f_c / f_s)`), so the digital −3 dB point is exactly `f_c`.
    ///
    /// Errors (`Error::BadOption`) unless `0 < cutoff_hz < rate_hz / 2` (both finite).
    pub fn butterworth_lowpass(cutoff_hz: f64, rate_hz: f64) -> Result<Biquad> {
        if !(rate_hz.is_finite() && rate_hz > 0.0) {
            return Err(Error::BadOption(format!(
                "low-pass: sample rate {rate_hz} Hz must be positive and finite"
            )));
        }
        if !(cutoff_hz.is_finite() && cutoff_hz > 0.0 && cutoff_hz < 0.5 * rate_hz) {
            return Err(Error::BadOption(format!(
                "low-pass cutoff {cutoff_hz} Hz must be positive and below the Nyquist \
                 frequency {} Hz of a {rate_hz} Hz signal; choose a lower cutoff or turn filtering off",
                0.5 * rate_hz
            )));
        }
        Ok(Biquad::from_warped(
            (std::f64::consts::PI * cutoff_hz / rate_hz).tan(),
        ))
    }

    /// The Butterworth section for a pre-warped analog cutoff `k = tan(π f / f_s)` (`k > 0`).
    fn from_warped(k: f64) -> Biquad {
        let s2 = std::f64::consts::SQRT_2;
        let norm = 1.0 / (1.0 + s2 * k + k * k);
        let b0 = k * k * norm;
        Biquad {
            b: [b0, 2.0 * b0, b0],
            a: [2.0 * (k * k - 1.0) * norm, (1.0 - s2 * k + k * k) * norm],
        }
    }

    /// Gain at zero frequency, `Σb / (1 + Σa)`.
    pub fn dc_gain(&self) -> f64 {
        (self.b[0] + self.b[1] + self.b[2]) / (1.0 + self.a[0] + self.a[1])
    }

    /// `|H(e^{jω})|` at frequency `f_hz` for samples at `rate_hz`.
    pub fn gain(&self, f_hz: f64, rate_hz: f64) -> f64 {
        let w = 2.0 * std::f64::consts::PI * f_hz / rate_hz;
        let (c1, s1) = (w.cos(), -w.sin());
        let (c2, s2) = ((2.0 * w).cos(), -(2.0 * w).sin());
        let num = (
            self.b[0] + self.b[1] * c1 + self.b[2] * c2,
            self.b[1] * s1 + self.b[2] * s2,
        );
        let den = (
            1.0 + self.a[0] * c1 + self.a[1] * c2,
            self.a[0] * s1 + self.a[1] * s2,
        );
        (num.0.hypot(num.1)) / (den.0.hypot(den.1))
    }

    /// Samples for the impulse response's envelope to fall to 10⁻³: `ln 10³ / −ln r`, where
    /// `r` is the pole radius (`r² = a2` for complex poles, the larger root otherwise).
    pub fn settling_samples(&self) -> usize {
        let (a1, a2) = (self.a[0], self.a[1]);
        let disc = a1 * a1 - 4.0 * a2;
        let r = if disc < 0.0 {
            a2.sqrt()
        } else {
            0.5 * (a1.abs() + disc.sqrt())
        };
        if !(r.is_finite() && r > 0.0 && r < 1.0) {
            return 1;
        }
        ((1e3f64).ln() / -r.ln()).ceil().max(1.0) as usize
    }

    /// The filter state of a unit step in steady state (scipy's `lfilter_zi`), so that a run
    /// that starts at value `x0` starts from state `x0 · zi` with no transient.
    pub fn steady_state(&self) -> [f64; 2] {
        let g = self.dc_gain();
        let z2 = self.b[2] - self.a[1] * g;
        let z1 = self.b[1] - self.a[0] * g + z2;
        [z1, z2]
    }

    /// Filter `x` forward in place from state `x[0] · zi`.
    pub fn forward(&self, x: &mut [f64]) {
        let Some(&x0) = x.first() else { return };
        let zi = self.steady_state();
        let (mut z1, mut z2) = (zi[0] * x0, zi[1] * x0);
        let [b0, b1, b2] = self.b;
        let [a1, a2] = self.a;
        for v in x.iter_mut() {
            let xi = *v;
            let y = b0 * xi + z1;
            z1 = b1 * xi - a1 * y + z2;
            z2 = b2 * xi - a2 * y;
            *v = y;
        }
    }

    /// Filter `x` backward (last sample first) in place from state `x[n−1] · zi`.
    pub fn backward(&self, x: &mut [f64]) {
        let Some(&xn) = x.last() else { return };
        let zi = self.steady_state();
        let (mut z1, mut z2) = (zi[0] * xn, zi[1] * xn);
        let [b0, b1, b2] = self.b;
        let [a1, a2] = self.a;
        for v in x.iter_mut().rev() {
            let xi = *v;
            let y = b0 * xi + z1;
            z1 = b1 * xi - a1 * y + z2;
            z2 = b2 * xi - a2 * y;
            *v = y;
        }
    }
}

/// A zero-lag low-pass whose double pass is −3 dB at `cutoff_hz`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ZeroLagLowPass {
    /// The section run each way (designed at [`Self::design_cutoff_hz`]).
    pub section: Biquad,
    /// The requested cutoff of the double pass, Hz.
    pub cutoff_hz: f64,
    /// The single-pass −3 dB frequency, Hz: `(f_s/π) atan(tan(π f_c/f_s) / C)`, which is
    /// `f_c / C` ([`double_pass_correction`]) up to the bilinear warping.
    pub design_cutoff_hz: f64,
    /// Sample rate, Hz.
    pub rate_hz: f64,
}

impl ZeroLagLowPass {
    /// Design for cutoff `cutoff_hz` (of the double pass) at `rate_hz`.
    ///
    /// Errors (`Error::BadOption`) unless `0 < cutoff_hz < rate_hz / 2` (both finite).
    pub fn new(cutoff_hz: f64, rate_hz: f64) -> Result<Self> {
        // Validates the cutoff and rate.
        Biquad::butterworth_lowpass(cutoff_hz, rate_hz)?;
        let k = (std::f64::consts::PI * cutoff_hz / rate_hz).tan() / double_pass_correction();
        let section = Biquad::from_warped(k);
        let design = k.atan() * rate_hz / std::f64::consts::PI;
        Ok(ZeroLagLowPass {
            section,
            cutoff_hz,
            design_cutoff_hz: design,
            rate_hz,
        })
    }

    /// Amplitude gain of the double pass at `f_hz`, `|H(e^{jω})|²` (exact for the digital
    /// filter; equals `1/(1 + (f/f_d)⁴)`, `f_d = f_c / C`, up to the bilinear warping).
    pub fn gain(&self, f_hz: f64) -> f64 {
        self.section.gain(f_hz, self.rate_hz).powi(2)
    }

    /// The shortest run this filter treats honestly: one 10⁻³ settling length of the section
    /// (at least 4 samples). Shorter runs are left unfiltered by [`crate::condition`].
    pub fn min_run(&self) -> usize {
        self.section.settling_samples().max(4)
    }

    /// Padding each side for a run of `n` samples: 3 × the settling length (at least 9, like
    /// scipy's `3·max(len(a), len(b))`), clamped to `n − 1` (odd reflection needs `pad < n`).
    pub fn pad_len(&self, n: usize) -> usize {
        (3 * self.section.settling_samples())
            .max(9)
            .min(n.saturating_sub(1))
    }

    /// Filter `x` in place, forward then backward, with odd-reflection padding; `scratch` is
    /// reused between calls (no allocation once it is large enough). Runs of fewer than 2
    /// samples are returned unchanged.
    pub fn apply(&self, x: &mut [f64], scratch: &mut Vec<f64>) {
        let n = x.len();
        if n < 2 {
            return;
        }
        let pad = self.pad_len(n);
        scratch.clear();
        scratch.reserve(n + 2 * pad);
        // Odd reflection about the end values, x[-i] = 2 x[0] − x[i], continues linear trends
        // but turns the end's curvature over (x'' → −x''), which drives the filtered
        // acceleration to zero at the ends. Adding back 2·c₂·i², with c₂ the end's quadratic
        // coefficient (least squares over one settling length), makes the padding continue
        // any quadratic exactly, so the edge keeps its acceleration (departure from scipy's
        // plain odd padding; constants and ramps are padded exactly as before). The fit spans
        // a quarter settling length: short enough for a quadratic to follow gait harmonics
        // (on the synthetic walk it cut the edge residual from 0.19 to 0.02–0.045 × body
        // weight), long enough to average noise.
        let w = (self.section.settling_samples() / 4).max(5).min(n);
        let c2_first = quadratic_coefficient(x[..w].iter().copied());
        let c2_last = quadratic_coefficient(x[n - w..].iter().rev().copied());
        let (first, last) = (x[0], x[n - 1]);
        scratch.extend((1..=pad).rev().map(|i| {
            let fi = i as f64;
            2.0 * first - x[i] + 2.0 * c2_first * fi * fi
        }));
        scratch.extend_from_slice(x);
        scratch.extend((1..=pad).map(|i| {
            let fi = i as f64;
            2.0 * last - x[n - 1 - i] + 2.0 * c2_last * fi * fi
        }));
        self.section.forward(scratch);
        self.section.backward(scratch);
        x.copy_from_slice(&scratch[pad..pad + n]);
    }
}

/// The coefficient c₂ of the least-squares quadratic c₀ + c₁·i + c₂·i² through the samples
/// `y_0, y_1, …` (at i = 0, 1, …); 0 for fewer than 3 samples.
fn quadratic_coefficient(y: impl Iterator<Item = f64>) -> f64 {
    // Normal equations of the fit, accumulated in one pass.
    let (mut s, mut sy) = ([0.0f64; 5], [0.0f64; 3]);
    let mut n = 0usize;
    for (i, v) in y.enumerate() {
        let t = i as f64;
        let mut p = 1.0;
        for (k, sk) in s.iter_mut().enumerate() {
            *sk += p;
            if k < 3 {
                sy[k] += p * v;
            }
            p *= t;
        }
        n += 1;
    }
    if n < 3 {
        return 0.0;
    }
    let a = nalgebra::Matrix3::new(s[0], s[1], s[2], s[1], s[2], s[3], s[2], s[3], s[4]);
    a.lu()
        .solve(&nalgebra::Vector3::new(sy[0], sy[1], sy[2]))
        .map(|c| c.z)
        .unwrap_or(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn design_is_minus_3db_at_cutoff_and_unit_at_dc() {
        // Bilinear design with pre-warping: single pass is exactly 1/√2 at its design cutoff,
        // the double pass exactly 1/√2 at the requested cutoff; DC gain 1. Tolerance 1e-12.
        let f = ZeroLagLowPass::new(6.0, 100.0).unwrap();
        assert!((f.section.dc_gain() - 1.0).abs() < 1e-12);
        let single = f.section.gain(f.design_cutoff_hz, 100.0);
        assert!((single - 0.5f64.sqrt()).abs() < 1e-12, "{single}");
        assert!(
            (f.gain(6.0) - 0.5f64.sqrt()).abs() < 1e-12,
            "{}",
            f.gain(6.0)
        );
    }

    /// A pure parabola x = t² (constant acceleration 2) is low-frequency content: the padding
    /// continues it exactly, so the filtered signal keeps its curvature up to the ends (plain
    /// odd reflection would bend it flat there). Tolerance: 1e-6 of the signal's range.
    #[test]
    fn parabola_keeps_its_curvature_at_the_ends() {
        let f = ZeroLagLowPass::new(6.0, 100.0).unwrap();
        let h = 0.01;
        let mut x: Vec<f64> = (0..200).map(|i| (i as f64 * h).powi(2)).collect();
        let truth = x.clone();
        let mut scratch = Vec::new();
        f.apply(&mut x, &mut scratch);
        for (a, b) in x.iter().zip(&truth) {
            assert!((a - b).abs() < 1e-6 * 4.0, "{a} vs {b}");
        }
        let acc0 = (x[2] - 2.0 * x[1] + x[0]) / (h * h);
        assert!((acc0 - 2.0).abs() < 1e-3, "edge acceleration {acc0}");
    }

    /// White noise of unit variance through the filter: the padding's curvature correction
    /// must not amplify noise at the ends. Odd reflection (scipy's, and ours) pins the
    /// filtered end to the end sample, so an end sample keeps about its raw noise (RMS ≈ 1,
    /// measured 0.99 with and without the correction) while the interior's falls to
    /// ≈ √(B/f_N) ≈ 0.38; the bound 1.1 says the correction adds no amplification of its
    /// own. Over 400 records (±3.5 % sampling spread on the RMS).
    #[test]
    fn padding_does_not_amplify_noise_at_the_ends() {
        let f = ZeroLagLowPass::new(6.0, 100.0).unwrap();
        let mut state: u64 = 0x9E37_79B9_7F4A_7C15;
        let mut uniform = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 11) as f64 + 0.5) / (1u64 << 53) as f64
        };
        let (mut sum_end, mut sum_mid, mut count) = (0.0, 0.0, 0.0);
        let mut scratch = Vec::new();
        for _ in 0..400 {
            let mut x: Vec<f64> = (0..300)
                .map(|_| {
                    let (u1, u2) = (uniform(), uniform());
                    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
                })
                .collect();
            f.apply(&mut x, &mut scratch);
            sum_end += x[0] * x[0] + x[299] * x[299];
            sum_mid += x[150] * x[150] * 2.0;
            count += 2.0;
        }
        let (rms_end, rms_mid) = ((sum_end / count).sqrt(), (sum_mid / count).sqrt());
        assert!(rms_end < 1.1, "end RMS {rms_end} (interior {rms_mid})");
        assert!(rms_mid < 0.45, "interior RMS {rms_mid}");
    }

    #[test]
    fn rejects_cutoff_above_nyquist() {
        // 55 Hz at 100 Hz: above the Nyquist frequency 50 Hz → error that names the limit.
        let e = ZeroLagLowPass::new(55.0, 100.0).unwrap_err().to_string();
        assert!(e.contains("Nyquist") && e.contains("50"), "{e}");
        assert!(ZeroLagLowPass::new(f64::NAN, 100.0).is_err());
        assert!(ZeroLagLowPass::new(6.0, 0.0).is_err());
    }
}
