//! `bodyload diff A.mcap B.mcap`: compare the derived channels of two outputs (e.g. two model
//! variants, two option sets) field by field.
//!
//! Every JSON message is flattened to its leaf paths (`/joint/torque.knee_r.flexion`). Channels
//! are aligned on log time: where B's instants are A's, values are compared as they are;
//! where the clocks differ (rate or offset), B is linearly interpolated onto A's instants
//! inside the overlap of the two clocks (A's instants outside it are left out and counted),
//! and the report says so per channel. Differences are b − a. `null` is a missing value:
//! skipped and counted. Bool and string leaves compare by equality (on a resampled channel,
//! against B's latest sample at or before A's instant).

mod series;
mod write;

use std::collections::BTreeMap;
use std::fmt;
use std::path::Path;

use serde::Serialize;

use crate::{Error, Result};
use series::{Field, FileData, Leaf, Series};

pub use write::write_difference;

/// Options of a comparison.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DiffOptions {
    /// Largest absolute difference per value that still counts as the same, in the field's
    /// own unit (N·m, N, rad, m…). Default 1e-9.
    pub tolerance: f64,
    /// Topics to compare; empty = every derived channel (those not in bodyload's input
    /// schemas). A listed topic is compared even if it is an input channel.
    pub topics: Vec<String>,
    /// With `topics` empty, also compare the input channels (markers, plates, poses).
    pub include_inputs: bool,
}

impl Default for DiffOptions {
    fn default() -> Self {
        DiffOptions {
            tolerance: 1e-9,
            topics: Vec::new(),
            include_inputs: false,
        }
    }
}

/// One side of a comparison: the file and what made it (from its `bodyload.provenance`).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct SideInfo {
    pub file: String,
    pub bodyload_version: Option<String>,
    pub model_variant: Option<String>,
    /// SHA-256 of the model data, hex.
    pub model_hash: Option<String>,
    /// Every option's effective value, name → value as text.
    pub options: BTreeMap<String, String>,
    /// Whether the file carries a provenance record at all.
    pub has_provenance: bool,
}

impl SideInfo {
    fn from_file(d: &FileData) -> Self {
        let mut s = SideInfo {
            file: d.path.display().to_string(),
            ..SideInfo::default()
        };
        if let Some(p) = &d.provenance {
            s.has_provenance = true;
            s.bodyload_version = p.get("bodyload_version").cloned();
            s.model_variant = p.get("model_variant").cloned();
            s.model_hash = p.get("model_hash").cloned();
            s.options = p
                .get("options")
                .and_then(|o| serde_json::from_str(o).ok())
                .unwrap_or_default();
        }
        s
    }
}

/// Whether a field holds numbers or text (bools, strings).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum FieldKind {
    Number,
    Text,
}

/// The difference of one field (b − a) over the compared instants.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FieldDiff {
    /// Plot path, e.g. `/joint/torque.knee_r.flexion`.
    pub path: String,
    pub kind: FieldKind,
    /// Root mean square of b − a, in the field's unit (NaN for text).
    pub rms: f64,
    /// Largest |b − a| (NaN for text).
    pub max_abs: f64,
    /// When the largest difference (text: the first unequal value) happens, s since A's first
    /// message (NaN if none).
    pub at_s: f64,
    /// Pearson correlation of a and b over the compared instants. NaN when undefined (fewer
    /// than two samples, or a constant side), except that identical series count as 1.
    pub correlation: f64,
    /// Instants compared (both values present).
    pub samples: usize,
    /// Instants skipped because a value was missing (null) on either side.
    pub missing: usize,
    /// Of those, instants where only one side was missing (a difference in itself).
    pub missing_one_side: usize,
    /// Text fields: instants whose values differ.
    pub unequal: usize,
    /// max_abs ≤ tolerance (text: no unequal value) and no one-sided missing value.
    pub within_tolerance: bool,
}

/// How one channel's clocks were aligned.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ChannelAlignment {
    pub topic: String,
    pub samples_a: usize,
    pub samples_b: usize,
    /// True when some of A's instants are not B's, so B was linearly interpolated.
    pub resampled: bool,
    /// A's instants outside B's time span (not compared).
    pub outside_overlap: usize,
}

