//! Muscles of the musculoskeletal model (paper §2.2, Tables 2–3): the file format of a
//! `[[muscle]]` entry ([`MuscleDef`]), the built [`Muscle`] of one variant, and building the
//! muscles of a variant (§2.3) from the standing posture of the standard model.
//!
//! ## Data
//! A muscle's path is an ordered list of points (origin, via points, insertion), each fixed in
//! one standard segment's frame and normalised by that segment's *point length*: the segment
//! length (distal to proximal joint, Table 2), except where a segment names another landmark
//! pair in `point_length` (the pelvis: MIDH–HJC, see `data/standard-model.toml`).
//! Parameters are Table 3's: PCSA (mm²), SO/FO/FG fibre composition (%), fibre length and
//! tendon length over the natural musculotendon length, pennation angle (deg), tendon
//! cross-sectional area (mm²).
//!
//! ## Natural length
//! The natural musculotendon length L̄^MT is the path length (Eq. 6) at the standing posture,
//! the posture in which the paper determines the standard model's values (§2.3); the natural
//! fibre and tendon lengths are the two ratios times it, kept constant across variants.
//!
//! ## Variants (§2.3)
//! A muscle whose origin or insertion lies on a removed (merged) segment is removed ("the
//! muscles connected to the segment are also eliminated"); a via point on a removed segment is
//! re-expressed in the frame of the kept segment it merges into, at the standing posture; a
//! muscle left with all points on one segment crosses no joint and is removed too. In the
//! sagittal (2-D) variant every point is projected, at the standing posture, onto the sagittal
//! plane through the joint centres the muscle crosses (lab y = their mean), then re-expressed
//! in its segment's frame.

use std::collections::HashMap;

use nalgebra::{Isometry3, Vector3};
use serde::{Deserialize, Serialize};
use toml::Spanned;

use super::data::Side;

/// The body chain group a muscle belongs to: the recruitment (§2.5) is solved independently
/// per group ("4 limbs and the trunk"). Neck muscles belong to the trunk group, because the
/// neck and head hang from the upper trunk like the trunk's own segments and the paper names
/// no sixth group.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ChainGroup {
    RightLeg,
    LeftLeg,
    RightArm,
    LeftArm,
    Trunk,
}

impl ChainGroup {
    /// All groups, in index order.
    pub const ALL: [ChainGroup; 5] = [
        ChainGroup::RightLeg,
        ChainGroup::LeftLeg,
        ChainGroup::RightArm,
        ChainGroup::LeftArm,
        ChainGroup::Trunk,
    ];
    /// Name as written in the model file.
    pub fn name(self) -> &'static str {
        match self {
            ChainGroup::RightLeg => "right_leg",
            ChainGroup::LeftLeg => "left_leg",
            ChainGroup::RightArm => "right_arm",
            ChainGroup::LeftArm => "left_arm",
            ChainGroup::Trunk => "trunk",
        }
    }
}

/// One path point in the file: a standard segment and the point in its frame, normalised by
/// the segment's point length (dimensionless, Table 2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PathPointDef {
    pub segment: Spanned<String>,
    pub at: [f64; 3],
}

/// A `[[muscle]]` entry of the model file (Tables 2 and 3).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MuscleDef {
    /// Unique name, e.g. `soleus_r`.
    pub name: Spanned<String>,
    pub side: Side,
    pub group: ChainGroup,
    /// Origin, via points, insertion, in path order (at least two).
    pub path: Vec<PathPointDef>,
    /// Physiological cross-sectional area Ā^M, mm².
    pub pcsa_mm2: f64,
    /// Fibre composition R_n [SO, FO, FG], % (sums to 100).
    pub fibre_pct: [f64; 3],
    /// L̄^M / L̄^MT: natural fibre length over natural musculotendon length.
    pub fibre_length_ratio: f64,
    /// Pennation angle ᾱ, degrees.
    pub pennation_deg: f64,
    /// Tendon cross-sectional area Ā^T, mm².
    pub tendon_csa_mm2: f64,
    /// L̄^T / L̄^MT: tendon length over natural musculotendon length.
    pub tendon_length_ratio: f64,
    /// Where the data come from (a `sources` id and details).
    pub source: String,
    /// Which fields are estimates rather than source values (e.g. `tendon_csa_mm2`,
    /// `fibre_pct`, `path`), each with a short reason.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub estimated: Vec<String>,
}

