//! The model file format (TOML): what `data/standard-model.toml` and a user's `--model FILE`
//! hold, deserialised as written. [`parse_model`] checks every cross-reference and reports
//! problems with the file's line, column and field; [`super::build`] turns it into a
//! [`super::Model`] for one subject and variant. The format is described for editors in
//! `schemas/model.schema.json` and explained in the header of the standard model file.

use std::collections::{BTreeMap, HashMap, HashSet};

use serde::{Deserialize, Serialize};
use toml::Spanned;

use super::muscle::MuscleDef;
use crate::recording::Sex;
use crate::{Error, Result};

/// The standard model's TOML text, embedded in the binary (`bodyload model export` writes it).
///
/// It is the body model `data/standard-model.toml` followed by the generated muscle set
/// `data/muscles.toml` (written by `examples/convert_muscles.rs`; only `[[muscle]]` tables),
/// so that the export is one editable file.
pub const STANDARD_MODEL: &str = concat!(
    include_str!("../../data/standard-model.toml"),
    "\n",
    include_str!("../../data/muscles.toml")
);

/// The name [`parse_model`] callers use as `origin` for the embedded model.
pub const STANDARD_MODEL_ORIGIN: &str = "<embedded standard model>";

/// A model file, deserialised. Field names are the TOML keys.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelData {
    /// Always `"bodyload-model"`.
    pub format: String,
    /// Format version, currently 1.
    pub version: u32,
    /// The model's name.
    pub name: String,
    /// Free text.
    #[serde(default)]
    pub description: String,
    /// Source id → full citation; other entries refer to these ids.
    #[serde(default)]
    pub sources: BTreeMap<String, String>,
    /// Passive-element coefficient sets (Eq. 1, Table 1), by name.
    #[serde(default)]
    pub passive_element: BTreeMap<String, PassiveCoefficients>,
    /// de Leva (1996) Table 4 rows, one per id and sex.
    pub deleva: Vec<DeLevaRow>,
    /// Standing-posture landmarks, each defined from an earlier one.
    pub landmark: Vec<LandmarkDef>,
    /// Segments of the standard model; exactly one has no parent (the root).
    pub segment: Vec<SegmentDef>,
    /// Joints, one per non-root segment.
    pub joint: Vec<JointDef>,
    /// Named variant presets.
    #[serde(default)]
    pub variant: Vec<VariantDef>,
    /// Muscles (paper §2.2, Tables 2–3); see [`super::muscle`].
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub muscle: Vec<MuscleDef>,
    /// Reserved for the marker-based kinematics stage: kept as written.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub marker_protocol: Vec<toml::Table>,
    /// Where the text came from, for messages; not part of the data (never compared).
    #[serde(skip)]
    pub(crate) source: SourceInfo,
}

/// Origin name and line starts of the parsed text, to turn spans into line numbers.
#[derive(Debug, Clone, Default)]
pub(crate) struct SourceInfo {
    pub origin: String,
    line_starts: Vec<usize>,
}

impl PartialEq for SourceInfo {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl SourceInfo {
    fn new(origin: &str, text: &str) -> Self {
        let mut line_starts = vec![0];
        line_starts.extend(text.match_indices('\n').map(|(i, _)| i + 1));
        SourceInfo {
            origin: origin.to_string(),
            line_starts,
        }
    }

    /// 1-based (line, column) of a byte offset; (0, 0) when the text is unknown (data built
    /// in code).
    fn line_col(&self, offset: usize) -> (usize, usize) {
        if self.line_starts.is_empty() {
            return (0, 0);
        }
        let line = self.line_starts.partition_point(|&s| s <= offset);
        let start = self.line_starts[line.saturating_sub(1)];
        (line, offset - start + 1)
    }