/// The result of [`diff_files`] (Display: the table `bodyload diff` prints; Serialize: its
/// `--json` form).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DiffReport {
    pub a: SideInfo,
    pub b: SideInfo,
    pub tolerance: f64,
    /// Fields both sides have: numbers sorted by RMS difference then largest difference,
    /// largest first; then text fields by unequal count.
    pub fields: Vec<FieldDiff>,
    /// Field paths only A has (e.g. a joint or muscle a variant removed).
    pub only_in_a: Vec<String>,
    /// Field paths only B has.
    pub only_in_b: Vec<String>,
    /// Per compared channel, how its clocks were aligned.
    pub channels: Vec<ChannelAlignment>,
    /// Channels not compared (not JSON), per side.
    pub skipped: Vec<String>,
    /// Every field within tolerance, nothing on one side only, and every channel overlapping.
    pub same: bool,
}

/// The aligned difference series of one channel, for [`write_difference`].
pub(crate) struct ChannelDelta {
    pub topic: String,
    /// A's instants inside the overlap, ns.
    pub times: Vec<u64>,
    /// Per numeric field: its position in the message and b − a per instant (None: missing).
    pub fields: Vec<(Vec<series::Seg>, Vec<Option<f64>>)>,
}

/// Where B's value for one of A's instants comes from.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Loc {
    /// B has a sample at the same instant.
    Exact(usize),
    /// Between B's samples j and j+1, at fraction w of the interval.
    Between(usize, f64),
    /// Outside B's span.
    Outside,
}

fn locate(ta: &[u64], tb: &[u64]) -> Vec<Loc> {
    ta.iter()
        .map(|&t| match tb.binary_search(&t) {
            Ok(j) => Loc::Exact(j),
            Err(j) if j == 0 || j >= tb.len() => Loc::Outside,
            Err(j) => {
                let (t0, t1) = (tb[j - 1], tb[j]);
                Loc::Between(j - 1, (t - t0) as f64 / (t1 - t0) as f64)
            }
        })
        .collect()
}

fn num(l: &Leaf) -> Option<f64> {
    match l {
        Leaf::Num(x) => Some(*x),
        _ => None,
    }
}

fn text(l: &Leaf) -> Option<String> {
    match l {
        Leaf::Num(x) => Some(x.to_string()),
        Leaf::Text(s) => Some(s.clone()),
        Leaf::Missing => None,
    }
}

/// Pearson correlation of paired samples; identical series → 1, undefined → NaN.
fn pearson(pairs: &[(f64, f64)]) -> f64 {
    let n = pairs.len();
    if n == 0 {
        return f64::NAN;
    }
    if pairs.iter().all(|(a, b)| a == b) {
        return 1.0;
    }
    if n < 2 {
        return f64::NAN;
    }
    let (ma, mb) = pairs
        .iter()
        .fold((0.0, 0.0), |(x, y), (a, b)| (x + a, y + b));
    let (ma, mb) = (ma / n as f64, mb / n as f64);
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (a, b) in pairs {
        sab += (a - ma) * (b - mb);
        saa += (a - ma) * (a - ma);
        sbb += (b - mb) * (b - mb);
    }
    if saa <= 0.0 || sbb <= 0.0 {
        return f64::NAN;
    }
    (sab / (saa * sbb).sqrt()).clamp(-1.0, 1.0)
}

