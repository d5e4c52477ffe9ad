//! The recursive Newton–Euler pass (Eq. 2–3) in the lab frame, allocation-free per frame.

use nalgebra::{Matrix3, Vector3};

use super::passive::cardan_rates_from_matrix;
use crate::kinematics::angles_from_matrix;
use crate::model::{passive_torque, Model, Segment};
use crate::{Error, Result};

/// One segment's motion at one instant, lab frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentMotion {
    /// Rotation from the segment frame to the lab frame (the paper's `T_i`).
    pub rotation: Matrix3<f64>,
    /// The segment frame's origin in the lab, m.
    pub origin: Vector3<f64>,
    /// Angular velocity, lab frame, rad/s.
    pub omega: Vector3<f64>,
    /// Angular acceleration, lab frame, rad/s².
    pub alpha: Vector3<f64>,
    /// Acceleration of the segment frame's origin, lab frame, m/s².
    pub origin_acc: Vector3<f64>,
}

impl SegmentMotion {
    /// A segment at rest at a pose.
    pub fn at_rest(rotation: Matrix3<f64>, origin: Vector3<f64>) -> Self {
        SegmentMotion {
            rotation,
            origin,
            omega: Vector3::zeros(),
            alpha: Vector3::zeros(),
            origin_acc: Vector3::zeros(),
        }
    }

    /// Position, lab, m, of a point given in the segment frame.
    pub fn point(&self, local: &Vector3<f64>) -> Vector3<f64> {
        self.origin + self.rotation * local
    }

    /// Acceleration, lab, m/s², of a point fixed in the segment, given in the segment frame:
    /// `a = a_o + α×r + ω×(ω×r)`, `r = T·local`.
    pub fn point_acc(&self, local: &Vector3<f64>) -> Vector3<f64> {
        let r = self.rotation * local;
        self.origin_acc + self.alpha.cross(&r) + self.omega.cross(&self.omega.cross(&r))
    }
}

/// An external load on one segment, lab frame: a force through a point plus a free couple.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExternalWrench {
    /// Index of the segment it acts on.
    pub segment: usize,
    /// Point of application (e.g. the centre of pressure), lab, m.
    pub point: Vector3<f64>,
    /// Force on the body, lab, N.
    pub force: Vector3<f64>,
    /// Free couple on the body, lab, N·m (e.g. a plate's free moment).
    pub moment: Vector3<f64>,
}

/// The loads at one joint at one instant. See the module docs for the sign conventions.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointLoad {
    /// Joint centre, lab, m (from the child's pose and `Joint::in_child`).
    pub centre: Vector3<f64>,
    /// Reaction force on the child from the parent, lab, N.
    pub force: Vector3<f64>,
    /// Net joint torque on the child from the parent about the joint centre, lab, N·m.
    pub torque: Vector3<f64>,
    /// Net torque on the parent's axes `[flexion (y), adduction (x), rotation (z)]`, N·m.
    pub torque_axes: [f64; 3],
    /// Cardan joint angles `[flexion, adduction, rotation]`, rad.
    pub angles: [f64; 3],
    /// Their rates, rad/s (`θ̇ = E(θ)⁻¹ ω_rel`).
    pub rates: [f64; 3],
    /// Passive torque per axis (Eq. 1), N·m; 0 where the joint has no element.
    pub passive: [f64; 3],
    /// Passive torque as a lab vector, N·m.
    pub passive_lab: Vector3<f64>,
    /// Muscular torque per axis = net − passive, N·m.
    pub muscular: [f64; 3],
    /// Muscular torque as a lab vector, N·m.
    pub muscular_lab: Vector3<f64>,
}

/// The wrench left on the residual segment (see [`DynamicsFrame::set_residual_segment`]):
/// what the environment would have to add to the body for the motion and the external loads
/// to be consistent (0 for perfect data). Its force and its moment about the whole-body
/// centre of mass are the body's total wrench imbalance, the same whichever segment carries
/// it; only the joint loads on the path between the root and that segment depend on the
/// choice (and then only when the data are inconsistent).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Residual {
    /// Index of the segment it was left on.
    pub segment: usize,
    /// Residual force, lab, N.
    pub force: Vector3<f64>,
    /// Residual moment about the whole-body centre of mass, lab, N·m.
    pub moment: Vector3<f64>,
    /// The whole-body centre of mass, lab, m.
    pub com: Vector3<f64>,
}