    /// An error about a spanned value: "line L, column C, field `f`: what".
    pub(crate) fn error<T>(
        &self,
        at: &Spanned<T>,
        field: &str,
        what: impl std::fmt::Display,
    ) -> Error {
        let (l, c) = self.line_col(at.span().start);
        let where_ = if l == 0 {
            format!("field `{field}`")
        } else {
            format!("line {l}, column {c}, field `{field}`")
        };
        Error::BadModel {
            path: self.origin.clone(),
            what: format!("{where_}: {what}"),
        }
    }

    /// An error without a position.
    pub(crate) fn plain(&self, what: impl std::fmt::Display) -> Error {
        Error::BadModel {
            path: self.origin.clone(),
            what: what.to_string(),
        }
    }
}

/// Coefficients of one passive element (Eq. 1): k1, k4 in N·m; k2, k5 in 1/rad; k3, k6 in rad;
/// c in N·m·s/rad.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PassiveCoefficients {
    pub k1: f64,
    pub k2: f64,
    pub k3: f64,
    pub k4: f64,
    pub k5: f64,
    pub k6: f64,
    pub c: f64,
    /// Citation (a `sources` id and table).
    #[serde(default)]
    pub source: String,
}

/// One row of de Leva (1996) Table 4, for one sex.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DeLevaRow {
    /// Short id used by landmarks and segments (e.g. `thigh`, `shank_ajc`).
    pub id: Spanned<String>,
    pub sex: Sex,
    /// de Leva's segment name, as in the CSV.
    pub segment: String,
    /// `main` or `alternative` (upper or lower part of Table 4).
    pub table4_part: String,
    /// de Leva's origin and other landmark; the CoM is measured from the first.
    pub ends: [String; 2],
    /// Mean length at the reference stature, mm.
    pub length_mm: f64,
    /// Mass, % of body mass.
    pub mass_pct: f64,
    /// CoM, % of the length from the origin landmark.
    pub com_pct: f64,
    /// Radii of gyration [sagittal, transverse, longitudinal], % of the length.
    pub radii_pct: [f64; 3],
    /// de Leva's reference stature for this sex, mm.
    pub reference_stature_mm: f64,
    /// de Leva's reference body mass for this sex, kg.
    pub reference_mass_kg: f64,
}

/// A lab axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LabAxis {
    X,
    Y,
    Z,
}

/// A standing-posture landmark: `from` plus the sum of `offset` terms.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LandmarkDef {
    pub name: Spanned<String>,
    /// An earlier landmark, or `floor` (the lab origin on the floor).
    pub from: Spanned<String>,
    #[serde(default)]
    pub offset: Vec<OffsetTerm>,
    #[serde(default)]
    pub source: String,
}

/// `times × length` along a lab axis; `length` is `stature` or a de Leva row id (its length
/// scaled by stature / the row's reference stature).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OffsetTerm {
    pub axis: LabAxis,
    pub times: f64,
    pub length: Spanned<String>,
}

/// Body side of a segment.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Side {
    Right,
    Left,
    Centre,
}

/// A segment of the standard model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SegmentDef {
    pub name: Spanned<String>,
    /// Parent segment; absent for the root.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub parent: Option<Spanned<String>>,
    pub side: Side,
    /// Landmark at the frame origin (the distal joint or distal end).
    pub origin: Spanned<String>,
    /// Landmark the +z axis points to (the proximal joint); the segment length is the
    /// distance `origin`–`axis_to` in the standing posture.
    pub axis_to: Spanned<String>,
    /// de Leva row id the segment derives from.
    pub deleva: Spanned<String>,
    /// Posture landmarks standing for the row's two `ends`.
    pub deleva_ends: [Spanned<String>; 2],
    /// This segment's explicit share of the row; absent = the remainder of the row.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub part: Option<PartDef>,
    /// Two landmarks whose standing distance normalises this segment's muscle points
    /// (Table 2); absent = the segment length (`origin`–`axis_to`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub point_length: Option<[Spanned<String>; 2]>,
}

