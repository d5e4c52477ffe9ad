//! What a recording holds once read: markers, force plates, subject, plate geometry and
//! (optionally) segment poses — in SI units, in the lab frame (right-handed, z up, gravity
//! along −z), with time in seconds since the recording's first message.
//!
//! Every reader (MCAP, later C3D/TRC/MOT and ROS) produces a [`Recording`]; every stage after
//! reading consumes one. Nothing here knows about files.

use std::collections::BTreeMap;

use nalgebra::{UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::Warning;

/// A whole recording in memory, SI units, lab frame.
#[derive(Debug, Clone, Default)]
pub struct Recording {
    /// Where it came from (file name), for messages.
    pub source: String,
    /// Log time (ns) that `t = 0` stands for: the earliest message of the recording.
    pub t0_ns: u64,
    /// Optical markers, if the recording has a marker channel.
    pub markers: Option<MarkerTrack>,
    /// One track per force plate.
    pub plates: Vec<PlateTrack>,
    /// Plate geometry (from metadata or a plate file), by plate id.
    pub plate_geometry: Vec<PlateGeometry>,
    /// Stature, mass, sex.
    pub subject: Option<Subject>,
    /// Segment poses carried by the recording itself (rigid bodies, synthetic ground truth).
    pub poses: Option<PoseTrack>,
    /// Raw 2-D camera observations and camera calibrations (issue 9), when the recording has
    /// them; the pipeline reconstructs `markers` from them when there are no 3-D markers.
    pub cameras: Option<crate::cameras::CameraRecording>,
    /// Every metadata record as read (name → key/value map), for provenance.
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
    /// What the reader noticed and worked around (truncation, reordering, …).
    pub warnings: Vec<Warning>,
}

/// Named 3-D marker positions over time.
#[derive(Debug, Clone, PartialEq)]
pub struct MarkerTrack {
    /// The topic the markers came from.
    pub topic: String,
    /// Marker names, in a fixed order.
    pub names: Vec<String>,
    /// Sample times, s since the recording's `t0_ns`; strictly increasing.
    pub times: Vec<f64>,
    /// Positions, m, lab frame, frame-major: `positions[frame * names.len() + marker]`;
    /// NaN in all three coordinates where the marker is missing.
    pub positions: Vec<Vector3<f64>>,
}

impl MarkerTrack {
    /// Number of frames.
    pub fn n_frames(&self) -> usize {
        self.times.len()
    }
    /// Number of markers.
    pub fn n_markers(&self) -> usize {
        self.names.len()
    }
    /// Position of `marker` at `frame`, `None` where missing.
    pub fn get(&self, frame: usize, marker: usize) -> Option<Vector3<f64>> {
        let p = self.positions[frame * self.names.len() + marker];
        p.iter().all(|c| c.is_finite()).then_some(p)
    }
    /// Index of a marker by name.
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.names.iter().position(|n| n == name)
    }
}

/// The wrench one force plate measured over time, at the plate origin, in the plate frame.
#[derive(Debug, Clone, PartialEq)]
pub struct PlateTrack {
    /// The topic the samples came from.
    pub topic: String,
    /// Plate id (matches [`PlateGeometry::plate`]).
    pub plate: String,
    /// Sample times, s since the recording's `t0_ns`; strictly increasing.
    pub times: Vec<f64>,
    /// Ground reaction force — the force the plate exerts on the body — N, plate frame.
    /// (Importers of raw plate data, which measure the force on the plate, flip the sign.)
    pub force: Vec<Vector3<f64>>,
    /// Moment of the ground reaction about the plate origin, N·m, plate frame.
    pub moment: Vec<Vector3<f64>>,
}

/// Where a force plate is and how it is oriented.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlateGeometry {
    /// Plate id.
    pub plate: String,
    /// The plate origin (the point the measured moment is taken about), m, lab frame.
    pub origin: Vector3<f64>,
    /// Rotation from the plate frame to the lab frame.
    pub rotation: UnitQuaternion<f64>,
    /// The four corners of the top surface, m, lab frame (C3D FORCE_PLATFORM:CORNERS order).
    pub corners: [Vector3<f64>; 4],
    /// The segment this plate is fixed to, when it is (a split-belt treadmill lane, an
    /// instrumented shoe or pedal); `None` = the load goes to the foot nearest its centre of
    /// pressure.
    #[serde(default)]
    pub segment: Option<String>,
}

/// The subject's anthropometry.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Subject {
    /// Stature, m.
    pub stature: f64,
    /// Body mass, kg.
    pub mass: f64,
    /// Sex, which selects the segment-parameter regression.
    pub sex: Sex,
}

/// Sex, as the segment-parameter tables distinguish it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Sex {
    Male,
    Female,
}

impl std::str::FromStr for Sex {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.trim().to_ascii_lowercase().as_str() {
            "male" | "m" => Ok(Sex::Male),
            "female" | "f" => Ok(Sex::Female),
            other => Err(format!("sex must be \"male\" or \"female\", not {other:?}")),
        }
    }
}

impl std::fmt::Display for Sex {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Sex::Male => "male",
            Sex::Female => "female",
        })
    }
}

/// Segment poses over time (rigid-body channels, or a synthetic ground truth).
#[derive(Debug, Clone, PartialEq)]
pub struct PoseTrack {
    /// The topic the poses came from.
    pub topic: String,
    /// Segment names, matching the model's segment names.
    pub segments: Vec<String>,
    /// Sample times, s since the recording's `t0_ns`; strictly increasing.
    pub times: Vec<f64>,
    /// Frame-major: `[frame * segments.len() + segment]`, the segment frame's origin in the lab, m.
    pub origins: Vec<Vector3<f64>>,
    /// Frame-major: rotation from the segment frame to the lab frame.
    pub rotations: Vec<UnitQuaternion<f64>>,
}
