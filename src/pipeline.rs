//! The `process` job: a short, visible sequence of stages (design brief, "The pipeline").
//!
//! 1. read the recording ([`crate::io`]);
//! 2. condition the signals onto one analysis clock ([`crate::condition`]);
//! 3. (from segment poses) inverse dynamics per frame ([`crate::dynamics`]);
//! 4. write the derived channels and the provenance to a new MCAP, atomically.
//!
//! Later stages (muscle geometry, recruitment, energy) join the per-frame fold of step 3.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::channels::{self, JsonObject};
use crate::condition::{self, ConditionOptions, Conditioned};
use crate::io::{self, OutputWriter, ReadOptions};
use crate::model::{self, Model};
use crate::recording::{Recording, Sex, Subject};
use crate::{Error, Result, Warning};

/// Where the job reports progress (the CLI shows a bar on a terminal; tests pass [`NoProgress`]).
pub trait Progress {
    /// A stage begins, with `total` units of work.
    fn stage(&self, name: &str, total: u64);
    /// `n` more units are done.
    fn advance(&self, n: u64);
}

/// Reports nothing.
pub struct NoProgress;

impl Progress for NoProgress {
    fn stage(&self, _: &str, _: u64) {}
    fn advance(&self, _: u64) {}
}

/// Every option of `process`, with its effective value (recorded in the output's provenance).
#[derive(Debug, Clone, Serialize)]
pub struct ProcessOptions {
    /// Signal conditioning.
    pub condition: ConditionOptions,
    /// Which topics play which role (default: found by schema).
    pub topics: ReadOptions,
    /// Model variant name or segment list.
    pub variant: String,
    /// A model file instead of the embedded standard model.
    pub model_file: Option<PathBuf>,
    /// Subject overrides (else from the recording's `bodyload.subject` metadata).
    pub stature: Option<f64>,
    /// Body mass, kg.
    pub mass: Option<f64>,
    /// Sex.
    pub sex: Option<Sex>,
    /// Force-plate load threshold, N.
    pub plate_threshold: f64,
}

impl Default for ProcessOptions {
    fn default() -> Self {
        ProcessOptions {
            condition: ConditionOptions::default(),
            topics: ReadOptions::default(),
            variant: "whole-body".into(),
            model_file: None,
            stature: None,
            mass: None,
            sex: None,
            plate_threshold: 20.0,
        }
    }
}

/// Parse `--topics ROLE=TOPIC` entries (roles: markers, plate, poses).
pub fn parse_topic_roles(entries: &[String]) -> Result<ReadOptions> {
    let mut opts = ReadOptions::default();
    for e in entries {
        let (role, topic) = e.split_once('=').ok_or_else(|| {
            Error::BadOption(format!(
                "--topics {e:?}: expected ROLE=TOPIC with ROLE one of markers, plate, poses"
            ))
        })?;
        match role.trim() {
            "markers" => opts.marker_topic = Some(topic.trim().to_string()),
            "plate" | "plates" => opts.plate_topics.push(topic.trim().to_string()),
            "poses" => opts.pose_topic = Some(topic.trim().to_string()),
            other => {
                return Err(Error::BadOption(format!(
                    "--topics {e:?}: unknown role {other:?}; roles are markers, plate, poses"
                )))
            }
        }
    }
    Ok(opts)
}

/// Load the model data (embedded standard model, or `path`) and build it for a subject and
/// a variant.
pub fn load_model(path: Option<&Path>, subject: &Subject, variant: &str) -> Result<Model> {
    let (text, origin) = match path {
        Some(p) => (
            std::fs::read_to_string(p).map_err(|e| Error::io(p, e))?,
            p.display().to_string(),
        ),
        None => (
            model::STANDARD_MODEL.to_string(),
            "<embedded standard model>".to_string(),
        ),
    };
    let data = model::parse_model(&text, &origin)?;
    let variant: model::Variant = variant.parse()?;
    model::build(&data, subject, &variant)
}

/// What a run did, for the terminal and for `--json`.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// Input file.
    pub input: PathBuf,
    /// Output file.
    pub output: PathBuf,
    /// Frames on the analysis clock.
    pub frames: usize,
    /// Analysis rate, Hz.
    pub rate: f64,
    /// Duration of the analysis clock, s.
    pub duration: f64,
    /// Messages written per derived topic.
    pub channels: BTreeMap<String, u64>,
    /// Marker gaps filled, and left missing.
    pub gaps_filled: usize,
    /// Marker gaps too long to fill.
    pub gaps_left: usize,
    /// Largest root residual force over body weight (when dynamics ran).
    pub max_residual_force_bw: Option<f64>,
    /// Everything noticed along the way.
    pub warnings: Vec<Warning>,
}

impl std::fmt::Display for Summary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "{} → {}: {} frames at {:.6} Hz ({:.3} s)",
            self.input.display(),
            self.output.display(),
            self.frames,
            self.rate,
            self.duration
        )?;
        for (topic, n) in &self.channels {
            writeln!(f, "  {topic:<28} {n} messages")?;
        }
        if self.gaps_filled + self.gaps_left > 0 {
            writeln!(
                f,
                "  marker gaps: {} filled, {} left missing",
                self.gaps_filled, self.gaps_left
            )?;
        }
        if let Some(r) = self.max_residual_force_bw {
            writeln!(f, "  largest root residual force: {r:.3e} × body weight")?;
        }
        Ok(())
    }
}