/// Compare field `fa` of A with `fb` of B at A's instants (`locs` from [`locate`]).
fn compare_field(
    fa: &Field,
    fb: &Field,
    locs: &[Loc],
    ta_s: &[f64],
    tol: f64,
    delta: Option<&mut Vec<Option<f64>>>,
) -> FieldDiff {
    let mut d = FieldDiff {
        path: fa.path.clone(),
        kind: FieldKind::Number,
        rms: f64::NAN,
        max_abs: f64::NAN,
        at_s: f64::NAN,
        correlation: f64::NAN,
        samples: 0,
        missing: 0,
        missing_one_side: 0,
        unequal: 0,
        within_tolerance: true,
    };
    let missing = |a_has: bool, b_has: bool, d: &mut FieldDiff| {
        d.missing += 1;
        if a_has != b_has {
            d.missing_one_side += 1;
        }
    };
    if fa.numeric() && fb.numeric() {
        let mut pairs = Vec::with_capacity(locs.len());
        let (mut ss, mut max, mut at) = (0.0, 0.0_f64, f64::NAN);
        let mut out = Vec::new();
        for (i, loc) in locs.iter().enumerate() {
            let a = fa.values.get(i).and_then(num);
            let b = match *loc {
                Loc::Outside => continue,
                Loc::Exact(j) => fb.values.get(j).and_then(num),
                // Linear interpolation between B's neighbours; missing if either is.
                Loc::Between(j, w) => match (
                    fb.values.get(j).and_then(num),
                    fb.values.get(j + 1).and_then(num),
                ) {
                    (Some(b0), Some(b1)) => Some(b0 + w * (b1 - b0)),
                    _ => None,
                },
            };
            let (Some(a), Some(b)) = (a, b) else {
                missing(a.is_some(), b.is_some(), &mut d);
                out.push(None);
                continue;
            };
            let e = b - a;
            out.push(Some(e));
            ss += e * e;
            if e.abs() > max || at.is_nan() {
                max = max.max(e.abs());
                at = ta_s.get(i).copied().unwrap_or(f64::NAN);
            }
            pairs.push((a, b));
        }
        d.samples = pairs.len();
        if d.samples > 0 {
            d.rms = (ss / d.samples as f64).sqrt();
            d.max_abs = max;
            d.at_s = at;
        }
        d.correlation = pearson(&pairs);
        d.within_tolerance = d.missing_one_side == 0 && (d.max_abs.is_nan() || d.max_abs <= tol);
        if let Some(delta) = delta {
            *delta = out;
        }
    } else {
        d.kind = FieldKind::Text;
        for (i, loc) in locs.iter().enumerate() {
            let a = fa.values.get(i).and_then(text);
            let b = match *loc {
                Loc::Outside => continue,
                Loc::Exact(j) => fb.values.get(j).and_then(text),
                // No interpolating text: B's latest value at or before A's instant.
                Loc::Between(j, _) => fb.values.get(j).and_then(text),
            };
            let (Some(a), Some(b)) = (&a, &b) else {
                missing(a.is_some(), b.is_some(), &mut d);
                continue;
            };
            d.samples += 1;
            if a != b {
                if d.unequal == 0 {
                    d.at_s = ta_s.get(i).copied().unwrap_or(f64::NAN);
                }
                d.unequal += 1;
            }
        }
        d.within_tolerance = d.missing_one_side == 0 && d.unequal == 0;
    }
    d
}

/// The channels to compare on one side.
fn selected<'a>(d: &'a FileData, opts: &DiffOptions) -> Result<BTreeMap<&'a str, &'a Series>> {
    if opts.topics.is_empty() {
        return Ok(d
            .channels
            .iter()
            .filter(|(_, s)| opts.include_inputs || !FileData::is_input(s))
            .map(|(t, s)| (t.as_str(), s))
            .collect());
    }
    let mut out = BTreeMap::new();
    for t in &opts.topics {
        let Some((k, s)) = d.channels.get_key_value(t) else {
            return Err(Error::MissingChannel {
                path: d.path.clone(),
                role: format!("topic {t:?} (asked for with --topics)"),
                available: d.channels.keys().cloned().collect::<Vec<_>>().join(", "),
                hint: "diff compares JSON channels; check the topic's spelling".into(),
            });
        };
        out.insert(k.as_str(), s);
    }
    Ok(out)
}