/// Output and workspace of [`inverse_dynamics`] for one model: built once, reused every frame
/// (no allocation per frame). [`DynamicsFrame::new`] leaves the residual on the pelvis when
/// the model has one (else on the root); [`DynamicsFrame::set_residual_segment`] changes it.
#[derive(Debug, Clone)]
pub struct DynamicsFrame {
    /// Per joint, in the order of `Model::joints`.
    pub joints: Vec<JointLoad>,
    /// The residual, on the segment chosen with [`DynamicsFrame::set_residual_segment`].
    pub residual: Residual,
    /// Per segment, its centre of mass, lab, m.
    pub com: Vec<Vector3<f64>>,
    /// Compute joint angles and rates at every joint (default). When false, only at joints
    /// with a passive element (Eq. 1 needs them); elsewhere `angles` and `rates` are NaN —
    /// for callers that have the angles from kinematics already and want the speed.
    pub all_angles: bool,
    /// Per segment, `T·com`: the CoM's offset from the frame origin, lab, m.
    com_off: Vec<Vector3<f64>>,
    /// Force on each segment from its children and the external loads, lab, N.
    acc_force: Vec<Vector3<f64>>,
    /// Their moment about the segment's centre of mass, lab, N·m.
    acc_moment: Vec<Vector3<f64>>,
    /// Per joint, `restᵀ` as a matrix (precomputed).
    rest_t: Vec<Matrix3<f64>>,
    /// The segments from the root to the residual segment, root first (precomputed).
    path: Vec<usize>,
    /// Per segment, whether it is on `path`.
    on_path: Vec<bool>,
}

impl DynamicsFrame {
    /// Workspace for `model`. Fails if the model's tree is not ordered parents before
    /// children or its joint indices are inconsistent (the recursion relies on both).
    pub fn new(model: &Model) -> Result<Self> {
        let n = model.segments.len();
        if n == 0 {
            return Err(Error::Dynamics(format!(
                "model {:?} has no segments",
                model.variant
            )));
        }
        for (i, seg) in model.segments.iter().enumerate() {
            match (i, seg.parent, seg.joint) {
                (0, None, None) => {}
                (0, _, _) => {
                    return Err(Error::Dynamics(format!(
                        "root segment {:?} must have no parent and no joint",
                        seg.name
                    )))
                }
                (_, Some(p), Some(j)) if p < i && j < model.joints.len() => {
                    let joint = &model.joints[j];
                    if joint.parent != p || joint.child != i {
                        return Err(Error::Dynamics(format!(
                            "joint {:?} connects segments {}→{}, but segment {:?} (index {i}) \
                             names parent {p} and that joint",
                            joint.name, joint.parent, joint.child, seg.name
                        )));
                    }
                }
                _ => {
                    return Err(Error::Dynamics(format!(
                        "segment {:?} (index {i}) needs a parent listed before it and a valid \
                         joint index",
                        seg.name
                    )))
                }
            }
        }
        let mut frame = DynamicsFrame {
            joints: vec![JointLoad::default(); model.joints.len()],
            residual: Residual::default(),
            com: vec![Vector3::zeros(); n],
            all_angles: true,
            com_off: vec![Vector3::zeros(); n],
            acc_force: vec![Vector3::zeros(); n],
            acc_moment: vec![Vector3::zeros(); n],
            rest_t: model
                .joints
                .iter()
                .map(|j| j.rest.to_rotation_matrix().matrix().transpose())
                .collect(),
            path: Vec::with_capacity(n),
            on_path: vec![false; n],
        };
        frame.set_residual_segment(
            model,
            find_residual_segment(model, DEFAULT_RESIDUAL_SEGMENT)?,
        )?;
        Ok(frame)
    }

    /// Leave the residual on segment `index` of `model` (0 = the root, the paper's choice):
    /// the joints between the root and that segment are then computed top-down, from the
    /// side of the tree that does not hold it. Fails if `index` is not a segment of `model`
    /// or the workspace was built for another model.
    pub fn set_residual_segment(&mut self, model: &Model, index: usize) -> Result<()> {
        let n = model.segments.len();
        if index >= n || self.on_path.len() != n || self.joints.len() != model.joints.len() {
            return Err(Error::Dynamics(format!(
                "residual segment index {index}: model {:?} has {n} segments and this \
                 workspace was built for {} segments",
                model.variant,
                self.on_path.len()
            )));
        }
        self.path.clear();
        self.on_path.iter_mut().for_each(|b| *b = false);
        // Walk up from the segment to the root (parents have smaller indices, checked in
        // `new`), then reverse: root first.
        let mut i = index;
        loop {
            self.path.push(i);
            self.on_path[i] = true;
            match model.segments[i].parent {
                Some(p) if p < i => i = p,
                Some(_) => {
                    return Err(Error::Dynamics(format!(
                        "segment {:?} (index {i}) needs a parent listed before it",
                        model.segments[i].name
                    )))
                }
                None => break,
            }
        }
        if i != 0 {
            return Err(Error::Dynamics(format!(
                "segment {:?} does not hang from the root {:?}",
                model.segments[index].name, model.segments[0].name
            )));
        }
        self.path.reverse();
        self.residual.segment = index;
        Ok(())
    }