/// Run the whole job on one file.
pub fn process(
    input: &Path,
    output: &Path,
    opts: &ProcessOptions,
    command_line: &[String],
    progress: &dyn Progress,
) -> Result<Summary> {
    // Open the output first: refusing to overwrite the input, or an unwritable folder, is
    // better said before minutes of work.
    let mut writer = OutputWriter::create(output, Some(input))?;

    // 1. Read.
    progress.stage("reading", 0);
    let rec = io::read_recording(input, &opts.topics)?;
    if rec.poses.is_none() {
        // Without segment poses the job needs at least markers or plates to condition.
        io::require_channels(&rec, rec.plates.is_empty(), false)?;
    }
    let mut warnings = rec.warnings.clone();

    // 2. Condition.
    progress.stage("conditioning", 0);
    let cond = condition::condition(&rec, &opts.condition)?;
    warnings.extend(cond.warnings.iter().cloned());

    let mut summary = Summary {
        input: input.to_path_buf(),
        output: output.to_path_buf(),
        frames: cond.times.len(),
        rate: cond.rate,
        duration: cond.times.last().copied().unwrap_or(0.0) - cond.times.first().copied().unwrap_or(0.0),
        channels: BTreeMap::new(),
        gaps_filled: cond.gaps.iter().filter(|g| g.filled).count(),
        gaps_left: cond.gaps.iter().filter(|g| !g.filled).count(),
        max_residual_force_bw: None,
        warnings: Vec::new(),
    };

    // 4. Write (the conditioned channels now; dynamics joins here when poses are present).
    progress.stage("writing", cond.times.len() as u64);
    write_conditioned(&mut writer, &rec, &cond, &mut summary, progress)?;

    writer.add_provenance(&provenance(input, opts, command_line, None)?)?;
    writer.finish()?;
    summary.warnings = warnings;
    Ok(summary)
}

/// Log time (ns) of an analysis-clock instant.
fn log_time(rec: &Recording, t: f64) -> u64 {
    rec.t0_ns.saturating_add((t * 1e9).round().max(0.0) as u64)
}

fn write_conditioned(
    writer: &mut OutputWriter,
    rec: &Recording,
    cond: &Conditioned,
    summary: &mut Summary,
    progress: &dyn Progress,
) -> Result<()> {
    let mut json = JsonObject::new();
    if let Some(m) = &cond.markers {
        let ch = writer.add_channel(
            channels::CONDITIONED_MARKERS,
            io::schema::CONDITIONED_MARKERS,
            io::schema::CONDITIONED_MARKERS_SCHEMA,
        )?;
        let n = m.names.len();
        for (k, &t) in cond.times.iter().enumerate() {
            json.clear();
            for (j, name) in m.names.iter().enumerate() {
                let i = k * n + j;
                let p = m.position[i];
                if p.iter().all(|c| c.is_finite()) {
                    json.open(name)
                        .vec3("position", &p)
                        .vec3("velocity", &m.velocity[i])
                        .vec3("acceleration", &m.acceleration[i])
                        .bool("filled", m.filled[i])
                        .close();
                } else {
                    json.null(name);
                }
            }
            writer.write(ch, log_time(rec, t), json.finish().as_bytes())?;
            progress.advance(1);
        }
        *summary
            .channels
            .entry(channels::CONDITIONED_MARKERS.to_string())
            .or_default() += cond.times.len() as u64;
    }
    if !cond.plates.is_empty() {
        let ch = writer.add_channel(
            channels::CONDITIONED_PLATES,
            io::schema::CONDITIONED_WRENCHES,
            io::schema::CONDITIONED_WRENCHES_SCHEMA,
        )?;
        for (k, &t) in cond.times.iter().enumerate() {
            json.clear();
            for p in &cond.plates {
                json.open(&p.plate)
                    .vec3("force", &p.force[k])
                    .vec3("moment", &p.moment[k])
                    .close();
            }
            writer.write(ch, log_time(rec, t), json.finish().as_bytes())?;
        }
        *summary
            .channels
            .entry(channels::CONDITIONED_PLATES.to_string())
            .or_default() += cond.times.len() as u64;
    }
    Ok(())
}

/// The provenance record: version, command line, every option's effective value, the input's
/// name and size, and (when a model was used) its variant and data hash. No timestamps, so
/// the same input and options give the same bytes.
fn provenance(
    input: &Path,
    opts: &ProcessOptions,
    command_line: &[String],
    model: Option<&Model>,
) -> Result<io::Provenance> {
    let mut p = io::Provenance::new(command_line.iter().cloned()).with_input(input)?;
    let options = serde_json::to_value(opts).map_err(|e| Error::BadOption(e.to_string()))?;
    flatten_options("", &options, &mut p.options);
    p.options
        .insert("lab_frame".into(), "right-handed, z up".into());
    if let Some(m) = model {
        p.model_variant = Some(m.variant.clone());
        p.model_hash = Some(m.data_hash.clone());
        p.options.insert(
            "gravity_m_s2".into(),
            format!("[{}, {}, {}]", m.gravity.x, m.gravity.y, m.gravity.z),
        );
    }
    Ok(p)
}

/// Options as `section.name → value` text, defaults included.
fn flatten_options(prefix: &str, v: &serde_json::Value, out: &mut BTreeMap<String, String>) {
    match v {
        serde_json::Value::Object(map) => {
            for (k, v) in map {
                let key = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                flatten_options(&key, v, out);
            }
        }
        other => {
            out.insert(prefix.to_string(), other.to_string());
        }
    }
}