/// Compare two read files; with `keep`, also return the difference series.
pub(crate) fn compare(
    a: &FileData,
    b: &FileData,
    opts: &DiffOptions,
    keep: bool,
) -> Result<(DiffReport, Vec<ChannelDelta>)> {
    if opts.tolerance.is_nan() || opts.tolerance < 0.0 {
        return Err(Error::BadOption(format!(
            "--tolerance {}: must be a non-negative number",
            opts.tolerance
        )));
    }
    let (sa, sb) = (selected(a, opts)?, selected(b, opts)?);
    let t0 = a.first_ns.unwrap_or(0);
    let mut fields = Vec::new();
    let (mut only_a, mut only_b) = (Vec::new(), Vec::new());
    let mut channels = Vec::new();
    let mut deltas = Vec::new();
    let mut all_overlap = true;
    for (topic, ca) in &sa {
        let Some(cb) = sb.get(topic) else {
            only_a.extend(ca.fields.iter().map(|f| f.path.clone()));
            continue;
        };
        let locs = locate(&ca.times, &cb.times);
        let ta_s: Vec<f64> = ca
            .times
            .iter()
            .map(|t| t.saturating_sub(t0) as f64 * 1e-9)
            .collect();
        let outside = locs.iter().filter(|l| **l == Loc::Outside).count();
        if outside == locs.len() && !(ca.times.is_empty() && cb.times.is_empty()) {
            all_overlap = false;
        }
        channels.push(ChannelAlignment {
            topic: topic.to_string(),
            samples_a: ca.times.len(),
            samples_b: cb.times.len(),
            resampled: locs.iter().any(|l| matches!(l, Loc::Between(..))),
            outside_overlap: outside,
        });
        let by_path: BTreeMap<&str, &Field> =
            cb.fields.iter().map(|f| (f.path.as_str(), f)).collect();
        let mut delta = ChannelDelta {
            topic: topic.to_string(),
            times: locs
                .iter()
                .zip(&ca.times)
                .filter(|(l, _)| **l != Loc::Outside)
                .map(|(_, t)| *t)
                .collect(),
            fields: Vec::new(),
        };
        for fa in &ca.fields {
            let Some(fb) = by_path.get(fa.path.as_str()) else {
                only_a.push(fa.path.clone());
                continue;
            };
            let mut out = Vec::new();
            let d = compare_field(
                fa,
                fb,
                &locs,
                &ta_s,
                opts.tolerance,
                keep.then_some(&mut out),
            );
            if keep && d.kind == FieldKind::Number {
                // Keep only the instants inside the overlap, as `delta.times`.
                delta.fields.push((fa.segs.clone(), out));
            }
            fields.push(d);
        }
        let in_a: std::collections::BTreeSet<&str> =
            ca.fields.iter().map(|f| f.path.as_str()).collect();
        only_b.extend(
            cb.fields
                .iter()
                .filter(|f| !in_a.contains(f.path.as_str()))
                .map(|f| f.path.clone()),
        );
        if keep {
            deltas.push(delta);
        }
    }
    for (topic, cb) in &sb {
        if !sa.contains_key(topic) {
            only_b.extend(cb.fields.iter().map(|f| f.path.clone()));
        }
    }
    fields.sort_by(|x, y| {
        let rank = |f: &FieldDiff| (f.kind == FieldKind::Text) as u8;
        let z = |v: f64| if v.is_nan() { -1.0 } else { v };
        rank(x)
            .cmp(&rank(y))
            .then(z(y.rms).total_cmp(&z(x.rms)))
            .then(z(y.max_abs).total_cmp(&z(x.max_abs)))
            .then(y.unequal.cmp(&x.unequal))
            .then(y.missing_one_side.cmp(&x.missing_one_side))
            .then(x.path.cmp(&y.path))
    });
    let mut skipped: Vec<String> = a.not_json.iter().map(|s| format!("A: {s}")).collect();
    skipped.extend(b.not_json.iter().map(|s| format!("B: {s}")));
    let same = all_overlap
        && only_a.is_empty()
        && only_b.is_empty()
        && fields.iter().all(|f| f.within_tolerance);
    let report = DiffReport {
        a: SideInfo::from_file(a),
        b: SideInfo::from_file(b),
        tolerance: opts.tolerance,
        fields,
        only_in_a: only_a,
        only_in_b: only_b,
        channels,
        skipped,
        same,
    };
    Ok((report, deltas))
}

/// Compare the derived channels of two bodyload outputs (see the module documentation).
/// Errors name the file (and topic, time) that cannot be read.
pub fn diff_files(a: &Path, b: &Path, opts: &DiffOptions) -> Result<DiffReport> {
    let (da, db) = (series::read_file(a)?, series::read_file(b)?);
    Ok(compare(&da, &db, opts, false)?.0)
}

fn g(x: f64) -> String {
    if x.is_nan() {
        "-".into()
    } else {
        format!("{x:.3e}")
    }
}

