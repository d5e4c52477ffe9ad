//! The analytic motion of the marker-and-plate synthetic recording: closed-form functions of
//! time with their exact derivatives, kept apart from assembling a [`crate::recording::Recording`].

use std::f64::consts::{PI, TAU};

use nalgebra::{UnitQuaternion, Vector3};

use crate::recording::{PlateGeometry, Sex, Subject};

/// Fundamental frequency of the marker motion, Hz: every marker is periodic with period
/// `1 / BASE_FREQUENCY` = 2 s.
pub const BASE_FREQUENCY: f64 = 0.5;

/// Harmonics of [`BASE_FREQUENCY`] present in the marker trajectories (0.5 to 2.5 Hz, well
/// below the default 6 Hz marker cutoff, so conditioning should keep them).
pub const HARMONICS: [f64; 4] = [1.0, 2.0, 3.0, 5.0];

/// Marker names, in the order of the recording's marker track.
pub const MARKER_NAMES: [&str; 16] = [
    "RASI", "LASI", "RPSI", "LPSI", "RTHI", "RKNE", "RTIB", "RANK", "RHEE", "RTOE", "LTHI", "LKNE",
    "LTIB", "LANK", "LHEE", "LTOE",
];

/// Mean positions of the markers, m, lab frame (a person standing at the lab origin).
const BASE: [[f64; 3]; 16] = [
    [0.12, -0.12, 1.00],
    [0.12, 0.12, 1.00],
    [-0.08, -0.05, 1.02],
    [-0.08, 0.05, 1.02],
    [0.05, -0.15, 0.75],
    [0.02, -0.13, 0.50],
    [0.04, -0.12, 0.30],
    [0.00, -0.12, 0.08],
    [-0.05, -0.10, 0.04],
    [0.15, -0.10, 0.03],
    [0.05, 0.15, 0.75],
    [0.02, 0.13, 0.50],
    [0.04, 0.12, 0.30],
    [0.00, 0.12, 0.08],
    [-0.05, 0.10, 0.04],
    [0.15, 0.10, 0.03],
];

/// Amplitude, m, and phase, rad, of harmonic `h` of coordinate `d` of marker `k`: a fixed,
/// irregular-looking but closed-form table (no randomness: the motion is the same for every
/// seed; the seed only moves noise and gaps).
fn harmonic(k: usize, d: usize, h: usize) -> (f64, f64) {
    let (kf, df, hf) = (k as f64, d as f64, h as f64);
    // Larger along x (the walking direction), smaller vertically, falling with the harmonic.
    let scale = [0.06, 0.02, 0.025][d] / (1.0 + hf);
    let amplitude = scale * (0.6 + 0.4 * (1.7 * kf + 2.3 * df + 0.9 * hf).sin().abs());
    let phase = (0.37 * kf + 1.1 * df + 2.9 * hf) % TAU;
    (amplitude, phase)
}

/// Position (m), velocity (m/s) and acceleration (m/s²) of marker `k` at time `t` (s), lab
/// frame, exact: `p_d(t) = base_d + Σ_h A sin(2π h f₀ t + φ)`. `k` wraps around the marker list.
pub fn analytic_marker(k: usize, t: f64) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
    let k = k % MARKER_NAMES.len();
    let mut p = Vector3::from(BASE[k]);
    let mut v = Vector3::zeros();
    let mut a = Vector3::zeros();
    for d in 0..3 {
        for (h, &mult) in HARMONICS.iter().enumerate() {
            let (amp, phase) = harmonic(k, d, h);
            let w = TAU * mult * BASE_FREQUENCY;
            let (s, c) = (w * t + phase).sin_cos();
            p[d] += amp * s;
            v[d] += amp * w * c;
            a[d] -= amp * w * w * s;
        }
    }
    (p, v, a)
}

/// Plate ids of the synthetic recording.
pub const PLATE_IDS: [&str; 2] = ["FP1", "FP2"];