    /// The index of the segment that carries the residual.
    pub fn residual_segment(&self) -> usize {
        self.path.last().copied().unwrap_or(0)
    }
}

/// The default residual segment: the pelvis, where OpenSim's RRA and most gait labs leave
/// the residual forces and moments (OpenSim "residual actuators" on the pelvis; Kuo 1998, "A
/// least-squares estimation approach to improving the precision of inverse dynamics
/// computations", J Biomech Eng 120:148, and Hatze 2002, "The fundamental problem of
/// myoskeletal inverse dynamics and its implications", J Biomech 35:109, on where the
/// overdetermination shows). With it the trunk joints are computed from the trunk, head and
/// arms and do not collect the legs' differentiated pose noise.
pub const DEFAULT_RESIDUAL_SEGMENT: &str = "pelvis";

/// The segment named `name` for the residual: `root` (the paper's choice: the upper trunk,
/// `model.segments[0]`), a segment's name, or the name of a segment merged into one
/// (Eq. 7–9: in a variant without a pelvis, `pelvis` means the segment it was merged into).
/// The default name [`DEFAULT_RESIDUAL_SEGMENT`] falls back to the root when the model has
/// no such segment (a user's model without a pelvis); any other unknown name is an error.
pub fn find_residual_segment(model: &Model, name: &str) -> Result<usize> {
    let name = name.trim();
    if name == "root" {
        return Ok(0);
    }
    if let Some(i) = model.segment_index(name) {
        return Ok(i);
    }
    if let Some(i) = model
        .segments
        .iter()
        .position(|s| s.merged.iter().any(|m| m == name))
    {
        return Ok(i);
    }
    if name == DEFAULT_RESIDUAL_SEGMENT {
        return Ok(0);
    }
    let names: Vec<&str> = model.segments.iter().map(|s| s.name.as_str()).collect();
    Err(Error::BadOption(format!(
        "--residual-segment {name:?}: model {:?} has no such segment; use root or one of {}",
        model.variant,
        names.join(", ")
    )))
}

