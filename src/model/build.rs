//! Building a [`Model`] from [`ModelData`] for one subject and variant: segment parameters
//! (de Leva 1996, re-divided), the standing posture, joints, and the merging of removed
//! segments (paper §2.3, Eq. 7–9).

use std::collections::{BTreeMap, HashMap};
use std::str::FromStr;

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use sha2::{Digest, Sha256};

use super::data::{LabAxis, ModelData, SegmentDef};
use super::{Joint, Model, PassiveElement, Segment, STANDARD_GRAVITY};
use crate::recording::Subject;
use crate::{Error, Result};

/// Which segments a model keeps, and whether it is the 2-D sagittal reduction.
///
/// Parsed from `--variant`: a preset name from the model file (`whole-body`, `gait`,
/// `rowing`), or a comma-separated list of segment names to keep; a `-2d` (or `-sagittal`)
/// suffix, or a `2d`/`sagittal` element in a list, selects the sagittal reduction, in which
/// only the flexion axis (about y) of every joint is free.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Variant {
    /// A `[[variant]]` preset of the model file, by name.
    Preset { name: String, sagittal: bool },
    /// The segments to keep (the root must be among them).
    Keep {
        segments: Vec<String>,
        sagittal: bool,
    },
}

impl Default for Variant {
    fn default() -> Self {
        Variant::Preset {
            name: "whole-body".into(),
            sagittal: false,
        }
    }
}

impl Variant {
    /// True for the 2-D sagittal reduction.
    pub fn sagittal(&self) -> bool {
        match self {
            Variant::Preset { sagittal, .. } | Variant::Keep { sagittal, .. } => *sagittal,
        }
    }
}

impl std::fmt::Display for Variant {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let suffix = if self.sagittal() { "-2d" } else { "" };
        match self {
            Variant::Preset { name, .. } => write!(f, "{name}{suffix}"),
            Variant::Keep { segments, sagittal } => {
                write!(f, "{}", segments.join(","))?;
                if *sagittal {
                    write!(f, ",2d")?;
                }
                Ok(())
            }
        }
    }
}

impl FromStr for Variant {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        let s = s.trim();
        if s.is_empty() {
            return Err(Error::BadOption(
                "empty --variant; use whole-body, gait, rowing or a comma list of segments".into(),
            ));
        }
        if s.contains(',') {
            let mut sagittal = false;
            let mut segments = Vec::new();
            for part in s.split(',').map(str::trim).filter(|p| !p.is_empty()) {
                match part {
                    "2d" | "sagittal" => sagittal = true,
                    _ => segments.push(part.to_string()),
                }
            }
            return Ok(Variant::Keep { segments, sagittal });
        }
        for suffix in ["-2d", "-sagittal"] {
            if let Some(name) = s.strip_suffix(suffix) {
                return Ok(Variant::Preset {
                    name: name.to_string(),
                    sagittal: true,
                });
            }
        }
        Ok(Variant::Preset {
            name: s.to_string(),
            sagittal: false,
        })
    }
}

/// Landmark name → lab position in the standing posture, m.
type Landmarks = HashMap<String, Vector3<f64>>;

/// One segment of the standard (unmerged) model at the standing posture, in the lab frame.
#[derive(Debug, Clone)]
struct StdSegment {
    name: String,
    parent: Option<usize>,
    /// Frame pose in the lab in standing.
    pose: Isometry3<f64>,
    length: f64,
    mass: f64,
    /// CoM in the lab, m.
    com: Vector3<f64>,
    /// Inertia about the CoM, lab axes, kg·m².
    inertia: Matrix3<f64>,
}

/// `|p|²E − p pᵀ`: the parallel-axis tensor of a unit mass at offset p.
fn parallel_axis(p: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::identity() * p.norm_squared() - p * p.transpose()
}

fn axis_vec(a: LabAxis) -> Vector3<f64> {
    match a {
        LabAxis::X => Vector3::x(),
        LabAxis::Y => Vector3::y(),
        LabAxis::Z => Vector3::z(),
    }
}

/// An orthonormal frame with z along `z_dir` and y as close as possible to lab +y (left):
/// the paper's §2.2 frame (y = flexion axis, x = y × z).
fn frame_from_z(z_dir: &Vector3<f64>) -> Option<Rotation3<f64>> {
    let z = z_dir.try_normalize(1e-12)?;
    let y = (Vector3::y() - z * z.dot(&Vector3::y())).try_normalize(1e-9)?;
    let x = y.cross(&z);
    Some(Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[
        x, y, z,
    ])))
}

