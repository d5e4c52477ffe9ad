//! Static calibration (issue 4, item 4; the equivalent of OpenSim's Scale step), simplified:
//!
//! 1. **Scale.** Per segment with ≥ 2 markers, the factor `s = Σ d_meas·d_nom / Σ d_nom²`
//!    over every marker pair on that segment (the least-squares fit of the measured
//!    inter-marker distances, averaged over the static frames, to the model's nominal ones).
//!    Distances between markers on one rigid segment do not depend on the posture, so the
//!    subject need not stand exactly in the model's standing posture. A segment with fewer
//!    than 2 markers takes its parent's factor (the root: the mean of all factors).
//!    Everything fixed in a segment's frame scales with it: length, CoM, the joint centres in
//!    it (its own `in_child`, its children's `in_parent`), muscle points; inertia by s²
//!    (radii of gyration ∝ length); masses are kept (they come from the body mass).
//!    Muscles' natural lengths are rescaled by the ratio of their straight-line point-path
//!    lengths at the standing posture (new/old).
//! 2. **Place.** Inverse kinematics of every static frame with the scaled model and the
//!    scaled nominal offsets; each marker's offset is then the least-squares placement over
//!    those frames, the mean of `R_sᵀ·(y − o_s)`; a second inverse kinematics with the placed
//!    offsets gives the per-marker residual (RMS over the static frames).

use std::ops::Range;

use nalgebra::{Isometry3, Vector3};
use sha2::{Digest, Sha256};

use super::ik::{IkOptions, IkSolver};
use super::protocol::{MarkerSet, Protocol};
use crate::model::{standing_pose, Model};
use crate::recording::MarkerTrack;
use crate::{Error, Result};

/// The result of a static calibration.
#[derive(Debug, Clone)]
pub struct Calibration {
    /// The scaled subject model.
    pub model: Model,
    /// The markers placed on its segments (offsets in m).
    pub markers: MarkerSet,
    /// Scale factor per segment (new length / old length).
    pub scale: Vec<f64>,
    /// Per marker: RMS distance between model and measured marker over the static frames
    /// after placement, m (NaN for a marker never present).
    pub residual: Vec<f64>,
    /// The static frames used (indices into the track).
    pub frames: Range<usize>,
}