/// Recursive Newton–Euler inverse dynamics for one frame (Eq. 2–3), lab frame; fills `out`.
///
/// `motion[i]` is segment `i`'s motion; `external` the loads on the body (force plates, …).
/// The centre-of-mass acceleration of each segment follows from its motion,
/// `a_c = a_o + α×r + ω×(ω×r)`, `r = T·com`. Every joint whose child subtree does not hold
/// the residual segment ([`DynamicsFrame::set_residual_segment`]) is computed bottom-up, from
/// the terminal segments, as in the paper; the joints on the path from the root to the
/// residual segment are then computed top-down, each from the side of the tree above it, and
/// what is left unbalanced on the residual segment is the residual. With the residual at the
/// root (the paper's choice) the path is empty and the pass is the paper's. Fails (without
/// touching the outputs' meaning) if the lengths do not match the model or a wrench names a
/// segment that does not exist.
pub fn inverse_dynamics(
    model: &Model,
    motion: &[SegmentMotion],
    external: &[ExternalWrench],
    out: &mut DynamicsFrame,
) -> Result<()> {
    let n = model.segments.len();
    if motion.len() != n
        || out.com.len() != n
        || out.on_path.len() != n
        || out.joints.len() != model.joints.len()
    {
        return Err(Error::Dynamics(format!(
            "model {:?} has {n} segments and {} joints, but {} segment motions and a workspace \
             for {} segments were given",
            model.variant,
            model.joints.len(),
            motion.len(),
            out.com.len()
        )));
    }
    let g = model.gravity;

    // Centres of mass, and the whole-body centre of mass for the residual.
    let mut mass = 0.0;
    let mut mass_com = Vector3::zeros();
    for (i, seg) in model.segments.iter().enumerate() {
        let r = motion[i].rotation * seg.com;
        let c = motion[i].origin + r;
        out.com_off[i] = r;
        out.com[i] = c;
        out.acc_force[i] = Vector3::zeros();
        out.acc_moment[i] = Vector3::zeros();
        mass += seg.mass;
        mass_com += seg.mass * c;
    }

    // External loads: force through the point plus a free couple, about each segment's CoM.
    for w in external {
        if w.segment >= n {
            return Err(Error::Dynamics(format!(
                "an external wrench names segment index {}, but model {:?} has {n} segments",
                w.segment, model.variant
            )));
        }
        out.acc_force[w.segment] += w.force;
        out.acc_moment[w.segment] += (w.point - out.com[w.segment]).cross(&w.force) + w.moment;
    }

    // Bottom-up, terminal segments first (children have larger indices than their parents),
    // every segment off the path: its subtree does not hold the residual segment.
    for i in (1..n).rev() {
        if out.on_path[i] {
            continue;
        }
        let seg = &model.segments[i];
        let (Some(p), Some(j)) = (seg.parent, seg.joint) else {
            return Err(Error::Dynamics(format!(
                "segment {:?} (index {i}) has no parent; only the root may",
                seg.name
            )));
        };
        let joint = &model.joints[j];
        let centre = motion[i].point(&joint.in_child);
        let (f, tau) = segment_balance(seg, &motion[i], &out.com[i], &g, &centre, out, i);

        // Hand the joint's reaction to the parent: it acts there as −f, −τ at the centre.
        let cp = out.com[p];
        out.acc_force[p] -= f;
        out.acc_moment[p] -= tau + (centre - cp).cross(&f);
        finish_joint(model, motion, j, p, i, f, tau, centre, out);
    }

    // Top-down along the path root → residual segment: the parent's unbalanced wrench (its
    // motion less gravity, its other children's reactions and its external loads) is what
    // the path child must supply at their joint; the joint load on the child is its
    // opposite, handed on to the child. Same centre as bottom-up (the child's `in_child`),
    // so the internal wrenches cancel and the residual is the body's total imbalance.
    for step in 1..out.path.len() {
        let (p, i) = (out.path[step - 1], out.path[step]);
        let seg = &model.segments[i];
        let Some(j) = seg.joint else {
            return Err(Error::Dynamics(format!(
                "segment {:?} (index {i}) has no joint; only the root may",
                seg.name
            )));
        };
        let centre = motion[i].point(&model.joints[j].in_child);
        let (fp, taup) = segment_balance(
            &model.segments[p],
            &motion[p],
            &out.com[p],
            &g,
            &centre,
            out,
            p,
        );
        let (f, tau) = (-fp, -taup);
        let ci = out.com[i];
        out.acc_force[i] += f;
        out.acc_moment[i] += tau + (centre - ci).cross(&f);
        finish_joint(model, motion, j, p, i, f, tau, centre, out);
    }

    // The residual segment: whatever is left unbalanced is the residual, about its CoM.
    let r = out.residual_segment();
    let (f, tau_c) = segment_balance(
        &model.segments[r],
        &motion[r],
        &out.com[r],
        &g,
        &out.com[r], // the "joint" at the CoM: τ is then about the CoM
        out,
        r,
    );
    let com = if mass > 0.0 {
        mass_com / mass
    } else {
        out.com[r]
    };
    out.residual = Residual {
        segment: r,
        force: f,
        moment: tau_c + (out.com[r] - com).cross(&f),
        com,
    };
    Ok(())
}

/// Store joint `j`'s load (force `f` and couple `tau` of parent `p` on child `i` at `centre`,
/// lab): resolved on the parent's axes, with the angles, rates and the passive split (Eq. 1).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn finish_joint(
    model: &Model,
    motion: &[SegmentMotion],
    j: usize,
    p: usize,
    i: usize,
    f: Vector3<f64>,
    tau: Vector3<f64>,
    centre: Vector3<f64>,
    out: &mut DynamicsFrame,
) {
    let joint = &model.joints[j];
    let m = &motion[i];
    // Resolve on the parent's axes and split off the passive torque (Eq. 1).
    // Departure: Eq. 3 adds T_i·n^p with n^p in the child's frame; Eq. 1's n^p (its −c·φ̇
    // damps) is the torque on the child along +φ, so muscles make net − passive, and we
    // resolve on the parent's axes as the joint angles are measured there.
    let mp = &motion[p];
    let tp = &mp.rotation;
    let local = tp.tr_mul(&tau);
    let torque_axes = [local.y, local.x, local.z];
    let has_passive = joint.passive.iter().any(Option::is_some);
    let (mut angles, mut rates) = ([f64::NAN; 3], [f64::NAN; 3]);
    let mut passive = [0.0; 3];
    if has_passive || out.all_angles {
        // Rotation from rest in the parent's frame, q = Tpᵀ·Tc·restᵀ (crate::kinematics).
        let r_rel = tp.tr_mul(&m.rotation) * out.rest_t[j];
        angles = angles_from_matrix(&r_rel);
        let omega_rel = tp.tr_mul(&(m.omega - mp.omega));
        rates = cardan_rates_from_matrix(&r_rel, &angles, &omega_rel);
        for k in 0..3 {
            if let Some(el) = &joint.passive[k] {
                passive[k] = passive_torque(el, angles[k], rates[k]);
            }
        }
    }
    // Axis order [flexion=y, adduction=x, rotation=z] → parent-frame (x, y, z).
    let passive_lab = if has_passive {
        tp * Vector3::new(passive[1], passive[0], passive[2])
    } else {
        Vector3::zeros()
    };
    let muscular = [
        torque_axes[0] - passive[0],
        torque_axes[1] - passive[1],
        torque_axes[2] - passive[2],
    ];
    out.joints[j] = JointLoad {
        centre,
        force: f,
        torque: tau,
        torque_axes,
        angles,
        rates,
        passive,
        passive_lab,
        muscular,
        muscular_lab: tau - passive_lab,
    };
}