/// An explicit share of a de Leva row (re-division).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PartDef {
    /// Share of the row's mass, 0..1.
    pub mass_share: f64,
    /// CoM as a fraction of the way from `origin` to `axis_to`.
    pub com_from_origin: f64,
    /// Radii of gyration about own x, y, z, % of own length.
    pub radii_pct: [f64; 3],
    #[serde(default)]
    pub source: String,
}

/// A ball joint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointDef {
    pub name: Spanned<String>,
    pub parent: Spanned<String>,
    pub child: Spanned<String>,
    /// Landmark at the joint centre in the standing posture.
    pub centre: Spanned<String>,
    #[serde(default)]
    pub passive: PassiveAxes,
}

/// Passive elements per joint axis.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PassiveAxes {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub flexion: Option<PassiveRef>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub adduction: Option<PassiveRef>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rotation: Option<PassiveRef>,
}

/// A passive element on one axis: coefficient set plus the angle mapping φ = sign·θ + offset.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PassiveRef {
    pub element: Spanned<String>,
    pub sign: f64,
    pub offset: f64,
}

/// A named variant preset: the segments to keep, optional renames of kept segments.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VariantDef {
    pub name: Spanned<String>,
    #[serde(default)]
    pub description: String,
    pub keep: Vec<Spanned<String>>,
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub rename: BTreeMap<String, String>,
}

/// Parse and check a model file. `origin` names it in messages (a path, or
/// [`STANDARD_MODEL_ORIGIN`]). Syntax errors, wrong types and missing fields give the line,
/// column and field; so do references to segments, landmarks, rows or elements that do not
/// exist.
pub fn parse_model(text: &str, origin: &str) -> Result<ModelData> {
    let mut data: ModelData = toml::from_str(text).map_err(|e| toml_error(origin, text, &e))?;
    data.source = SourceInfo::new(origin, text);
    validate(&data)?;
    Ok(data)
}

/// Write model data back as TOML (without the comments of the original). Parsing the result
/// gives equal data.
pub fn to_toml(data: &ModelData) -> Result<String> {
    toml::to_string(data).map_err(|e| Error::BadModel {
        path: data.source.origin.clone(),
        what: format!("cannot write the model as TOML: {e}"),
    })
}

/// A toml error as `BadModel` with line, column and the key on that line.
fn toml_error(origin: &str, text: &str, e: &toml::de::Error) -> Error {
    let msg = e.message().trim().to_string();
    let Some(span) = e.span() else {
        return Error::BadModel {
            path: origin.to_string(),
            what: msg,
        };
    };
    let info = SourceInfo::new(origin, text);
    let (l, c) = info.line_col(span.start);
    let line = text.lines().nth(l.saturating_sub(1)).unwrap_or("");
    let before: String = line.chars().take(c.saturating_sub(1)).collect();
    let field = before.rfind('=').and_then(|eq| {
        let k = before[..eq].trim_end();
        let start = k
            .rfind(|ch: char| !(ch.is_alphanumeric() || ch == '_' || ch == '-' || ch == '.'))
            .map_or(0, |i| i + 1);
        let key = &k[start..];
        (!key.is_empty()).then(|| key.to_string())
    });
    let what = match field {
        Some(f) => format!("line {l}, column {c}, field `{f}`: {msg}"),
        None => format!("line {l}, column {c} (in `{}`): {msg}", line.trim()),
    };
    Error::BadModel {
        path: origin.to_string(),
        what,
    }
}

