//! The kinematics stage of `process` (design brief, pipeline step 3): a recording's markers →
//! a marker protocol → a calibrated subject model → global inverse kinematics per frame →
//! segment poses, which then go through the same pose conditioning (filter, ω, α, CoM
//! acceleration) and inverse dynamics as recorded poses.
//!
//! Each step is one function so that the pipeline reads as the list above:
//! [`resolve_protocol`] (by name, file, or auto-detected from the marker names),
//! [`calibrate_subject`] (a saved [`CalibratedSubject`], a static trial, or the first frames of
//! the trial itself), [`solve_track`] (warm-started IK), and [`fitted_markers`] (the model's
//! markers at the conditioned poses, for display and for checking the fit).

use std::collections::BTreeMap;
use std::ops::Range;
use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Vector3};
use serde::{Deserialize, Serialize};

use super::calibrate::{calibrate, scale_model};
use super::ik::{ik_pose_track_with_set, IkOptions, IkQuality};
use super::protocol::{parse_protocol, MarkerSet, Protocol};
use crate::model::Model;
use crate::recording::{MarkerTrack, PoseTrack, Subject};
use crate::{Error, Result, Warning};

/// The embedded protocols: (name, text, origin for messages).
pub const EMBEDDED_PROTOCOLS: &[(&str, &str, &str)] = &[
    (
        "synth",
        super::protocol::SYNTH_PROTOCOL,
        super::protocol::SYNTH_PROTOCOL_ORIGIN,
    ),
    (
        "opensim-walk",
        include_str!("../../data/protocols/opensim-walk.toml"),
        "<embedded protocol opensim-walk>",
    ),
    (
        "plug-in-gait",
        include_str!("../../data/protocols/plug-in-gait.toml"),
        "<embedded protocol plug-in-gait>",
    ),
];

/// Options of the kinematics stage (recorded in the output's provenance).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct KinematicsOptions {
    /// Where segment motion comes from: `auto` (recorded poses if present, else markers),
    /// `markers` (inverse kinematics even when poses are recorded), `poses`.
    pub source: String,
    /// Protocol: an embedded name (`synth`, `opensim-walk`, `plug-in-gait`) or a file;
    /// `None` = the embedded protocol that shares most marker names with the recording.
    pub protocol: Option<String>,
    /// A static standing trial (MCAP) to calibrate on.
    pub static_trial: Option<PathBuf>,
    /// Static frames used, s (end included): `None` = the whole static trial, or the first
    /// [`KinematicsOptions::first_frames`] seconds of the trial itself when no static trial.
    pub static_time: Option<(f64, f64)>,
    /// Seconds at the start of the trial used for calibration when there is no static trial.
    pub first_frames: f64,
    /// Calibrate (default); `false` uses the protocol's nominal marker positions on the model
    /// built from stature and mass.
    pub calibrate: bool,
    /// A calibrated subject saved earlier (`--save-subject`, `bodyload calibrate`).
    pub subject_file: Option<PathBuf>,
    /// Save the calibrated subject here.
    pub save_subject: Option<PathBuf>,
    /// Inverse-kinematics options.
    pub ik: IkOptions,
}

impl Default for KinematicsOptions {
    fn default() -> Self {
        KinematicsOptions {
            source: "auto".into(),
            protocol: None,
            static_trial: None,
            static_time: None,
            first_frames: 0.5,
            calibrate: true,
            subject_file: None,
            save_subject: None,
            ik: IkOptions::default(),
        }
    }
}

