//! Joint angles, their rates, and the passive joint torques of Eq. 1.
//!
//! Joint angles are Cardan angles `y–x–z` (flexion, adduction, axial rotation) of the child's
//! rotation away from its rest orientation, expressed in the parent's frame:
//! `R = Ry(θf)·Rx(θa)·Rz(θr)`. Their rates follow exactly from the relative angular velocity,
//! `θ̇ = E(θ)⁻¹·ω_rel`, with `ω_rel` in the parent's frame.

use nalgebra::{Matrix3, Vector3};

use crate::model::PassiveElement;

/// Below this |cos θa| the Cardan sequence is in gimbal lock (adduction at ±90°) and the
/// flexion and rotation rates are not separable.
const GIMBAL_EPS: f64 = 1e-9;

/// Cardan angles `[flexion (y), adduction (x), rotation (z)]`, rad, of a rotation matrix
/// `R = Ry(θf)·Rx(θa)·Rz(θr)`. Flexion and rotation lie in (−π, π], adduction in [−π/2, π/2].
pub fn cardan_angles(r: &Matrix3<f64>) -> [f64; 3] {
    // R = [[.., .., sa·cb], [cb·sc, cb·cc, −sb], [.., .., ca·cb]]
    let adduction = (-r[(1, 2)]).atan2((r[(1, 0)].powi(2) + r[(1, 1)].powi(2)).sqrt());
    let flexion = r[(0, 2)].atan2(r[(2, 2)]);
    let rotation = r[(1, 0)].atan2(r[(1, 1)]);
    [flexion, adduction, rotation]
}

/// The matrix `E(θ)` mapping Cardan-angle rates onto the relative angular velocity in the
/// parent's frame, `ω_rel = E(θ)·θ̇`: its columns are the parent's `y`, the once-rotated `x`
/// and the child's `z` axis.
pub fn cardan_rate_matrix(angles: &[f64; 3]) -> Matrix3<f64> {
    let (sa, ca) = angles[0].sin_cos();
    let (sb, cb) = angles[1].sin_cos();
    Matrix3::new(0.0, ca, sa * cb, 1.0, 0.0, -sb, 0.0, -sa, ca * cb)
}

/// Cardan-angle rates `θ̇ = E(θ)⁻¹·ω_rel`, rad/s, from the relative angular velocity
/// `omega_rel` (child minus parent, in the parent's frame, rad/s). Closed-form inverse; in
/// gimbal lock (|cos θa| < 1e-9) the rotation rate is set to 0 and the whole rate about the
/// parent's `y` is given to flexion.
pub fn cardan_rates(angles: &[f64; 3], omega_rel: &Vector3<f64>) -> [f64; 3] {
    let (sa, ca) = angles[0].sin_cos();
    let (sb, cb) = angles[1].sin_cos();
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

/// Passive resistive torque about one joint axis, N·m (Eq. 1):
/// `n_p = k1·exp(−k2(φ − k3)) − k4·exp(−k5(k6 − φ)) − c·φ̇` with `φ = sign·θ + offset`,
/// returned about the model's axis (positive increases θ): `sign·n_p`.
/// `theta` in rad, `theta_dot` in rad/s.
pub fn passive_torque(el: &PassiveElement, theta: f64, theta_dot: f64) -> f64 {
    let phi = el.sign * theta + el.offset;
    let phi_dot = el.sign * theta_dot;
    // Eq. 1
    let n_p = el.k1 * (-el.k2 * (phi - el.k3)).exp()
        - el.k4 * (-el.k5 * (el.k6 - phi)).exp()
        - el.c * phi_dot;
    el.sign * n_p
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Rotation3;

    fn cardan(a: [f64; 3]) -> Matrix3<f64> {
        (Rotation3::from_axis_angle(&Vector3::y_axis(), a[0])
            * Rotation3::from_axis_angle(&Vector3::x_axis(), a[1])
            * Rotation3::from_axis_angle(&Vector3::z_axis(), a[2]))
        .into_inner()
    }

    /// Round trip angles → matrix → angles, away from gimbal lock; tolerance 1e-12 rad.
    #[test]
    fn cardan_round_trip() {
        for a in [
            [0.3, -0.2, 0.7],
            [-1.2, 1.3, -2.9],
            [2.5, -0.4, 0.1],
            [0.0, 0.0, 0.0],
        ] {
            let b = cardan_angles(&cardan(a));
            for k in 0..3 {
                assert!((a[k] - b[k]).abs() < 1e-12, "{a:?} vs {b:?}");
            }
        }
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

    /// Eq. 1 by hand with Table 1's knee coefficients at φ = 0.5 rad, φ̇ = 0.2 rad/s, and its
    /// sign mapping; tolerance 1e-12 N·m.
    #[test]
    fn passive_eq1() {
        let knee = PassiveElement {
            k1: 3.1,
            k2: 5.9,
            k3: -1.92,
            k4: 10.5,
            k5: 11.8,
            k6: 0.10,
            c: 1.72,
            sign: 1.0,
            offset: 0.0,
        };
        let hand = 3.1 * (-5.9f64 * (0.5 + 1.92)).exp()
            - 10.5 * (-11.8f64 * (0.10 - 0.5)).exp()
            - 1.72 * 0.2;
        assert!((passive_torque(&knee, 0.5, 0.2) - hand).abs() < 1e-12);
        // sign −1: θ = −0.5 is φ = 0.5, torque about θ flips.
        let flipped = PassiveElement { sign: -1.0, ..knee };
        assert!((passive_torque(&flipped, -0.5, -0.2) + hand).abs() < 1e-12);
    }
}