impl fmt::Display for DiffReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (name, s) in [("A", &self.a), ("B", &self.b)] {
            let o = |v: &Option<String>| v.clone().unwrap_or_else(|| "?".into());
            writeln!(
                f,
                "{name}: {}  variant {}  model {}  bodyload {}{}",
                s.file,
                o(&s.model_variant),
                o(&s.model_hash),
                o(&s.bodyload_version),
                if s.has_provenance {
                    ""
                } else {
                    "  (no bodyload.provenance record)"
                }
            )?;
        }
        let keys: std::collections::BTreeSet<&String> =
            self.a.options.keys().chain(self.b.options.keys()).collect();
        let differ: Vec<&&String> = keys
            .iter()
            .filter(|k| self.a.options.get(**k) != self.b.options.get(**k))
            .collect();
        if differ.is_empty() {
            writeln!(
                f,
                "options: the same on both sides ({} options)",
                keys.len()
            )?;
        } else {
            writeln!(f, "options that differ (others are the same):")?;
            for k in differ {
                let v = |s: &SideInfo| s.options.get(*k).cloned().unwrap_or_else(|| "-".into());
                writeln!(f, "  {k}: A {}  B {}", v(&self.a), v(&self.b))?;
            }
        }
        for c in &self.channels {
            if c.resampled || c.outside_overlap > 0 {
                writeln!(
                    f,
                    "clock: {}: B's {} samples {}onto A's {} instants; {} of A's instants outside B's span not compared",
                    c.topic,
                    c.samples_b,
                    if c.resampled { "linearly interpolated " } else { "matched " },
                    c.samples_a,
                    c.outside_overlap
                )?;
            }
        }
        for s in &self.skipped {
            writeln!(f, "skipped (not JSON): {s}")?;
        }
        let beyond: Vec<&FieldDiff> = self.fields.iter().filter(|d| !d.within_tolerance).collect();
        writeln!(
            f,
            "{}: {} of {} shared fields beyond tolerance {:e}; {} only in A, {} only in B",
            if self.same { "SAME" } else { "DIFFERENT" },
            beyond.len(),
            self.fields.len(),
            self.tolerance,
            self.only_in_a.len(),
            self.only_in_b.len()
        )?;
        if !beyond.is_empty() {
            let w = beyond
                .iter()
                .map(|d| d.path.len())
                .max()
                .unwrap_or(5)
                .max(5);
            writeln!(
                f,
                "{:<w$}  {:>10}  {:>10}  {:>8}  {:>7}  {:>7}  {:>7}",
                "field", "rms", "max |b-a|", "at s", "corr", "samples", "missing"
            )?;
            for d in beyond {
                let (rms, max) = match d.kind {
                    FieldKind::Number => (g(d.rms), g(d.max_abs)),
                    FieldKind::Text => ("-".into(), format!("{} ≠", d.unequal)),
                };
                writeln!(
                    f,
                    "{:<w$}  {:>10}  {:>10}  {:>8}  {:>7}  {:>7}  {:>7}",
                    d.path,
                    rms,
                    max,
                    if d.at_s.is_nan() {
                        "-".into()
                    } else {
                        format!("{:.3}", d.at_s)
                    },
                    if d.correlation.is_nan() {
                        "-".into()
                    } else {
                        format!("{:.4}", d.correlation)
                    },
                    d.samples,
                    d.missing
                )?;
            }
        }
        for (name, list) in [("A", &self.only_in_a), ("B", &self.only_in_b)] {
            if !list.is_empty() {
                // Grouped as topic: entities (a removed joint is one name, not six paths).
                writeln!(f, "only in {name} ({} fields):", list.len())?;
                let mut groups: Vec<(&str, Vec<&str>)> = Vec::new();
                for p in list {
                    let (topic, rest) = p.split_once('.').unwrap_or((p.as_str(), ""));
                    let entity = rest.split(['.', '[']).next().unwrap_or("");
                    match groups.iter_mut().find(|(t, _)| *t == topic) {
                        Some((_, es)) if es.contains(&entity) => {}
                        Some((_, es)) => es.push(entity),
                        None => groups.push((topic, vec![entity])),
                    }
                }
                for (topic, es) in groups {
                    writeln!(f, "  {topic}: {}", es.join(", "))?;
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Locating A's instants on B's clock: exact hits, interior fractions (t − t0)/(t1 − t0),
    /// and instants outside B's span.
    #[test]
    fn locate_instants() {
        let locs = locate(&[0, 5, 10, 25, 40], &[5, 15, 25, 35]);
        assert_eq!(
            locs,
            vec![
                Loc::Outside,
                Loc::Exact(0),
                Loc::Between(0, 0.5),
                Loc::Exact(2),
                Loc::Outside
            ]
        );
    }

    /// Pearson: b = 2a + 1 gives 1, b = −a gives −1, identical constants 1, a constant
    /// against a varying series NaN (undefined), no samples NaN.
    #[test]
    fn pearson_cases() {
        let a = [1.0, 2.0, 4.0, 7.0];
        let lin: Vec<(f64, f64)> = a.iter().map(|&x| (x, 2.0 * x + 1.0)).collect();
        assert!((pearson(&lin) - 1.0).abs() < 1e-15);
        let neg: Vec<(f64, f64)> = a.iter().map(|&x| (x, -x)).collect();
        assert!((pearson(&neg) + 1.0).abs() < 1e-15);
        assert_eq!(pearson(&[(3.0, 3.0), (3.0, 3.0)]), 1.0);
        assert!(pearson(&[(3.0, 1.0), (3.0, 2.0)]).is_nan());
        assert!(pearson(&[]).is_nan());
    }
}