/// The two plates: 0.6 m × 0.4 m, side by side along x, top surface at z = 0, origin 40 mm
/// below the surface centre. `FP1` has a C3D-like frame (z pointing down into the plate,
/// x along lab x); `FP2` has z up and x turned 90° (along lab y), so both rotations are
/// exercised.
pub fn plate_geometry() -> Vec<PlateGeometry> {
    let centres = [Vector3::new(0.3, 0.0, 0.0), Vector3::new(0.9, 0.0, 0.0)];
    let rotations = [
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), PI),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), PI / 2.0),
    ];
    (0..2)
        .map(|j| {
            let c = centres[j];
            PlateGeometry {
                plate: PLATE_IDS[j].to_string(),
                origin: c - Vector3::new(0.0, 0.0, 0.04),
                rotation: rotations[j],
                corners: [
                    c + Vector3::new(0.3, 0.2, 0.0),
                    c + Vector3::new(-0.3, 0.2, 0.0),
                    c + Vector3::new(-0.3, -0.2, 0.0),
                    c + Vector3::new(0.3, -0.2, 0.0),
                ],
                segment: None,
            }
        })
        .collect()
}

/// The subject of the synthetic recordings: 75 kg, 1.75 m, male.
pub fn subject() -> Subject {
    Subject {
        stature: 1.75,
        mass: 75.0,
        sex: Sex::Male,
    }
}

/// The ground truth of one plate at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlateTruth {
    /// Ground reaction force on the body, lab, N.
    pub force: Vector3<f64>,
    /// Centre of pressure on the top surface, lab, m.
    pub cop: Vector3<f64>,
    /// Free moment about the lab z axis (the surface normal), N·m.
    pub free_moment: f64,
    /// The force in the plate frame, N (what the recording carries).
    pub plate_force: Vector3<f64>,
    /// The moment about the plate origin in the plate frame, N·m (what the recording carries).
    pub plate_moment: Vector3<f64>,
}

/// The analytic wrench of plate `j` (0 or 1) at time `t`, s: a vertical load between 100 and
/// 700 N (always above the 20 N no-load threshold), small shear, a CoP moving smoothly
/// within ±0.1 m × ±0.05 m of the plate centre and a free moment of ±2 N·m; all periodic in
/// the 2 s period of the markers. The plate-frame moment is `M_O = (p − O) × F + τ·ẑ`.
pub fn analytic_plate(j: usize, t: f64) -> PlateTruth {
    let geom = &plate_geometry()[j % 2];
    let ph = if j % 2 == 0 { 0.0 } else { PI };
    let w = TAU * BASE_FREQUENCY;
    let fz = 400.0 + 250.0 * (w * t + ph).sin() + 50.0 * (3.0 * w * t + ph).sin();
    let force = Vector3::new(
        30.0 * (w * t + ph + 0.5).sin(),
        -12.0 * (2.0 * w * t + ph).sin(),
        fz,
    );
    let centre = (geom.corners[0] + geom.corners[2]) / 2.0;
    let cop = centre + Vector3::new(0.1 * (w * t + ph).sin(), 0.05 * (2.0 * w * t).cos(), 0.0);
    let free_moment = 2.0 * (w * t + 1.0).sin();
    let m_o = (cop - geom.origin).cross(&force) + Vector3::new(0.0, 0.0, free_moment);
    let inv = geom.rotation.inverse();
    PlateTruth {
        force,
        cop,
        free_moment,
        plate_force: inv * force,
        plate_moment: inv * m_o,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The analytic velocity and acceleration are the derivatives of the position: central
    /// differences with h = 1e-5 s (truncation h²/6·Σ A ω⁴ ≈ 2e-8, round-off ~1e-11 for the
    /// first differences, ~1e-5 for the second difference of p), tolerances 1e-6 and 1e-3.
    #[test]
    fn marker_derivatives_are_consistent() {
        let h = 1e-5;
        for k in 0..MARKER_NAMES.len() {
            for &t in &[0.0, 0.37, 1.9] {
                let (p0, v0, a0) = analytic_marker(k, t);
                let (pp, vp, _) = analytic_marker(k, t + h);
                let (pm, vm, _) = analytic_marker(k, t - h);
                assert!(((pp - pm) / (2.0 * h) - v0).norm() < 1e-6);
                assert!(((vp - vm) / (2.0 * h) - a0).norm() < 1e-6);
                assert!(((pp - 2.0 * p0 + pm) / (h * h) - a0).norm() < 1e-3);
            }
        }
    }

    /// Periodic with the 2 s period; tolerance 1e-12 m.
    #[test]
    fn markers_are_periodic() {
        for k in 0..MARKER_NAMES.len() {
            let (a, _, _) = analytic_marker(k, 0.3);
            let (b, _, _) = analytic_marker(k, 0.3 + 1.0 / BASE_FREQUENCY);
            assert!((a - b).norm() < 1e-12);
        }
    }
}