/// Cross-reference checks, with positions.
fn validate(d: &ModelData) -> Result<()> {
    let src = &d.source;
    if d.format != "bodyload-model" {
        return Err(src.plain(format!(
            "field `format` is {:?}; a model file has format = \"bodyload-model\"",
            d.format
        )));
    }
    if d.version != 1 {
        return Err(src.plain(format!(
            "field `version` is {}; this bodyload reads version 1",
            d.version
        )));
    }
    // de Leva rows: unique (id, sex), finite positive numbers.
    let mut rows = HashSet::new();
    for r in &d.deleva {
        if !rows.insert((r.id.get_ref().clone(), r.sex == Sex::Male)) {
            return Err(src.error(
                &r.id,
                "id",
                format!("de Leva row {:?} appears twice for one sex", r.id.get_ref()),
            ));
        }
        let nums = [
            r.length_mm,
            r.mass_pct,
            r.com_pct,
            r.reference_stature_mm,
            r.reference_mass_kg,
        ];
        if nums
            .iter()
            .chain(&r.radii_pct)
            .any(|v| !v.is_finite() || *v <= 0.0)
        {
            return Err(src.error(
                &r.id,
                "id",
                "de Leva row has a non-positive or non-finite number",
            ));
        }
    }
    let row_ids: HashSet<&str> = d.deleva.iter().map(|r| r.id.get_ref().as_str()).collect();
    // Landmarks: defined once, from an earlier one.
    let mut marks: HashSet<&str> = HashSet::new();
    for lm in &d.landmark {
        let from = lm.from.get_ref().as_str();
        if from != "floor" && !marks.contains(from) {
            return Err(src.error(&lm.from, "from", format!("landmark {from:?} is not defined above (landmarks are built in order; \"floor\" is the lab origin)")));
        }
        for t in &lm.offset {
            let len = t.length.get_ref().as_str();
            if len != "stature" && !row_ids.contains(len) {
                return Err(src.error(
                    &t.length,
                    "length",
                    format!("{len:?} is neither \"stature\" nor a de Leva row id"),
                ));
            }
            if !t.times.is_finite() {
                return Err(src.error(&t.length, "times", "not a finite number"));
            }
        }
        if !marks.insert(lm.name.get_ref().as_str()) {
            return Err(src.error(&lm.name, "name", "landmark defined twice"));
        }
    }
    let mark = |s: &Spanned<String>, field: &str| -> Result<()> {
        if marks.contains(s.get_ref().as_str()) {
            Ok(())
        } else {
            Err(src.error(s, field, format!("no landmark named {:?}", s.get_ref())))
        }
    };
    // Segments.
    let mut seg_names: HashMap<&str, &SegmentDef> = HashMap::new();
    for s in &d.segment {
        if seg_names.insert(s.name.get_ref().as_str(), s).is_some() {
            return Err(src.error(&s.name, "name", "segment defined twice"));
        }
    }
    let roots: Vec<&SegmentDef> = d.segment.iter().filter(|s| s.parent.is_none()).collect();
    if roots.len() != 1 {
        let names: Vec<&str> = roots.iter().map(|s| s.name.get_ref().as_str()).collect();
        return Err(src.plain(format!(
            "the model needs exactly one segment without a parent (the root); found {}: {names:?}",
            roots.len()
        )));
    }
    for s in &d.segment {
        if let Some(p) = &s.parent {
            if !seg_names.contains_key(p.get_ref().as_str()) {
                return Err(src.error(
                    p,
                    "parent",
                    format!(
                        "segment {:?} has parent {:?}, which is not a segment of this model",
                        s.name.get_ref(),
                        p.get_ref()
                    ),
                ));
            }
        }
        mark(&s.origin, "origin")?;
        mark(&s.axis_to, "axis_to")?;
        mark(&s.deleva_ends[0], "deleva_ends")?;
        mark(&s.deleva_ends[1], "deleva_ends")?;
        if let Some([a, b]) = &s.point_length {
            mark(a, "point_length")?;
            mark(b, "point_length")?;
            if a.get_ref() == b.get_ref() {
                return Err(src.error(a, "point_length", "the two landmarks must differ"));
            }
        }
        if !row_ids.contains(s.deleva.get_ref().as_str()) {
            return Err(src.error(
                &s.deleva,
                "deleva",
                format!("no de Leva row with id {:?}", s.deleva.get_ref()),
            ));
        }
        if let Some(p) = &s.part {
            let ok = (0.0..1.0).contains(&p.mass_share)
                && p.mass_share > 0.0
                && p.com_from_origin.is_finite()
                && p.radii_pct.iter().all(|r| r.is_finite() && *r > 0.0);
            if !ok {
                return Err(src.error(
                    &s.name,
                    "part",
                    "mass_share must be in (0, 1), com_from_origin finite, radii_pct positive",
                ));
            }
        }
    }
    // Parent chains end at the root (no cycles).
    for s in &d.segment {
        let mut seen = HashSet::new();
        let mut cur = s;
        while let Some(p) = &cur.parent {
            if !seen.insert(cur.name.get_ref().as_str()) {
                return Err(src.error(
                    &s.name,
                    "parent",
                    "the parent chain of this segment is a cycle",
                ));
            }
            cur = seg_names[p.get_ref().as_str()];
        }
    }
    // Re-division groups: one remainder each.
    let mut groups: BTreeMap<(String, String, String), (usize, f64)> = BTreeMap::new();
    for s in &d.segment {
        let key = (
            s.deleva.get_ref().clone(),
            s.deleva_ends[0].get_ref().clone(),
            s.deleva_ends[1].get_ref().clone(),
        );
        let g = groups.entry(key).or_insert((0, 0.0));
        match &s.part {
            None => g.0 += 1,
            Some(p) => g.1 += p.mass_share,
        }
    }
    for ((row, a, b), (rem, share)) in &groups {
        if *rem != 1 || *share >= 1.0 {
            return Err(src.plain(format!("de Leva row {row:?} on {a}–{b}: exactly one of its segments must have no `part` (it takes the remainder) and the parts' mass shares must sum below 1; found {rem} without `part`, shares summing to {share}")));
        }
    }
    // Joints: one per non-root segment, parent matching.
    let mut joint_of: HashMap<&str, &JointDef> = HashMap::new();
    let mut joint_names = HashSet::new();
    for j in &d.joint {
        if !joint_names.insert(j.name.get_ref().as_str()) {
            return Err(src.error(&j.name, "name", "joint defined twice"));
        }
        let child = seg_names.get(j.child.get_ref().as_str()).ok_or_else(|| {
            src.error(
                &j.child,
                "child",
                format!("no segment named {:?}", j.child.get_ref()),
            )
        })?;
        if !seg_names.contains_key(j.parent.get_ref().as_str()) {
            return Err(src.error(
                &j.parent,
                "parent",
                format!("no segment named {:?}", j.parent.get_ref()),
            ));
        }
        match &child.parent {
            Some(p) if p.get_ref() == j.parent.get_ref() => {}
            _ => {
                return Err(src.error(
                    &j.parent,
                    "parent",
                    format!(
                        "segment {:?} does not have {:?} as its parent",
                        j.child.get_ref(),
                        j.parent.get_ref()
                    ),
                ));
            }
        }
        if joint_of.insert(j.child.get_ref().as_str(), j).is_some() {
            return Err(src.error(
                &j.child,
                "child",
                "a second joint to the same child segment",
            ));
        }
        mark(&j.centre, "centre")?;
        for p in [
            &j.passive.flexion,
            &j.passive.adduction,
            &j.passive.rotation,
        ]
        .into_iter()
        .flatten()
        {
            if !d.passive_element.contains_key(p.element.get_ref()) {
                return Err(src.error(
                    &p.element,
                    "element",
                    format!("no [passive_element.{}] table", p.element.get_ref()),
                ));
            }
            if !(p.sign.is_finite() && p.offset.is_finite() && p.sign != 0.0) {
                return Err(src.error(
                    &p.element,
                    "sign",
                    "sign must be non-zero and sign, offset finite",
                ));
            }
        }
    }
    for s in &d.segment {
        if s.parent.is_some() && !joint_of.contains_key(s.name.get_ref().as_str()) {
            return Err(src.error(
                &s.name,
                "name",
                "this segment has a parent but no [[joint]] joins them",
            ));
        }
    }
    for (name, pe) in &d.passive_element {
        if [pe.k1, pe.k2, pe.k3, pe.k4, pe.k5, pe.k6, pe.c]
            .iter()
            .any(|v| !v.is_finite())
        {
            return Err(src.plain(format!(
                "[passive_element.{name}] has a non-finite coefficient"
            )));
        }
    }
    validate_muscles(d, &seg_names)?;
    // Variants name existing segments.
    for v in &d.variant {
        for k in &v.keep {
            if !seg_names.contains_key(k.get_ref().as_str()) {
                return Err(src.error(
                    k,
                    "keep",
                    format!(
                        "variant {:?} keeps {:?}, which is not a segment",
                        v.name.get_ref(),
                        k.get_ref()
                    ),
                ));
            }
        }
        for old in v.rename.keys() {
            if !v.keep.iter().any(|k| k.get_ref() == old) {
                return Err(src.error(
                    &v.name,
                    "rename",
                    format!("renames {old:?}, which the variant does not keep"),
                ));
            }
        }
    }
    Ok(())
}

