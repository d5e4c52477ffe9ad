//! Orientation series: quaternion sign continuity, and angular velocity and acceleration from
//! a sampled unit-quaternion series.
//!
//! For `q(t)` rotating the segment frame into the lab (`v_lab = q v q*`), the lab-frame angular
//! velocity is `ω = 2 q̇ q*` (vector part; the scalar part is `d|q|²/dt = 0`), and
//! `α = dω/dt = 2 q̈ q* + 2 q̇ q̇*`; as `q̇ q̇* = |q̇|²` is real, `α = vec(2 q̈ q*)`.
//! `q̇` and `q̈` come from [`super::derivative::derivatives`] (central differences, `O(h²)`):
//! `|δω| ≤ (h²/3) |q‴|` and `|δα| ≤ (h²/6) |q⁗|` in the interior (the one-sided end formulas
//! are 2 and 11 times worse). For a constant spin `|ω|` this is `|δω| ≈ h² |ω|³ / 24`
//! (relative error `(|ω| h)² / 24`), and `α` is 0 up to rounding in the interior and
//! `|ω|⁵ h³ / 16` at the ends of a run (the one-sided formula's `O(h³)` remainder).

use nalgebra::{Quaternion, Vector3};

use super::derivative::derivatives;

/// Flip quaternion signs (`q` and `−q` are the same rotation) so that consecutive samples of
/// `q = [w, x, y, z]` have a non-negative dot product: the components then vary continuously
/// and can be filtered and interpolated.
pub fn make_continuous(q: &mut [[f64; 4]]) {
    for k in 1..q.len() {
        let (prev, cur) = (q[k - 1], q[k]);
        let dot: f64 = (0..4).map(|c| prev[c] * cur[c]).sum();
        if dot < 0.0 {
            for c in &mut q[k] {
                *c = -*c;
            }
        }
    }
}

/// Lab-frame angular velocity `ω` (rad/s) and acceleration `α` (rad/s²) of the unit-quaternion
/// series `q = [w, x, y, z]` sampled at interval `h` (s), written into `omega` and `alpha`
/// (same length as `q`). NaN where `q` is NaN or its run is shorter than 4 samples.
pub fn angular_kinematics(
    q: &[[f64; 4]],
    h: f64,
    omega: &mut [Vector3<f64>],
    alpha: &mut [Vector3<f64>],
) {
    let n = q.len().min(omega.len()).min(alpha.len());
    let mut dq = [vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]];
    let mut ddq = [vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]];
    let mut col = vec![0.0; n];
    for c in 0..4 {
        for (v, qk) in col.iter_mut().zip(q) {
            *v = qk[c];
        }
        let (d1, d2) = (&mut dq[c], &mut ddq[c]);
        derivatives(&col, h, d1, d2);
    }
    for k in 0..n {
        let conj = Quaternion::new(q[k][0], -q[k][1], -q[k][2], -q[k][3]);
        let qd = Quaternion::new(dq[0][k], dq[1][k], dq[2][k], dq[3][k]);
        let qdd = Quaternion::new(ddq[0][k], ddq[1][k], ddq[2][k], ddq[3][k]);
        omega[k] = (qd * conj).imag() * 2.0;
        alpha[k] = (qdd * conj).imag() * 2.0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sign_flips_are_removed() {
        // q and −q alternate: after make_continuous all dot products are positive.
        let mut q = vec![
            [1.0, 0.0, 0.0, 0.0],
            [-0.99, -0.1, 0.0, 0.0],
            [0.98, 0.2, 0.0, 0.0],
        ];
        make_continuous(&mut q);
        assert!(q[1][0] > 0.0 && q[2][0] > 0.0);
    }
}