/// Pick the protocol: `spec` is an embedded name or a protocol file; `None` picks the
/// embedded protocol with the largest share of its marker names in `names` (at least 30 %:
/// a lower-body Plug-in Gait session has 13 of the full-body set's 40; else an error lists
/// the candidates' matches and says to give `--protocol`).
pub fn resolve_protocol(spec: Option<&str>, names: &[String]) -> Result<Protocol> {
    if let Some(s) = spec {
        if let Some((_, text, origin)) = EMBEDDED_PROTOCOLS.iter().find(|p| p.0 == s) {
            return parse_protocol(text, origin);
        }
        let path = Path::new(s);
        if !path.is_file() {
            let known: Vec<&str> = EMBEDDED_PROTOCOLS.iter().map(|p| p.0).collect();
            return Err(Error::BadOption(format!(
                "--protocol {s:?}: neither an embedded protocol ({}) nor a readable file",
                known.join(", ")
            )));
        }
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        return parse_protocol(&text, &path.display().to_string());
    }
    let mut scores = Vec::new();
    for (name, text, origin) in EMBEDDED_PROTOCOLS {
        let p = parse_protocol(text, origin)?;
        let hits = p
            .markers
            .iter()
            .filter(|m| names.iter().any(|n| n == &m.name))
            .count();
        scores.push((hits as f64 / p.markers.len() as f64, hits, *name, p));
    }
    scores.sort_by(|a, b| b.0.total_cmp(&a.0));
    let report: Vec<String> = scores
        .iter()
        .map(|s| format!("{} {}/{}", s.2, s.1, s.3.markers.len()))
        .collect();
    match scores.into_iter().next() {
        Some((ratio, _, _, p)) if ratio >= 0.3 => Ok(p),
        _ => Err(Error::BadOption(format!(
            "no embedded marker protocol fits this recording's markers (matched: {}); give \
             --protocol FILE (format: data/protocols/synth.toml)",
            report.join(", ")
        ))),
    }
}

/// A calibrated subject as saved (`--save-subject FILE`, `bodyload calibrate`): the subject,
/// the model variant, per-segment scale factors relative to the model built for that subject,
/// and every marker's placement on its segment. Loading it rebuilds the same model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CalibratedSubject {
    /// `"bodyload-subject"`.
    pub format: String,
    /// 1.
    pub version: u32,
    /// Stature, mass, sex the base model was built for.
    pub subject: Subject,
    /// The model variant the calibration was made with.
    pub variant: String,
    /// The protocol the markers came from.
    pub protocol: String,
    /// SHA-256 of the base model's data (the embedded standard model or `--model`).
    pub model_data_hash: String,
    /// Scale factor per segment name (new length / nominal length).
    pub scale: BTreeMap<String, f64>,
    /// Marker placements.
    pub marker: Vec<SavedMarker>,
}

/// One marker of a [`CalibratedSubject`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SavedMarker {
    /// Label.
    pub name: String,
    /// Segment (of the calibrated variant).
    pub segment: String,
    /// Position in the segment frame, m.
    pub offset: [f64; 3],
    /// Weight in the fit.
    pub weight: f64,
    /// RMS residual over the static frames, m (absent if the marker was never seen).
    #[serde(default)]
    pub residual: Option<f64>,
}

impl CalibratedSubject {
    /// Parse a saved subject; errors name the file and, for TOML errors, the line.
    pub fn parse(text: &str, origin: &str) -> Result<Self> {
        let s: CalibratedSubject = toml::from_str(text).map_err(|e| Error::BadModel {
            path: origin.into(),
            what: format!("calibrated subject: {}", e.message().trim()),
        })?;
        if s.format != "bodyload-subject" || s.version != 1 {
            return Err(Error::BadModel {
                path: origin.into(),
                what: format!(
                    "not a bodyload calibrated subject (format {:?} version {}; expected \"bodyload-subject\" 1)",
                    s.format, s.version
                ),
            });
        }
        Ok(s)
    }

    /// As TOML text.
    pub fn to_toml(&self) -> Result<String> {
        toml::to_string(self).map_err(|e| Error::BadOption(format!("calibrated subject: {e}")))
    }

