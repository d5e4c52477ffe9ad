//! Force plates as external loads: plate wrench → lab frame, centre of pressure, free moment,
//! and the foot each loaded plate acts on.

use nalgebra::Vector3;

use super::newton_euler::{ExternalWrench, SegmentMotion};
use crate::model::Model;
use crate::recording::PlateGeometry;
use crate::{Error, Result};

/// Default load threshold, N: below this normal force a plate is taken as unloaded (no centre
/// of pressure), as the CoP divides by the normal force and plate noise is a few newtons.
pub const DEFAULT_LOAD_THRESHOLD: f64 = 20.0;

/// A loaded plate's ground reaction in the lab frame, as a force through the centre of
/// pressure plus a free moment about the surface normal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlateLoad {
    /// Index of the plate (in the caller's list of plates).
    pub plate: usize,
    /// Ground reaction force on the body, lab, N.
    pub force: Vector3<f64>,
    /// Centre of pressure on the top surface (plane through the corners), lab, m.
    pub cop: Vector3<f64>,
    /// Unit normal of the top surface, lab, pointing towards the body (normal · force > 0).
    pub normal: Vector3<f64>,
    /// Free moment about the normal through the CoP, N·m (positive counter-clockwise seen
    /// from the body's side).
    pub free_moment: f64,
    /// Moment of the ground reaction about the plate origin, lab, N·m.
    pub moment_at_origin: Vector3<f64>,
}

impl PlateLoad {
    /// The free moment as a lab vector, N·m.
    pub fn free_moment_vector(&self) -> Vector3<f64> {
        self.free_moment * self.normal
    }
}

/// The lab-frame ground reaction of one plate sample.
///
/// `force` and `moment` are the ground reaction on the body in the plate frame, the moment
/// about the plate origin (as in [`crate::recording::PlateTrack`]). Returns `None` when the
/// normal force is below `threshold` (N): the plate carries no load and has no CoP.
///
/// The CoP `p` is the point of the surface where the reaction's moment is along the normal:
/// with `d = p − O`, `h = n·(P₀ − O)` the surface's offset from the origin,
/// `d = (n × M_O + h·F) / (n·F)`, and the free moment `τ = n·(M_O − d × F)`.
pub fn plate_load(
    plate: usize,
    geom: &PlateGeometry,
    force: &Vector3<f64>,
    moment: &Vector3<f64>,
    threshold: f64,
) -> Result<Option<PlateLoad>> {
    if !(threshold.is_finite() && threshold > 0.0) {
        return Err(Error::BadOption(format!(
            "the plate load threshold must be a positive number of newtons, not {threshold}"
        )));
    }
    if !(force.iter().chain(moment.iter()).all(|v| v.is_finite())) {
        return Err(Error::Dynamics(format!(
            "plate {:?}: non-finite force or moment ({force:?}, {moment:?})",
            geom.plate
        )));
    }
    let c = &geom.corners;
    let centre = (c[0] + c[1] + c[2] + c[3]) / 4.0;
    let cross = (c[2] - c[0]).cross(&(c[3] - c[1]));
    let area2 = cross.norm(); // twice the quadrilateral's area, m²
    if !(area2.is_finite() && area2 > 1e-6) {
        return Err(Error::Dynamics(format!(
            "plate {:?}: its corners {c:?} do not span a surface; check the plate geometry",
            geom.plate
        )));
    }
    let rot = geom.rotation.to_rotation_matrix();
    let f = rot * force;
    let m_o = rot * moment;
    let mut n = cross / area2;
    let mut fz = n.dot(&f);
    if fz < 0.0 {
        n = -n;
        fz = -fz;
    }
    if fz < threshold {
        return Ok(None);
    }
    let h = n.dot(&(centre - geom.origin));
    let d = (n.cross(&m_o) + h * f) / fz;
    let free_moment = n.dot(&(m_o - d.cross(&f)));
    Ok(Some(PlateLoad {
        plate,
        force: f,
        cop: geom.origin + d,
        normal: n,
        free_moment,
        moment_at_origin: m_o,
    }))
}

/// Indices of the model's foot segments: those whose name, or a standard segment merged into
/// them, starts with `foot` (`foot_r`, `foot_l`).
pub fn foot_segments(model: &Model) -> Vec<usize> {
    model
        .segments
        .iter()
        .enumerate()
        .filter(|(_, s)| {
            std::iter::once(&s.name)
                .chain(s.merged.iter())
                .any(|n| n.to_ascii_lowercase().starts_with("foot"))
        })
        .map(|(i, _)| i)
        .collect()
}

/// Assign each loaded plate to the foot nearest its CoP and write the loads as external
/// wrenches (force through the CoP plus the free moment) into `out` (cleared first).
///
/// "Nearest" is the distance from the CoP to the foot's long axis: the line segment from its
/// frame origin (the distal joint) to its proximal joint (`Joint::in_child`). Returns, per
/// load, that distance (m), so the caller can flag a plate that no foot is on.
pub fn assign_plates_to_feet(
    model: &Model,
    motion: &[SegmentMotion],
    feet: &[usize],
    loads: &[PlateLoad],
    out: &mut Vec<ExternalWrench>,
    distances: &mut Vec<f64>,
) -> Result<()> {
    out.clear();
    distances.clear();
    if loads.is_empty() {
        return Ok(());
    }
    if feet.is_empty() {
        return Err(Error::Dynamics(format!(
            "model {:?} has no foot segment to put the force-plate loads on",
            model.variant
        )));
    }
    for load in loads {
        let mut best = (usize::MAX, f64::INFINITY);
        for &s in feet {
            let (Some(seg), Some(m)) = (model.segments.get(s), motion.get(s)) else {
                return Err(Error::Dynamics(format!(
                    "foot segment index {s} is not in model {:?} or its motion",
                    model.variant
                )));
            };
            let a = m.origin;
            let b = match seg.joint.and_then(|j| model.joints.get(j)) {
                Some(j) => m.point(&j.in_child),
                None => m.point(&seg.com),
            };
            let d = distance_to_segment(&load.cop, &a, &b);
            if d < best.1 {
                best = (s, d);
            }
        }
        out.push(ExternalWrench {
            segment: best.0,
            point: load.cop,
            force: load.force,
            moment: load.free_moment_vector(),
        });
        distances.push(best.1);
    }
    Ok(())
}

/// Distance from `p` to the line segment `a`–`b`, m.
fn distance_to_segment(p: &Vector3<f64>, a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    let ab = b - a;
    let len2 = ab.norm_squared();
    let s = if len2 > 0.0 {
        ((p - a).dot(&ab) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p - (a + s * ab)).norm()
}