/// Eq. 2 and Eq. 3 for one segment: the force `f` and couple `τ` (about the lab point
/// `centre`) that must be applied to segment `i` there for its motion, given what its other
/// neighbours and the external loads already apply (in `out`'s accumulators).
/// Returns `(f, τ)`.
#[inline(always)]
fn segment_balance(
    seg: &Segment,
    m: &SegmentMotion,
    c: &Vector3<f64>,
    g: &Vector3<f64>,
    centre: &Vector3<f64>,
    out: &DynamicsFrame,
    i: usize,
) -> (Vector3<f64>, Vector3<f64>) {
    let (ma, dh) = momentum_rate_with(seg, m, &out.com_off[i]);
    // Eq. 2: f_i = Σ f_children + m·a_c − Σ f_E − m·g
    let f = ma - seg.mass * g - out.acc_force[i];
    // Eq. 3 (without the passive terms, which are split off afterwards):
    // τ_i = Σ children + dH − (r_j − r_c)×f − Σ_E[(r_E − r_c)×f_E + n_E]
    let tau = dh - (centre - c).cross(&f) - out.acc_moment[i];
    (f, tau)
}

/// A segment's rate of change of linear momentum `m·a_c` (N) and of angular momentum about
/// its centre of mass `T(I ω̇ + ω × I ω)` in body terms, i.e. `I_lab α + ω × I_lab ω`
/// (N·m), both lab frame.
pub fn momentum_rate(seg: &Segment, m: &SegmentMotion) -> (Vector3<f64>, Vector3<f64>) {
    momentum_rate_with(seg, m, &(m.rotation * seg.com))
}

/// [`momentum_rate`] with the CoM offset `r = T·com` (lab) already known.
#[inline(always)]
fn momentum_rate_with(
    seg: &Segment,
    m: &SegmentMotion,
    r: &Vector3<f64>,
) -> (Vector3<f64>, Vector3<f64>) {
    let a_c = m.origin_acc + m.alpha.cross(r) + m.omega.cross(&m.omega.cross(r));
    let t = &m.rotation;
    let w_b = t.tr_mul(&m.omega);
    let a_b = t.tr_mul(&m.alpha);
    let dh = t * (seg.inertia * a_b + w_b.cross(&(seg.inertia * w_b)));
    (seg.mass * a_c, dh)
}

/// The external wrench the whole body needs for its motion: the total rate of change of
/// momentum of all segments minus gravity, `F = Σ m_i (a_ci − g)` (N), and its moment about
/// `about` (lab, m), `M = Σ [Ḣ_ci + (c_i − about) × m_i (a_ci − g)]` (N·m). Applied to the
/// body (anywhere, as a force through `about` plus the couple `M`), it leaves a zero residual.
pub fn required_external_wrench(
    model: &Model,
    motion: &[SegmentMotion],
    about: &Vector3<f64>,
) -> (Vector3<f64>, Vector3<f64>) {
    let mut f = Vector3::zeros();
    let mut moment = Vector3::zeros();
    for (seg, m) in model.segments.iter().zip(motion) {
        let (ma, dh) = momentum_rate(seg, m);
        let fi = ma - seg.mass * model.gravity;
        f += fi;
        moment += dh + (m.point(&seg.com) - about).cross(&fi);
    }
    (f, moment)
}