fn check_subject(subject: &Subject) -> Result<()> {
    if !(subject.stature.is_finite() && (0.5..=2.6).contains(&subject.stature)) {
        return Err(Error::BadOption(format!(
            "subject stature {} m is outside 0.5–2.6 m; give it in metres",
            subject.stature
        )));
    }
    if !(subject.mass.is_finite() && (5.0..=400.0).contains(&subject.mass)) {
        return Err(Error::BadOption(format!(
            "subject body mass {} kg is outside 5–400 kg; give it in kilograms",
            subject.mass
        )));
    }
    Ok(())
}

/// The standard model's segments at the standing posture (before any merging), in file
/// order, with the landmarks' lab positions.
fn standard_segments(data: &ModelData, subject: &Subject) -> Result<(Vec<StdSegment>, Landmarks)> {
    let src = &data.source;
    let h = subject.stature;
    // de Leva rows of the subject's sex; their length scaled by stature / reference stature.
    let rows: HashMap<&str, &super::data::DeLevaRow> = data
        .deleva
        .iter()
        .filter(|r| r.sex == subject.sex)
        .map(|r| (r.id.get_ref().as_str(), r))
        .collect();
    let row = |id: &toml::Spanned<String>, field: &str| {
        rows.get(id.get_ref().as_str()).copied().ok_or_else(|| {
            src.error(
                id,
                field,
                format!(
                    "no de Leva row {:?} for sex {:?}",
                    id.get_ref(),
                    subject.sex
                ),
            )
        })
    };
    let row_length = |r: &super::data::DeLevaRow| r.length_mm * h / r.reference_stature_mm;

    // Standing posture.
    let mut lm: HashMap<String, Vector3<f64>> = HashMap::new();
    lm.insert("floor".into(), Vector3::zeros());
    for l in &data.landmark {
        let mut p = lm[l.from.get_ref().as_str()];
        for t in &l.offset {
            let len = if t.length.get_ref() == "stature" {
                h
            } else {
                row_length(row(&t.length, "length")?)
            };
            p += axis_vec(t.axis) * (t.times * len);
        }
        lm.insert(l.name.get_ref().clone(), p);
    }
    let at = |s: &toml::Spanned<String>| lm[s.get_ref().as_str()];

    // Frames and lengths.
    let index: HashMap<&str, usize> = data
        .segment
        .iter()
        .enumerate()
        .map(|(i, s)| (s.name.get_ref().as_str(), i))
        .collect();
    let mut segs = Vec::with_capacity(data.segment.len());
    for s in &data.segment {
        let (o, a) = (at(&s.origin), at(&s.axis_to));
        let rot = frame_from_z(&(a - o)).ok_or_else(|| {
            src.error(&s.axis_to, "axis_to", format!("segment {:?}: origin and axis_to coincide or its axis is lateral; no frame can be built", s.name.get_ref()))
        })?;
        segs.push(StdSegment {
            name: s.name.get_ref().clone(),
            parent: s.parent.as_ref().map(|p| index[p.get_ref().as_str()]),
            pose: Isometry3::from_parts(
                Translation3::from(o),
                UnitQuaternion::from_rotation_matrix(&rot),
            ),
            length: (a - o).norm(),
            mass: 0.0,
            com: Vector3::zeros(),
            inertia: Matrix3::zeros(),
        });
    }

    // Mass percentages: each de Leva row once per re-division group; normalised to sum 100 %.
    let mut groups: BTreeMap<(String, String, String), Vec<usize>> = BTreeMap::new();
    for (i, s) in data.segment.iter().enumerate() {
        groups
            .entry((
                s.deleva.get_ref().clone(),
                s.deleva_ends[0].get_ref().clone(),
                s.deleva_ends[1].get_ref().clone(),
            ))
            .or_default()
            .push(i);
    }
    let mut pct_sum = 0.0;
    for members in groups.values() {
        pct_sum += row(&data.segment[members[0]].deleva, "deleva")?.mass_pct;
    }
    let kg_per_pct = subject.mass / pct_sum;

    for members in groups.values() {
        let first: &SegmentDef = &data.segment[members[0]];
        let r = row(&first.deleva, "deleva")?;
        let (e0, e1) = (at(&first.deleva_ends[0]), at(&first.deleva_ends[1]));
        let len = row_length(r);
        let m_tot = r.mass_pct * kg_per_pct;
        let c_tot = e0 + (e1 - e0) * (r.com_pct / 100.0);
        // de Leva's axes: longitudinal along the row's ends, transverse = medio-lateral (y),
        // sagittal = antero-posterior, perpendicular to both.
        let rot = frame_from_z(&(e1 - e0)).ok_or_else(|| {
            src.error(
                &first.deleva_ends[1],
                "deleva_ends",
                "the two ends coincide",
            )
        })?;
        let radii = Vector3::new(r.radii_pct[0], r.radii_pct[1], r.radii_pct[2]) * (len / 100.0);
        let i_tot = rot.matrix()
            * Matrix3::from_diagonal(&radii.component_mul(&radii).scale(m_tot))
            * rot.matrix().transpose();
        // Explicit parts first, then the remainder gets what is left of mass, first and
        // second moments, so the group equals de Leva's row exactly.
        let mut rest_m = m_tot;
        let mut rest_mc = c_tot * m_tot;
        let mut rest_i = i_tot;
        let mut parts: Vec<(usize, f64, Vector3<f64>, Matrix3<f64>)> = Vec::new();
        let mut remainder = None;
        for &i in members {
            let s = &data.segment[i];
            match &s.part {
                None => remainder = Some(i),
                Some(p) => {
                    let m = r.mass_pct * p.mass_share * kg_per_pct;
                    let seg = &segs[i];
                    let o = seg.pose.translation.vector;
                    let a = at(&s.axis_to);
                    let c = o + (a - o) * p.com_from_origin;
                    let rr = Vector3::new(p.radii_pct[0], p.radii_pct[1], p.radii_pct[2])
                        * (seg.length / 100.0);
                    let rm = seg.pose.rotation.to_rotation_matrix();
                    let inertia = rm.matrix()
                        * Matrix3::from_diagonal(&rr.component_mul(&rr).scale(m))
                        * rm.matrix().transpose();
                    rest_m -= m;
                    rest_mc -= c * m;
                    rest_i -= inertia + parallel_axis(&(c - c_tot)) * m;
                    parts.push((i, m, c, inertia));
                }
            }
        }
        let ri = remainder.ok_or_else(|| {
            src.plain(format!(
                "de Leva row {:?}: no remainder segment",
                r.id.get_ref()
            ))
        })?;
        if rest_m <= 0.0 {
            return Err(src.error(
                &data.segment[ri].name,
                "part",
                "the explicit parts take all of the row's mass",
            ));
        }
        let c_rest = rest_mc / rest_m;
        rest_i -= parallel_axis(&(c_rest - c_tot)) * rest_m;
        rest_i = (rest_i + rest_i.transpose()) * 0.5;
        let eig = rest_i.symmetric_eigenvalues();
        let (lo, hi) = (eig.min(), eig.max());
        // A rigid body's principal moments are positive and obey the triangle inequality.
        if !(lo > 0.0 && 2.0 * hi <= eig.sum() * (1.0 + 1e-9)) {
            return Err(src.error(&data.segment[ri].name, "name", format!(
                "segment {:?}: the remainder of de Leva row {:?} after its parts has no physical inertia (principal moments {:.3e}, {:.3e}, {:.3e} kg·m²); reduce the parts' radii or shares",
                data.segment[ri].name.get_ref(), r.id.get_ref(), eig[0], eig[1], eig[2])));
        }
        parts.push((ri, rest_m, c_rest, rest_i));
        for (i, m, c, inertia) in parts {
            segs[i].mass = m;
            segs[i].com = c;
            segs[i].inertia = inertia;
        }
    }
    Ok((segs, lm))
}