/// Muscle entries: unique names, known segments, at least two points, finite numbers in
/// their physical ranges.
fn validate_muscles(d: &ModelData, seg_names: &HashMap<&str, &SegmentDef>) -> Result<()> {
    let src = &d.source;
    let mut names = HashSet::new();
    for m in &d.muscle {
        let name = m.name.get_ref();
        if !names.insert(name.as_str()) {
            return Err(src.error(&m.name, "name", "muscle defined twice"));
        }
        if m.path.len() < 2 {
            return Err(src.error(
                &m.name,
                "path",
                format!("muscle {name:?} needs at least an origin and an insertion"),
            ));
        }
        for p in &m.path {
            if !seg_names.contains_key(p.segment.get_ref().as_str()) {
                return Err(src.error(
                    &p.segment,
                    "segment",
                    format!(
                        "muscle {name:?}: no segment named {:?}",
                        p.segment.get_ref()
                    ),
                ));
            }
            if p.at.iter().any(|v| !v.is_finite() || v.abs() > 10.0) {
                return Err(src.error(&p.segment, "at", format!("muscle {name:?}: a point coordinate is not finite or beyond 10 segment lengths")));
            }
        }
        let bad = |what: &str| src.error(&m.name, "name", format!("muscle {name:?}: {what}"));
        if !(m.pcsa_mm2.is_finite() && m.pcsa_mm2 > 0.0) {
            return Err(bad("pcsa_mm2 must be positive"));
        }
        let sum: f64 = m.fibre_pct.iter().sum();
        if m.fibre_pct.iter().any(|v| !v.is_finite() || *v < 0.0) || (sum - 100.0).abs() > 0.5 {
            return Err(bad(
                "fibre_pct [SO, FO, FG] must be non-negative and sum to 100",
            ));
        }
        let ratio = |v: f64| v.is_finite() && (0.0..=1.0).contains(&v);
        if !(ratio(m.fibre_length_ratio)
            && m.fibre_length_ratio > 0.0
            && ratio(m.tendon_length_ratio))
        {
            return Err(bad(
                "fibre_length_ratio must be in (0, 1], tendon_length_ratio in [0, 1]",
            ));
        }
        if !(m.pennation_deg.is_finite() && (0.0..60.0).contains(&m.pennation_deg)) {
            return Err(bad("pennation_deg must be in [0, 60)"));
        }
        if !(m.tendon_csa_mm2.is_finite() && m.tendon_csa_mm2 >= 0.0) {
            return Err(bad("tendon_csa_mm2 must be non-negative"));
        }
    }
    Ok(())
}