/// Calibrate `model` to the static frames of `track` with times in `time_range` (s, the end
/// included), using `protocol`. Errors when the range has no frame, or no segment has two
/// markers present.
pub fn calibrate(
    model: &Model,
    protocol: &Protocol,
    track: &MarkerTrack,
    time_range: Range<f64>,
    opts: &IkOptions,
) -> Result<Calibration> {
    let nominal = protocol.bind(model)?;
    let first = track.times.partition_point(|&t| t < time_range.start);
    let last = track.times.partition_point(|&t| t <= time_range.end);
    if first >= last {
        return Err(Error::BadOption(format!(
            "static calibration: no marker frame of {} within t = {} … {} s (the track spans {} … {} s)",
            track.topic,
            time_range.start,
            time_range.end,
            track.times.first().copied().unwrap_or(f64::NAN),
            track.times.last().copied().unwrap_or(f64::NAN)
        )));
    }
    let frames = first..last;
    let nm = nominal.len();
    let cols: Vec<Option<usize>> = nominal.names.iter().map(|n| track.index_of(n)).collect();
    let get = |f: usize, k: usize| cols[k].and_then(|c| track.get(f, c));

    // 1. Scale factors from inter-marker distances on each segment.
    let ns = model.segments.len();
    let mut num = vec![0.0; ns];
    let mut den = vec![0.0; ns];
    for a in 0..nm {
        for b in a + 1..nm {
            let s = nominal.segment[a];
            if nominal.segment[b] != s {
                continue;
            }
            let (mut sum, mut c) = (0.0, 0.0);
            for f in frames.clone() {
                if let (Some(ya), Some(yb)) = (get(f, a), get(f, b)) {
                    sum += (ya - yb).norm();
                    c += 1.0;
                }
            }
            if c > 0.0 {
                let dn = (nominal.offset[a] - nominal.offset[b]).norm();
                num[s] += sum / c * dn;
                den[s] += dn * dn;
            }
        }
    }
    let known: Vec<f64> = (0..ns)
        .filter(|&s| den[s] > 0.0)
        .map(|s| num[s] / den[s])
        .collect();
    if known.is_empty() {
        return Err(Error::BadOption(
            "static calibration: no segment has two markers present in the static frames".into(),
        ));
    }
    let mean = known.iter().sum::<f64>() / known.len() as f64;
    let mut scale = vec![mean; ns];
    for s in 0..ns {
        scale[s] = if den[s] > 0.0 {
            num[s] / den[s]
        } else {
            model.segments[s].parent.map_or(mean, |p| scale[p])
        };
    }
    let scaled = scale_model(model, &scale);

    // 2. Place the markers at the solved static poses.
    let mut set = protocol.bind(&scaled)?;
    let nan = Vector3::repeat(f64::NAN);
    let mut measured = vec![nan; nm];
    let load = |f: usize, measured: &mut [Vector3<f64>]| {
        for (k, y) in measured.iter_mut().enumerate() {
            *y = get(f, k).unwrap_or(nan);
        }
    };
    let mut sum = vec![Vector3::zeros(); nm];
    let mut count = vec![0usize; nm];
    {
        let mut solver = IkSolver::new(&scaled, &set, opts.clone())?;
        for f in frames.clone() {
            load(f, &mut measured);
            solver.solve(&measured)?;
            for (k, y) in measured.iter().enumerate() {
                if y.iter().all(|c| c.is_finite()) {
                    let p: &Isometry3<f64> = &solver.poses()[set.segment[k]];
                    sum[k] += p.inverse_transform_point(&(*y).into()).coords;
                    count[k] += 1;
                }
            }
        }
    }
    for k in 0..nm {
        if count[k] > 0 {
            set.offset[k] = sum[k] / count[k] as f64;
        }
    }
    let mut ss = vec![0.0; nm];
    {
        let mut solver = IkSolver::new(&scaled, &set, opts.clone())?;
        for f in frames.clone() {
            load(f, &mut measured);
            solver.solve(&measured)?;
            for (k, y) in measured.iter().enumerate() {
                if y.iter().all(|c| c.is_finite()) {
                    let p = solver.poses()[set.segment[k]].transform_point(&set.offset[k].into());
                    ss[k] += (p.coords - y).norm_squared();
                }
            }
        }
    }
    let residual = (0..nm)
        .map(|k| {
            if count[k] == 0 {
                f64::NAN
            } else {
                (ss[k] / count[k] as f64).sqrt()
            }
        })
        .collect();
    Ok(Calibration {
        model: scaled,
        markers: set,
        scale,
        residual,
        frames,
    })
}

/// Straight-line length of each muscle's point path at the given poses, m.
fn path_lengths(model: &Model, poses: &[Isometry3<f64>]) -> Vec<f64> {
    model
        .muscles
        .iter()
        .map(|m| {
            m.points
                .windows(2)
                .map(|w| {
                    let a = poses[w[0].segment].transform_point(&w[0].local.into());
                    let b = poses[w[1].segment].transform_point(&w[1].local.into());
                    (a - b).norm()
                })
                .sum()
        })
        .collect()
}

/// `model` with segment `s` scaled by `scale[s]` (see the module docs for what scales).
pub fn scale_model(model: &Model, scale: &[f64]) -> Model {
    let mut m = model.clone();
    for (s, seg) in m.segments.iter_mut().enumerate() {
        let k = scale[s];
        seg.length *= k;
        seg.com *= k;
        seg.inertia *= k * k;
    }
    for j in &mut m.joints {
        j.in_parent *= scale[j.parent];
        j.in_child *= scale[j.child];
    }
    let old_len = path_lengths(model, &standing_pose(model));
    for mu in &mut m.muscles {
        for p in &mut mu.points {
            p.local *= scale[p.segment];
        }
    }
    // Keep the feet on the floor: shift the standing root so the lowest segment origin
    // (the toe tips in the standard model) is as high as before.
    let before = standing_pose(model);
    let after = standing_pose(&m);
    let low = |p: &[Isometry3<f64>]| {
        p.iter()
            .map(|x| x.translation.vector.z)
            .fold(f64::INFINITY, f64::min)
    };
    m.standing_root.translation.vector.z += low(&before) - low(&after);
    let new_len = path_lengths(&m, &standing_pose(&m));
    for ((mu, o), n) in m.muscles.iter_mut().zip(&old_len).zip(&new_len) {
        if *o > 0.0 {
            mu.natural_length *= n / o;
        }
    }
    let mut h = Sha256::new();
    h.update(model.data_hash.as_bytes());
    for k in scale {
        h.update(k.to_le_bytes());
    }
    m.data_hash = h.finalize().iter().map(|b| format!("{b:02x}")).collect();
    m
}
