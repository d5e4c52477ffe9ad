//! Synthetic marker trajectories: a protocol's markers carried by the exact walking poses
//! (issue 4, item 2), so that inverse kinematics can be tested against the truth.

use nalgebra::{Isometry3, Rotation3, Translation3, UnitQuaternion, Vector3};

use super::noise::Gaussian;
use super::walking::WalkingTruth;
use crate::kinematics::protocol::MarkerSet;
use crate::recording::MarkerTrack;
use crate::{Error, Result};

/// Topic of the synthetic marker track.
pub const MARKER_TOPIC: &str = "/markers";

/// Segment poses of frame `f` of a walking truth.
pub fn truth_poses(truth: &WalkingTruth, f: usize) -> Vec<Isometry3<f64>> {
    let (m, _) = truth.frame(f);
    m.iter()
        .map(|s| {
            let r =
                UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(s.rotation));
            Isometry3::from_parts(Translation3::from(s.origin), r)
        })
        .collect()
}

/// The markers of `set` (bound to the model the truth was made for) at every frame of the
/// exact walk `truth`: `p = R_s·offset + o_s`, plus independent Gaussian noise of standard
/// deviation `noise_m` (m) per coordinate from a ChaCha8 generator seeded by `seed`
/// ([`Gaussian`]; the same numbers on every machine). Errors if the set refers to a segment
/// the truth does not have or `noise_m` is negative or not finite.
pub fn walking_marker_track(
    set: &MarkerSet,
    truth: &WalkingTruth,
    noise_m: f64,
    seed: u64,
) -> Result<MarkerTrack> {
    if !(noise_m.is_finite() && noise_m >= 0.0) {
        return Err(Error::BadOption(format!(
            "marker noise must be a finite standard deviation ≥ 0 m, not {noise_m}"
        )));
    }
    if let Some(k) = set.segment.iter().position(|&s| s >= truth.n_segments) {
        return Err(Error::BadOption(format!(
            "marker {:?} is on segment {} but the walk has {} segments",
            set.names[k], set.segment[k], truth.n_segments
        )));
    }
    let mut g = Gaussian::new(seed);
    let nf = truth.n_frames();
    let mut positions = Vec::with_capacity(nf * set.len());
    for f in 0..nf {
        let (motion, _) = truth.frame(f);
        for (s, off) in set.segment.iter().zip(&set.offset) {
            let m = &motion[*s];
            let mut p = m.rotation * off + m.origin;
            if noise_m > 0.0 {
                p += Vector3::new(g.sample(), g.sample(), g.sample()) * noise_m;
            }
            positions.push(p);
        }
    }
    Ok(MarkerTrack {
        topic: MARKER_TOPIC.into(),
        names: set.names.clone(),
        times: truth.times.clone(),
        positions,
    })
}