/// A path point of a built muscle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MusclePoint {
    /// Index into [`super::Model::segments`].
    pub segment: usize,
    /// Position in that segment's frame, m.
    pub local: Vector3<f64>,
}

/// Where a muscle's path crosses a joint: path segment `span` (between points `span` and
/// `span + 1`) joins a point distal to `joint` (in its child's subtree) and a proximal one.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Crossing {
    pub span: usize,
    /// Index into [`super::Model::joints`].
    pub joint: usize,
    /// Which end of the span is distal: 0 = point `span`, 1 = point `span + 1`.
    pub distal_end: u8,
}

/// A muscle of a built model (SI units).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Muscle {
    pub name: String,
    pub side: Side,
    pub group: ChainGroup,
    /// Path points in path order, in their segments' frames.
    pub points: Vec<MusclePoint>,
    /// Ā^M, m².
    pub pcsa: f64,
    /// R_n [SO, FO, FG] as fractions (sum 1).
    pub fibre_fraction: [f64; 3],
    /// L̄^M / L̄^MT.
    pub fibre_length_ratio: f64,
    /// ᾱ, rad.
    pub pennation: f64,
    /// Ā^T, m².
    pub tendon_csa: f64,
    /// L̄^T / L̄^MT.
    pub tendon_length_ratio: f64,
    /// L̄^MT: path length (Eq. 6) at the standing posture, m.
    pub natural_length: f64,
    /// The joints the path crosses, each once, in path order.
    pub joints: Vec<usize>,
    /// Every span–joint crossing (a path may cross a joint more than once).
    pub crossings: Vec<Crossing>,
    pub source: String,
    pub estimated: Vec<String>,
    /// The standard segments its points were defined on (before merging).
    pub standard_segments: Vec<String>,
}

impl Muscle {
    /// Natural fibre length L̄^M = ratio × L̄^MT, m.
    pub fn natural_fibre_length(&self) -> f64 {
        self.fibre_length_ratio * self.natural_length
    }
    /// Natural tendon length L̄^T = ratio × L̄^MT, m.
    pub fn natural_tendon_length(&self) -> f64 {
        self.tendon_length_ratio * self.natural_length
    }
    /// Fibre length at musculotendon length `l_mt` with the tendon at its natural length
    /// (no tension, ΔL^T = 0 in Eq. 17): L^M = L̄^M + (L^MT − L̄^MT)/cos ᾱ, m. // Eq. 17
    pub fn unloaded_fibre_length(&self, l_mt: f64) -> f64 {
        self.natural_fibre_length() + (l_mt - self.natural_length) / self.pennation.cos()
        // Eq. 17
    }
}

/// What the builder needs of the standard model at the standing posture.
pub(crate) struct StandingFrames<'a> {
    /// Standard segment names, in file order.
    pub names: &'a [String],
    /// Frame poses in the lab at standing.
    pub poses: &'a [Isometry3<f64>],
    /// Point length of each standard segment, m.
    pub point_length: &'a [f64],
    /// Kept segment each standard segment merges into (itself when kept).
    pub target: &'a [usize],
    /// Standard index → model segment index, for kept segments.
    pub model_index: &'a HashMap<usize, usize>,
}

/// Tree helpers on a built model's segments.
fn ancestors(parents: &[Option<usize>], mut s: usize) -> Vec<usize> {
    let mut out = vec![s];
    while let Some(p) = parents[s] {
        out.push(p);
        s = p;
    }
    out
}

