//! Shared builders for the conditioning tests: analytic trajectories and recordings.
#![allow(dead_code)]

use bodyload::recording::{MarkerTrack, PlateTrack, PoseTrack, Recording};
use nalgebra::{UnitQuaternion, Vector3};

/// A sum of sines `Σ A sin(2π f t + φ)` with its analytic derivatives.
#[derive(Clone, Debug)]
pub struct Sines(pub Vec<(f64, f64, f64)>);

impl Sines {
    /// A smooth "human" trajectory: 0.5, 1.3 and 2.1 Hz, 0.2, 0.05 and 0.02 m, plus offset.
    pub fn human(phase: f64) -> Sines {
        Sines(vec![
            (0.2, 0.5, 0.3 + phase),
            (0.05, 1.3, 1.1 + 2.0 * phase),
            (0.02, 2.1, 2.0 - phase),
        ])
    }
    fn w(f: f64) -> f64 {
        2.0 * std::f64::consts::PI * f
    }
    /// The `d`-th derivative at `t`.
    pub fn d(&self, d: u32, t: f64) -> f64 {
        self.0
            .iter()
            .map(|&(a, f, p)| {
                let w = Self::w(f);
                let arg = w * t + p + d as f64 * std::f64::consts::FRAC_PI_2;
                a * w.powi(d as i32) * arg.sin()
            })
            .sum()
    }
    /// An upper bound of `|f^(d)|`: `Σ A (2π f)^d`.
    pub fn bound(&self, d: u32) -> f64 {
        self.0
            .iter()
            .map(|&(a, f, _)| a * Self::w(f).powi(d as i32))
            .sum()
    }
    /// Each component scaled by `g(f)` (a linear filter's response to this sum, phase 0).
    pub fn scaled(&self, g: impl Fn(f64) -> f64) -> Sines {
        Sines(self.0.iter().map(|&(a, f, p)| (a * g(f), f, p)).collect())
    }
}

/// Uniform sample times `t0 + k / rate`, `n` of them.
pub fn uniform(t0: f64, rate: f64, n: usize) -> Vec<f64> {
    (0..n).map(|k| t0 + k as f64 / rate).collect()
}

/// A marker-only recording: marker `m`, coordinate `c` follows `traj[m][c]` (+ `offset`).
pub fn marker_recording(times: &[f64], traj: &[[Sines; 3]]) -> Recording {
    let names: Vec<String> = (0..traj.len()).map(|m| format!("M{m}")).collect();
    let mut positions = Vec::with_capacity(times.len() * traj.len());
    for &t in times {
        for (m, tr) in traj.iter().enumerate() {
            positions.push(Vector3::new(
                tr[0].d(0, t) + m as f64,
                tr[1].d(0, t) + 0.5,
                tr[2].d(0, t) + 1.0,
            ));
        }
    }
    Recording {
        source: "test.mcap".into(),
        markers: Some(MarkerTrack {
            topic: "/markers".into(),
            names,
            times: times.to_vec(),
            positions,
        }),
        ..Default::default()
    }
}

/// A plate track whose force and moment components are given functions of time.
pub fn plate(
    topic: &str,
    times: &[f64],
    f: impl Fn(f64) -> Vector3<f64>,
    m: impl Fn(f64) -> Vector3<f64>,
) -> PlateTrack {
    PlateTrack {
        topic: topic.into(),
        plate: topic.trim_start_matches('/').into(),
        times: times.to_vec(),
        force: times.iter().map(|&t| f(t)).collect(),
        moment: times.iter().map(|&t| m(t)).collect(),
    }
}

/// A one-segment pose track with rotation `q(t)` and origin `o(t)`.
pub fn pose_track(
    times: &[f64],
    q: impl Fn(f64) -> UnitQuaternion<f64>,
    o: impl Fn(f64) -> Vector3<f64>,
) -> PoseTrack {
    PoseTrack {
        topic: "/poses".into(),
        segments: vec!["pelvis".into()],
        times: times.to_vec(),
        origins: times.iter().map(|&t| o(t)).collect(),
        rotations: times.iter().map(|&t| q(t)).collect(),
    }
}
