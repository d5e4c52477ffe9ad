//! Camera channels (issue 9, stage 3b): 2-D observations from several cameras, their
//! calibration, and the 3-D reconstruction of the markers.
//!
//! The paper measured its subjects with two opto-electronic PSD cameras (Hamamatsu C3570, §3):
//! each gives the 2-D sensor position of each lit LED marker, and the 3-D positions follow
//! from two or more cameras. This module turns such raw observations into the same
//! [`MarkerTrack`](crate::recording::MarkerTrack) any marker input gives, so that every later
//! stage runs unchanged:
//!
//! * [`model`] — the camera: 11-parameter DLT with optional Brown distortion, and the
//!   equivalent intrinsics + pose.
//! * [`calibrate`] — linear DLT (SVD, Hartley normalisation) then Levenberg–Marquardt over all
//!   cameras and calibration points; reprojection and 3-D residual report.
//! * [`reconstruct`] — per marker and instant, linear triangulation from every camera that
//!   sees it, refined by minimising the reprojection error; one camera → missing.
//! * [`file`] — the `bodyload.CameraObservation` channel, the `bodyload.camera` metadata
//!   record, camera files (`--cameras FILE`, TOML or JSON) and calibration-point files.
//!
//! Units: lab positions in m; sensor coordinates `u, v` in the sensor's own units (pixels,
//! volts of a PSD, …), whatever the calibration was made in.

pub mod calibrate;
pub mod file;
pub mod model;
pub mod reconstruct;

use nalgebra::Vector2;

pub use calibrate::{
    calibrate, linear_dlt, CalibrationOptions, CalibrationPoints, CalibrationReport, CameraReport,
};
pub use file::{read_camera_file, read_points_file, write_camera_file};
pub use model::{Camera, Distortion, Intrinsics};
pub use reconstruct::{
    reconstruct, reconstruct_recording, triangulate, write_reconstruction, ReconstructOptions,
    Reconstruction, Triangulated,
};

/// `a > b`, false when either is NaN (so a NaN fails every check written `!above(…)`).
pub(crate) fn above(a: f64, b: f64) -> bool {
    a > b
}

/// What a recording carries from its cameras: raw observations and, from `bodyload.camera`
/// metadata records, the calibrated cameras and the sensors' extents.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CameraRecording {
    /// One track per camera id, in first-seen order.
    pub tracks: Vec<CameraTrack>,
    /// Calibrated cameras from the recording's metadata.
    pub cameras: Vec<Camera>,
    /// Sensor extents `[u, v]` by camera id, from any `bodyload.camera` record (also those
    /// without a calibration, e.g. in a calibration recording).
    pub sensor_ranges: Vec<(String, [f64; 2])>,
}

impl CameraRecording {
    /// The sensor range of a camera, if a record gives it.
    pub fn sensor_range(&self, camera: &str) -> Option<[f64; 2]> {
        self.sensor_ranges
            .iter()
            .find(|(c, _)| c == camera)
            .map(|(_, r)| *r)
    }
}

/// The observations of one camera over time.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CameraTrack {
    /// Camera id (the `camera` field of its messages).
    pub camera: String,
    /// The topic the observations came from.
    pub topic: String,
    /// Point (marker) names, first-seen order; indexed points are named "0", "1", ….
    pub names: Vec<String>,
    /// Frames in time order (strictly increasing times).
    pub frames: Vec<ObservationFrame>,
}

/// One message of a camera: the points it saw.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ObservationFrame {
    /// Message time, s since the recording's start.
    pub time: f64,
    /// The points seen (missing or saturated markers are absent).
    pub points: Vec<ObservedPoint>,
}

/// One point seen by a camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObservedPoint {
    /// Index into [`CameraTrack::names`].
    pub point: usize,
    /// Time of this observation after the frame's time, s (multiplexed LEDs are lit one
    /// after another; 0 for cameras that expose all points at once).
    pub dt: f64,
    /// Sensor coordinates `(u, v)`, sensor units.
    pub uv: Vector2<f64>,
}

impl CameraTrack {
    /// Index of a point name.
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.names.iter().position(|n| n == name)
    }

    /// The observations of one point as time-sorted `(t, uv)` samples (frame time + dt).
    pub fn series(&self, point: usize) -> Vec<(f64, Vector2<f64>)> {
        let mut s: Vec<(f64, Vector2<f64>)> = self
            .frames
            .iter()
            .flat_map(|f| {
                f.points
                    .iter()
                    .filter(move |p| p.point == point)
                    .map(move |p| (f.time + p.dt, p.uv))
            })
            .collect();
        s.sort_by(|a, b| a.0.total_cmp(&b.0));
        s
    }
}