/// The joints on the tree path between model segments `a` and `b`, each with whether `a`
/// is on the distal (child) side of it.
pub(crate) fn joints_between(
    parents: &[Option<usize>],
    joint_of: &[Option<usize>],
    a: usize,
    b: usize,
) -> Vec<(usize, bool)> {
    let (aa, bb) = (ancestors(parents, a), ancestors(parents, b));
    let common = aa.iter().find(|s| bb.contains(s)).copied();
    let mut out = Vec::new();
    let Some(c) = common else { return out };
    for &s in aa.iter().take_while(|&&s| s != c) {
        if let Some(j) = joint_of[s] {
            out.push((j, true));
        }
    }
    let mut from_b: Vec<(usize, bool)> = bb
        .iter()
        .take_while(|&&s| s != c)
        .filter_map(|&s| joint_of[s].map(|j| (j, false)))
        .collect();
    from_b.reverse();
    out.extend(from_b);
    out
}

/// Build the muscles of a variant. `joints` gives each model joint's centre in the lab at
/// standing; `parents`/`joint_of` describe the model tree.
pub(crate) fn build_muscles(
    defs: &[MuscleDef],
    frames: &StandingFrames<'_>,
    model_poses: &[Isometry3<f64>],
    parents: &[Option<usize>],
    joint_of: &[Option<usize>],
    joint_centres: &[Vector3<f64>],
    sagittal: bool,
) -> Vec<Muscle> {
    let index: HashMap<&str, usize> = frames
        .names
        .iter()
        .enumerate()
        .map(|(i, n)| (n.as_str(), i))
        .collect();
    let mut out = Vec::new();
    'muscles: for d in defs {
        // Standing lab positions and the kept segment of every point.
        let mut lab = Vec::with_capacity(d.path.len());
        let mut segs = Vec::with_capacity(d.path.len());
        for (p, pt) in d.path.iter().enumerate() {
            // Names were checked by the parser.
            let Some(&s) = index.get(pt.segment.get_ref().as_str()) else {
                continue 'muscles;
            };
            let t = frames.target[s];
            let endpoint = p == 0 || p + 1 == d.path.len();
            if endpoint && t != s {
                continue 'muscles; // attached to a removed segment (§2.3)
            }
            let local = Vector3::from(pt.at) * frames.point_length[s];
            lab.push(frames.poses[s].transform_point(&local.into()).coords);
            segs.push(frames.model_index[&t]);
        }
        if segs.iter().all(|&s| s == segs[0]) {
            continue; // crosses no joint of this variant
        }
        let mut crossings = Vec::new();
        let mut joints: Vec<usize> = Vec::new();
        for k in 0..segs.len() - 1 {
            for (j, a_distal) in joints_between(parents, joint_of, segs[k], segs[k + 1]) {
                crossings.push(Crossing {
                    span: k,
                    joint: j,
                    distal_end: if a_distal { 0 } else { 1 },
                });
                if !joints.contains(&j) {
                    joints.push(j);
                }
            }
        }
        if sagittal {
            // Project onto the sagittal plane through the crossed joint centres.
            let y = joints.iter().map(|&j| joint_centres[j].y).sum::<f64>() / joints.len() as f64;
            for p in &mut lab {
                p.y = y;
            }
        }
        let points: Vec<MusclePoint> = lab
            .iter()
            .zip(&segs)
            .map(|(p, &s)| MusclePoint {
                segment: s,
                local: model_poses[s].inverse_transform_point(&(*p).into()).coords,
            })
            .collect();
        let natural_length = lab.windows(2).map(|w| (w[1] - w[0]).norm()).sum(); // Eq. 6
        let total: f64 = d.fibre_pct.iter().sum();
        out.push(Muscle {
            name: d.name.get_ref().clone(),
            side: d.side,
            group: d.group,
            points,
            pcsa: d.pcsa_mm2 * 1e-6,
            fibre_fraction: d.fibre_pct.map(|v| v / total),
            fibre_length_ratio: d.fibre_length_ratio,
            pennation: d.pennation_deg.to_radians(),
            tendon_csa: d.tendon_csa_mm2 * 1e-6,
            tendon_length_ratio: d.tendon_length_ratio,
            natural_length,
            joints,
            crossings,
            source: d.source.clone(),
            estimated: d.estimated.clone(),
            standard_segments: d.path.iter().map(|p| p.segment.get_ref().clone()).collect(),
        });
    }
    out
}
