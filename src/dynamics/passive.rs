//! Joint-angle rates for the passive torques of Eq. 1.
//!
//! Joint angles are the Cardan angles `y–x′–z″` of [`crate::kinematics`]
//! (`q = Ry(θf)·Rx(θa)·Rz(θr)`, the child's rotation from rest in the parent's frame). Their
//! rates follow exactly from the relative angular velocity, `θ̇ = E(θ)⁻¹·ω_rel`, with
//! `ω_rel` in the parent's frame.

use nalgebra::{Matrix3, Vector3};

/// Below this |cos θa| the Cardan sequence is in gimbal lock (adduction at ±90°) and the
/// flexion and rotation rates are not separable.
const GIMBAL_EPS: f64 = 1e-9;

/// The matrix `E(θ)` mapping Cardan-angle rates onto the relative angular velocity in the
/// parent's frame, `ω_rel = E(θ)·θ̇`: its columns are the parent's `y`, the once-rotated `x`
/// and the child's `z` axis.
pub fn cardan_rate_matrix(angles: &[f64; 3]) -> Matrix3<f64> {
    let (sa, ca) = angles[0].sin_cos();
    let (sb, cb) = angles[1].sin_cos();
    Matrix3::new(0.0, ca, sa * cb, 1.0, 0.0, -sb, 0.0, -sa, ca * cb)
}

/// The time derivative `Ė(θ, θ̇)` of [`cardan_rate_matrix`], so that the relative angular
/// acceleration in the parent's frame is `Ė·θ̇ + E·θ̈` (exact, for synthetic motions).
pub fn cardan_rate_matrix_dot(angles: &[f64; 3], rates: &[f64; 3]) -> Matrix3<f64> {
    let (sa, ca) = angles[0].sin_cos();
    let (sb, cb) = angles[1].sin_cos();
    let (da, db) = (rates[0], rates[1]);
    Matrix3::new(
        0.0,
        -sa * da,
        ca * cb * da - sa * sb * db,
        0.0,
        0.0,
        -cb * db,
        0.0,
        -ca * da,
        -sa * cb * da - ca * sb * db,
    )
}

/// Cardan-angle rates `θ̇ = E(θ)⁻¹·ω_rel`, rad/s, from the relative angular velocity
/// `omega_rel` (child minus parent, in the parent's frame, rad/s). Closed-form inverse; in
/// gimbal lock (|cos θa| < 1e-9) the rotation rate is set to 0 and the whole rate about the
/// parent's `y` is given to flexion.
pub fn cardan_rates(angles: &[f64; 3], omega_rel: &Vector3<f64>) -> [f64; 3] {
    let (sa, ca) = angles[0].sin_cos();
    let (sb, cb) = angles[1].sin_cos();
    rates_sc(sa, ca, sb, cb, omega_rel)
}

/// [`cardan_rates`] with the sines and cosines taken from the rotation matrix
/// `R = Ry·Rx·Rz` itself (`sin θa = −R₁₂`, `cos θa·(sin θf, cos θf) = (R₀₂, R₂₂)`), which
/// saves the trigonometric calls per joint; falls back to the angles in gimbal lock.
pub(crate) fn cardan_rates_from_matrix(
    r: &Matrix3<f64>,
    angles: &[f64; 3],
    omega_rel: &Vector3<f64>,
) -> [f64; 3] {
    let cb = (r[(1, 0)] * r[(1, 0)] + r[(1, 1)] * r[(1, 1)]).sqrt();
    if cb < GIMBAL_EPS {
        return cardan_rates(angles, omega_rel);
    }
    rates_sc(r[(0, 2)] / cb, r[(2, 2)] / cb, -r[(1, 2)], cb, omega_rel)
}

fn rates_sc(sa: f64, ca: f64, sb: f64, cb: f64, omega_rel: &Vector3<f64>) -> [f64; 3] {
    let adduction = ca * omega_rel.x - sa * omega_rel.z;
    let cb_rot = sa * omega_rel.x + ca * omega_rel.z;
    let rotation = if cb.abs() < GIMBAL_EPS {
        0.0
    } else {
        cb_rot / cb
    };
    let flexion = omega_rel.y + sb * rotation;
    [flexion, adduction, rotation]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::rotation_from_angles;

    fn cardan(a: [f64; 3]) -> Matrix3<f64> {
        rotation_from_angles(a).to_rotation_matrix().into_inner()
    }

    /// θ̇ = E⁻¹ω_rel against a central difference of the angles along θ(t) = θ0 + v·t
    /// (ω_rel from the difference of the rotation matrices); tolerance 1e-7 rad/s.
    #[test]
    fn rates_match_finite_difference() {
        let th = [0.4, -0.3, 0.9];
        let v = [1.1, -0.7, 2.0];
        let h = 1e-6;
        let at = |t: f64| [th[0] + v[0] * t, th[1] + v[1] * t, th[2] + v[2] * t];
        // ω from Ṙ·Rᵀ by central difference.
        let rd = (cardan(at(h)) - cardan(at(-h))) / (2.0 * h);
        let w = rd * cardan(at(0.0)).transpose();
        let omega = Vector3::new(w[(2, 1)], w[(0, 2)], w[(1, 0)]);
        let rates = cardan_rates(&th, &omega);
        for k in 0..3 {
            assert!((rates[k] - v[k]).abs() < 1e-7, "{rates:?} vs {v:?}");
        }
        // And E maps the rates back onto ω exactly (to round-off).
        let back = cardan_rate_matrix(&th) * Vector3::from(rates);
        assert!((back - omega).norm() < 1e-12);
    }

    /// Ė against a central difference of E along θ(t) = θ0 + v·t (h = 1e-6 s); tolerance 1e-8.
    #[test]
    fn rate_matrix_derivative() {
        let th = [0.4, -0.3, 0.9];
        let v = [1.1, -0.7, 2.0];
        let h = 1e-6;
        let at = |t: f64| [th[0] + v[0] * t, th[1] + v[1] * t, th[2] + v[2] * t];
        let fd = (cardan_rate_matrix(&at(h)) - cardan_rate_matrix(&at(-h))) / (2.0 * h);
        assert!((fd - cardan_rate_matrix_dot(&th, &v)).norm() < 1e-8);
    }

    /// The matrix-based rates equal the angle-based ones (same formula, sines and cosines
    /// read from R); tolerance 1e-12 rad/s.
    #[test]
    fn rates_from_matrix_agree() {
        let th = [0.4, -1.3, 2.9];
        let w = Vector3::new(0.3, -2.0, 1.1);
        let a = cardan_rates(&th, &w);
        let b = cardan_rates_from_matrix(&cardan(th), &th, &w);
        assert!((0..3).all(|k| (a[k] - b[k]).abs() < 1e-12), "{a:?} {b:?}");
    }
}