    /// The calibrated model and marker set from the `base` model (built for
    /// [`CalibratedSubject::subject`] and [`CalibratedSubject::variant`]).
    pub fn apply(&self, base: &Model, origin: &str) -> Result<(Model, MarkerSet)> {
        let bad = |what: String| Error::BadModel {
            path: origin.into(),
            what,
        };
        if base.variant != self.variant {
            return Err(bad(format!(
                "calibrated for model variant {:?}, but this run uses {:?}; give --variant {}",
                self.variant, base.variant, self.variant
            )));
        }
        let mut scale = vec![1.0; base.segments.len()];
        for (name, &k) in &self.scale {
            let s = base
                .segment_index(name)
                .ok_or_else(|| bad(format!("scale of unknown segment {name:?}")))?;
            if !(k.is_finite() && k > 0.0) {
                return Err(bad(format!("scale of {name:?} must be > 0, not {k}")));
            }
            scale[s] = k;
        }
        let model = scale_model(base, &scale);
        let mut set = MarkerSet {
            names: Vec::new(),
            segment: Vec::new(),
            offset: Vec::new(),
            weight: Vec::new(),
        };
        for m in &self.marker {
            let s = model.segment_index(&m.segment).ok_or_else(|| {
                bad(format!(
                    "marker {:?} on unknown segment {:?}",
                    m.name, m.segment
                ))
            })?;
            if m.offset.iter().any(|c| !c.is_finite()) || !(m.weight.is_finite() && m.weight > 0.0)
            {
                return Err(bad(format!(
                    "marker {:?}: offset must be finite and weight > 0",
                    m.name
                )));
            }
            set.names.push(m.name.clone());
            set.segment.push(s);
            set.offset.push(Vector3::from(m.offset));
            set.weight.push(m.weight);
        }
        Ok((model, set))
    }
}

/// The calibrated model, its markers, and how they were obtained.
#[derive(Debug, Clone)]
pub struct CalibratedModel {
    /// The (scaled) model the inverse kinematics and dynamics use.
    pub model: Model,
    /// Markers placed on its segments.
    pub markers: MarkerSet,
    /// What was saved or loaded.
    pub saved: CalibratedSubject,
    /// How: `subject file …`, `static trial …`, `first frames …`, `nominal`.
    pub how: String,
    /// Per-marker RMS residual over the static frames, m (NaN: not seen; empty: loaded or
    /// nominal).
    pub residual: Vec<f64>,
}

impl CalibratedSubject {
    /// The calibrated model from a saved subject and the `base` model built for it.
    pub fn into_calibrated(self, base: &Model, origin: &str) -> Result<CalibratedModel> {
        let (model, markers) = self.apply(base, origin)?;
        Ok(CalibratedModel {
            model,
            markers,
            saved: self,
            how: format!("subject file {origin}"),
            residual: Vec::new(),
        })
    }
}

/// Where the static frames come from.
pub enum StaticSource<'a> {
    /// A marker track and the time range of its static frames, and a label for messages.
    Track(&'a MarkerTrack, Range<f64>, String),
    /// No calibration: the protocol's nominal positions.
    Nominal,
}

/// Calibrate `base` (the model built for `subject`) with `protocol` from `source`
/// ([`super::calibrate::calibrate`]: segment scale from inter-marker distances, markers
/// placed by least squares over the static frames).
pub fn calibrate_subject(
    base: &Model,
    subject: &Subject,
    protocol: &Protocol,
    source: StaticSource<'_>,
    ik: &IkOptions,
) -> Result<CalibratedModel> {
    let (model, markers, how, residual, scale) = match source {
        StaticSource::Track(track, range, label) => {
            let c = calibrate(base, protocol, track, range.clone(), ik)?;
            let how = format!(
                "{label}, {} frames at t = {:.3}…{:.3} s",
                c.frames.len(),
                track.times[c.frames.start],
                track.times[c.frames.end - 1]
            );
            (c.model, c.markers, how, c.residual, c.scale)
        }
        StaticSource::Nominal => {
            let set = protocol.bind(base)?;
            let n = base.segments.len();
            (
                base.clone(),
                set,
                "nominal".to_string(),
                Vec::new(),
                vec![1.0; n],
            )
        }
    };
    let saved = CalibratedSubject {
        format: "bodyload-subject".into(),
        version: 1,
        subject: *subject,
        variant: base.variant.clone(),
        protocol: protocol.name.clone(),
        model_data_hash: base.data_hash.clone(),
        scale: base
            .segments
            .iter()
            .zip(&scale)
            .map(|(s, &k)| (s.name.clone(), k))
            .collect(),
        marker: (0..markers.len())
            .map(|k| SavedMarker {
                name: markers.names[k].clone(),
                segment: model.segments[markers.segment[k]].name.clone(),
                offset: markers.offset[k].into(),
                weight: markers.weight[k],
                residual: residual.get(k).copied().filter(|r| r.is_finite()),
            })
            .collect(),
    };
    Ok(CalibratedModel {
        model,
        markers,
        saved,
        how,
        residual,
    })
}