/// Build the model of `subject` in `variant` from model data.
///
/// Segment masses are de Leva's percentages (normalised to sum 100 %) × body mass; CoM and
/// inertia from de Leva's CoM positions and radii of gyration at the standing posture, then
/// expressed in each segment's frame. Removed segments merge into their nearest kept ancestor
/// (Eq. 7–9) at the standing posture.
pub fn build(data: &ModelData, subject: &Subject, variant: &Variant) -> Result<Model> {
    check_subject(subject)?;
    let src = &data.source;
    let (std, landmarks) = standard_segments(data, subject)?;
    let index: HashMap<&str, usize> = std
        .iter()
        .enumerate()
        .map(|(i, s)| (s.name.as_str(), i))
        .collect();

    // Resolve the variant.
    let (keep_names, rename, name): (Vec<String>, BTreeMap<String, String>, String) = match variant
    {
        Variant::Preset { name, .. } => {
            let v = data.variant.iter().find(|v| v.name.get_ref() == name).ok_or_else(|| {
                let names: Vec<&str> = data.variant.iter().map(|v| v.name.get_ref().as_str()).collect();
                Error::BadOption(format!("no variant {name:?} in {}; presets: {}; or give a comma list of segments to keep", src.origin, names.join(", ")))
            })?;
            (
                v.keep.iter().map(|k| k.get_ref().clone()).collect(),
                v.rename.clone(),
                variant.to_string(),
            )
        }
        Variant::Keep { segments, .. } => (segments.clone(), BTreeMap::new(), variant.to_string()),
    };
    let mut kept = vec![false; std.len()];
    for k in &keep_names {
        let i = *index.get(k.as_str()).ok_or_else(|| {
            let all: Vec<&str> = std.iter().map(|s| s.name.as_str()).collect();
            Error::BadOption(format!(
                "variant {name:?}: {k:?} is not a segment of the model; segments: {}",
                all.join(", ")
            ))
        })?;
        kept[i] = true;
    }
    let root = std
        .iter()
        .position(|s| s.parent.is_none())
        .ok_or_else(|| src.plain("no root segment"))?;
    if !kept[root] {
        return Err(Error::BadOption(format!("variant {name:?} removes the root segment {:?}; every variant keeps it (removed segments merge towards it)", std[root].name)));
    }
    // Nearest kept ancestor (itself when kept): where each standard segment's mass goes.
    let target = |mut i: usize| {
        while !kept[i] {
            i = std[i].parent.unwrap_or(root);
        }
        i
    };
    // Model order: kept segments, parents before children (stable w.r.t. file order).
    let mut order: Vec<usize> = vec![root];
    let mut placed = vec![false; std.len()];
    placed[root] = true;
    loop {
        let before = order.len();
        for i in 0..std.len() {
            if kept[i] && !placed[i] {
                if let Some(p) = std[i].parent {
                    if placed[target(p)] {
                        placed[i] = true;
                        order.push(i);
                    }
                }
            }
        }
        if order.len() == before {
            break;
        }
    }
    let model_index: HashMap<usize, usize> =
        order.iter().enumerate().map(|(m, &s)| (s, m)).collect();

    // Merge (Eq. 7–9) in the lab at standing, then express in the kept segment's frame.
    let mut segments = Vec::with_capacity(order.len());
    for (mi, &k) in order.iter().enumerate() {
        let members: Vec<usize> = std::iter::once(k)
            .chain((0..std.len()).filter(|&i| i != k && target(i) == k))
            .collect();
        let mass: f64 = members.iter().map(|&i| std[i].mass).sum(); // Eq. 7
        let com_lab = members
            .iter()
            .map(|&i| std[i].com * std[i].mass)
            .sum::<Vector3<f64>>()
            / mass; // Eq. 8
                    // Eq. 9 with the full tensor: each inertia is already in lab axes (the rotation iTi of
                    // Eq. 8–9), plus m(|p|²E − ppᵀ) about the merged CoM. With aligned principal axes this
                    // is Eq. 9's I_d + m(p_d'² + p_d''²), d', d'' the two coordinates other than d.
        let inertia_lab = members
            .iter()
            .map(|&i| std[i].inertia + parallel_axis(&(std[i].com - com_lab)) * std[i].mass)
            .sum::<Matrix3<f64>>();
        let pose = std[k].pose;
        let rt = pose.rotation.to_rotation_matrix().transpose();
        let com = rt * (com_lab - pose.translation.vector);
        let inertia = rt.matrix() * inertia_lab * rt.matrix().transpose();
        let name = rename
            .get(&std[k].name)
            .cloned()
            .unwrap_or_else(|| std[k].name.clone());
        segments.push(Segment {
            name,
            parent: std[k].parent.map(|p| model_index[&target(p)]),
            joint: (mi > 0).then(|| mi - 1),
            mass,
            com,
            inertia: (inertia + inertia.transpose()) * 0.5,
            length: std[k].length,
            merged: members.iter().map(|&i| std[i].name.clone()).collect(),
        });
    }

    // Joints of kept children; the parent is the child's nearest kept ancestor.
    let mut joints = Vec::with_capacity(order.len().saturating_sub(1));
    for &k in order.iter().skip(1) {
        let jd = data
            .joint
            .iter()
            .find(|j| j.child.get_ref() == &std[k].name)
            .ok_or_else(|| src.plain(format!("no joint to segment {:?}", std[k].name)))?;
        let p = target(std[k].parent.unwrap_or(root));
        let centre = landmarks[jd.centre.get_ref().as_str()];
        let (pp, pc) = (std[p].pose, std[k].pose);
        let passive_of = |r: &Option<super::data::PassiveRef>| {
            r.as_ref().map(|r| {
                let c = &data.passive_element[r.element.get_ref()];
                PassiveElement {
                    k1: c.k1,
                    k2: c.k2,
                    k3: c.k3,
                    k4: c.k4,
                    k5: c.k5,
                    k6: c.k6,
                    c: c.c,
                    sign: r.sign,
                    offset: r.offset,
                }
            })
        };
        joints.push(Joint {
            name: jd.name.get_ref().clone(),
            parent: model_index[&p],
            child: model_index[&k],
            in_parent: pp.inverse_transform_point(&centre.into()).coords,
            in_child: pc.inverse_transform_point(&centre.into()).coords,
            rest: pp.rotation.inverse() * pc.rotation,
            free: if variant.sagittal() {
                [true, false, false]
            } else {
                [true; 3]
            },
            passive: [
                passive_of(&jd.passive.flexion),
                passive_of(&jd.passive.adduction),
                passive_of(&jd.passive.rotation),
            ],
        });
    }

    // Hash of the data (canonical TOML), the variant and the subject.
    let canonical = super::data::to_toml(data)?;
    let mut hasher = Sha256::new();
    hasher.update(canonical.as_bytes());
    hasher.update(
        format!(
            "\nvariant={name}\nstature={:?}\nmass={:?}\nsex={:?}\n",
            subject.stature, subject.mass, subject.sex
        )
        .as_bytes(),
    );
    let data_hash = hasher
        .finalize()
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();

    let mut model = Model {
        variant: name,
        segments,
        joints,
        gravity: Vector3::new(0.0, 0.0, -STANDARD_GRAVITY),
        data_hash,
        standing_root: std[root].pose,
        muscles: Vec::new(),
    };

    // Muscles (§2.2–2.3): points normalised by each standard segment's point length.
    let mut point_length = Vec::with_capacity(std.len());
    for (s, def) in std.iter().zip(&data.segment) {
        point_length.push(match &def.point_length {
            Some([a, b]) => {
                let (a, b) = (
                    landmarks[a.get_ref().as_str()],
                    landmarks[b.get_ref().as_str()],
                );
                (a - b).norm()
            }
            None => s.length,
        });
    }
    let names: Vec<String> = std.iter().map(|s| s.name.clone()).collect();
    let poses: Vec<Isometry3<f64>> = std.iter().map(|s| s.pose).collect();
    let targets: Vec<usize> = (0..std.len()).map(target).collect();
    let model_poses = standing_pose(&model);
    let parents: Vec<Option<usize>> = model.segments.iter().map(|s| s.parent).collect();
    let joint_of: Vec<Option<usize>> = model.segments.iter().map(|s| s.joint).collect();
    let centres: Vec<Vector3<f64>> = model
        .joints
        .iter()
        .map(|j| {
            model_poses[j.parent]
                .transform_point(&j.in_parent.into())
                .coords
        })
        .collect();
    model.muscles = super::muscle::build_muscles(
        &data.muscle,
        &super::muscle::StandingFrames {
            names: &names,
            poses: &poses,
            point_length: &point_length,
            target: &targets,
            model_index: &model_index,
        },
        &model_poses,
        &parents,
        &joint_of,
        &centres,
        variant.sagittal(),
    );
    Ok(model)
}

/// Each segment frame's pose in the lab in the standing posture (feet on the floor z = 0,
/// facing +x, left = +y): forward kinematics with every joint at rest.
pub fn standing_pose(model: &Model) -> Vec<Isometry3<f64>> {
    let rest = vec![UnitQuaternion::identity(); model.joints.len()];
    crate::kinematics::forward_kinematics(model, &model.standing_root, &rest)
}