/// Warm-started inverse kinematics of every frame of `track`: segment poses (named by the
/// standard segment each model segment moves as, so the pose conditioning and the fold
/// treat them as recorded poses) and the per-frame fit quality. Warns about protocol markers
/// the track never has.
pub fn solve_track(
    cal: &CalibratedModel,
    track: &MarkerTrack,
    ik: &IkOptions,
    warnings: &mut Vec<Warning>,
) -> Result<(PoseTrack, IkQuality)> {
    let (mut poses, quality) = ik_pose_track_with_set(&cal.model, &cal.markers, track, ik)?;
    poses.segments = cal
        .model
        .segments
        .iter()
        .map(|s| s.merged.first().unwrap_or(&s.name).clone())
        .collect();
    if !quality.absent.is_empty() {
        warnings.push(Warning {
            topic: Some(track.topic.clone()),
            time_s: None,
            message: format!(
                "{} protocol markers are not in the recording and are left out of the fit: {}",
                quality.absent.len(),
                quality.absent.join(", ")
            ),
        });
    }
    let bad = quality.frames.iter().filter(|f| !f.converged).count();
    if bad > 0 {
        warnings.push(Warning {
            topic: Some(track.topic.clone()),
            time_s: None,
            message: format!(
                "inverse kinematics did not converge in {bad} of {} frames (see /quality/kinematics)",
                quality.frames.len()
            ),
        });
    }
    Ok((poses, quality))
}

/// The track with a common subject prefix stripped from its marker names (`A22:LASI` →
/// `LASI`, as Vicon writes labels for a named subject), when every name has one and the
/// stripped names stay unique; `None` when there is nothing to strip.
pub fn strip_subject_prefix(track: &MarkerTrack) -> Option<MarkerTrack> {
    let stripped: Vec<String> = track
        .names
        .iter()
        .map(|n| n.rsplit_once(':').map(|(_, b)| b.to_string()))
        .collect::<Option<Vec<_>>>()?;
    let mut unique = stripped.clone();
    unique.sort();
    unique.dedup();
    if unique.len() != stripped.len() {
        return None;
    }
    Some(MarkerTrack {
        names: stripped,
        ..track.clone()
    })
}

/// Lab positions of every marker of `set` on `poses` (one pose per model segment).
pub fn fitted_markers(set: &MarkerSet, poses: &[Isometry3<f64>], out: &mut Vec<Vector3<f64>>) {
    out.clear();
    out.extend((0..set.len()).map(|k| {
        poses[set.segment[k]]
            .transform_point(&set.offset[k].into())
            .coords
    }));
}

/// Distance from each fitted marker to its measurement, m (NaN where not measured), of frame
/// `f` of `track` at the solved `poses` of that frame.
pub fn marker_errors(
    set: &MarkerSet,
    track: &MarkerTrack,
    f: usize,
    poses: &[Isometry3<f64>],
) -> Vec<f64> {
    (0..set.len())
        .map(|k| {
            let Some(c) = track.index_of(&set.names[k]) else {
                return f64::NAN;
            };
            match track.get(f, c) {
                Some(y) => (poses[set.segment[k]]
                    .transform_point(&set.offset[k].into())
                    .coords
                    - y)
                    .norm(),
                None => f64::NAN,
            }
        })
        .collect()
}
