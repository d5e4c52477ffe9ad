//! Camera data in files: the `bodyload.CameraObservation` channel (decode and encode), the
//! `bodyload.camera` metadata record, camera files (`--cameras FILE`, TOML or JSON by
//! extension) and calibration-point files.
//!
//! Observation message (`schemas/input/bodyload.CameraObservation.schema.json`):
//! `{"camera": "cam1", "points": {"RASI": {"u": 412.3, "v": 388.1, "dt": 0.0004}, "LASI": null}}`
//! or `"points": [{"u", "v"}, null, …]` for indexed points (named "0", "1", …). A missing or
//! saturated point is absent or null; `dt` (s, default 0) is the point's own time after the
//! message's log time, for multiplexed systems.

use std::collections::BTreeMap;
use std::path::Path;

use nalgebra::{Quaternion, Rotation3, UnitQuaternion, Vector2, Vector3};
use serde::{Deserialize, Serialize};
use serde_json::{json, Map, Value};

use super::above;
use super::model::{Camera, Distortion, Intrinsics};
use super::{CalibrationPoints, CameraRecording, CameraTrack, ObservationFrame, ObservedPoint};
use crate::io::schema;
use crate::{Error, Result};

/// Builds a [`CameraRecording`] from observation messages and `bodyload.camera` records, in
/// the order the reader meets them (each topic's messages in time order).
#[derive(Debug, Default)]
pub struct ObservationDecoder {
    rec: CameraRecording,
}

fn num(v: Option<&Value>, what: &str) -> std::result::Result<f64, String> {
    match v.and_then(Value::as_f64) {
        Some(x) if x.is_finite() => Ok(x),
        _ => Err(format!(
            "{what} should be a finite number, found {}",
            v.map(|v| v.to_string()).unwrap_or_else(|| "nothing".into())
        )),
    }
}

impl ObservationDecoder {
    /// Decode one `bodyload.CameraObservation` message of `topic` at time `t` (s). `Err` is a
    /// description of what is wrong with the message.
    pub fn push(&mut self, topic: &str, t: f64, v: &Value) -> std::result::Result<(), String> {
        let Some(obj) = v.as_object() else {
            return Err(format!(
                "a {} message must be an object {{camera, points}}",
                schema::CAMERA_OBSERVATION
            ));
        };
        let camera = match obj.get("camera") {
            Some(Value::String(s)) if !s.is_empty() => s.clone(),
            _ => return Err("field camera should be the camera id (a non-empty string)".into()),
        };
        let k = match self.rec.tracks.iter().position(|c| c.camera == camera) {
            Some(k) => k,
            None => {
                self.rec.tracks.push(CameraTrack {
                    camera: camera.clone(),
                    topic: topic.to_string(),
                    ..CameraTrack::default()
                });
                self.rec.tracks.len() - 1
            }
        };
        let track = &mut self.rec.tracks[k];
        if track.topic != topic {
            return Err(format!(
                "camera {camera:?} is on two topics ({} and {topic}); keep one topic per camera",
                track.topic
            ));
        }
        if let Some(last) = track.frames.last() {
            if last.time >= t {
                return Err(format!(
                    "two observations of camera {camera:?} at the same time; one message per \
                     camera and instant"
                ));
            }
        }
        let entries: Vec<(String, &Value)> = match obj.get("points") {
            Some(Value::Object(m)) => m.iter().map(|(k, v)| (k.clone(), v)).collect(),
            Some(Value::Array(a)) => a
                .iter()
                .enumerate()
                .map(|(i, v)| (i.to_string(), v))
                .collect(),
            _ => {
                return Err(
                    "field points should be an object (name → {u, v} or null) or an array".into(),
                )
            }
        };
        let mut frame = ObservationFrame {
            time: t,
            points: Vec::with_capacity(entries.len()),
        };
        for (name, val) in entries {
            if val.is_null() {
                continue;
            }
            let p = val.as_object().ok_or_else(|| {
                format!("camera {camera:?}, point {name:?}: should be {{u, v}} or null")
            })?;
            let ctx = |f: &str| format!("camera {camera:?}, point {name:?}: field {f}");
            let u = num(p.get("u"), &ctx("u"))?;
            let vv = num(p.get("v"), &ctx("v"))?;
            let dt = match p.get("dt") {
                None => 0.0,
                d => num(d, &ctx("dt"))?,
            };
            if !(0.0..1.0).contains(&dt) {
                return Err(format!(
                    "{}: {dt} s; dt is the point's time after the message's, 0 ≤ dt < 1 s",
                    ctx("dt")
                ));
            }
            let i = match track.index_of(&name) {
                Some(i) => i,
                None => {
                    track.names.push(name.clone());
                    track.names.len() - 1
                }
            };
            frame.points.push(ObservedPoint {
                point: i,
                dt,
                uv: Vector2::new(u, vv),
            });
        }
        track.frames.push(frame);
        Ok(())
    }

    /// Decode one `bodyload.camera` metadata record.
    pub fn metadata(&mut self, map: &BTreeMap<String, String>) -> std::result::Result<(), String> {
        let id = map
            .get("camera")
            .filter(|s| !s.is_empty())
            .ok_or("key \"camera\" (the camera id) is missing")?
            .clone();
        if self.rec.sensor_ranges.iter().any(|(c, _)| *c == id)
            || self.rec.cameras.iter().any(|c| c.id() == id)
        {
            return Err(format!("camera {id:?} is described twice; keep one record"));
        }
        let array = |key: &str, n: usize| -> std::result::Result<Option<Vec<f64>>, String> {
            let Some(raw) = map.get(key) else {
                return Ok(None);
            };
            let v: Value = serde_json::from_str(raw)
                .map_err(|e| format!("camera {id:?}, key {key:?}: not JSON: {e}"))?;
            let a: Option<Vec<f64>> = v
                .as_array()
                .map(|a| a.iter().filter_map(Value::as_f64).collect());
            match a {
                Some(a) if a.len() == n && a.iter().all(|x| x.is_finite()) => Ok(Some(a)),
                _ => Err(format!(
                    "camera {id:?}, key {key:?}: should be an array of {n} finite numbers, found {raw}"
                )),
            }
        };
        let range = array("sensor_range", 2)?.map(|r| [r[0], r[1]]);
        let distortion = array("distortion", 5)?
            .map(|d| Distortion::from_array([d[0], d[1], d[2], d[3], d[4]]))
            .unwrap_or_default();
        if let Some(r) = range {
            self.rec.sensor_ranges.push((id.clone(), r));
        }
        if let Some(l) = array("dlt", 11)? {
            let mut dlt = [0.0; 11];
            dlt.copy_from_slice(&l);
            let cam = Camera::from_dlt(&id, dlt, distortion, range).map_err(|e| e.to_string())?;
            self.rec.cameras.push(cam);
        }
        Ok(())
    }

    /// The camera data read, `None` if the recording had none.
    pub fn finish(self) -> Option<CameraRecording> {
        let r = self.rec;
        (!r.tracks.is_empty() || !r.cameras.is_empty() || !r.sensor_ranges.is_empty()).then_some(r)
    }
}

/// The observation messages of a camera recording: (topic, time s, JSON bytes), per track in
/// time order.
pub fn observation_messages(rec: &CameraRecording) -> Vec<(String, f64, Vec<u8>)> {
    let mut out = Vec::new();
    for t in &rec.tracks {
        for f in &t.frames {
            let mut pts = Map::new();
            for p in &f.points {
                let mut o = Map::new();
                o.insert("u".into(), json!(p.uv.x));
                o.insert("v".into(), json!(p.uv.y));
                if p.dt != 0.0 {
                    o.insert("dt".into(), json!(p.dt));
                }
                pts.insert(t.names[p.point].clone(), Value::Object(o));
            }
            let v = json!({"camera": t.camera, "points": pts});
            out.push((
                t.topic.clone(),
                f.time,
                serde_json::to_vec(&v).unwrap_or_default(),
            ));
        }
    }
    out
}

/// The `bodyload.camera` records of a camera recording: calibrated cameras (DLT, distortion
/// if any, sensor range) and sensor-only records.
pub fn metadata_records(rec: &CameraRecording) -> Vec<(String, BTreeMap<String, String>)> {
    let mut out = Vec::new();
    for c in &rec.cameras {
        let mut m = BTreeMap::new();
        m.insert("camera".to_string(), c.id().to_string());
        m.insert("dlt".to_string(), json!(c.dlt().to_vec()).to_string());
        if !c.distortion().is_zero() {
            m.insert(
                "distortion".to_string(),
                json!(c.distortion().as_array().to_vec()).to_string(),
            );
        }
        if let Some(r) = c.sensor_range().or_else(|| rec.sensor_range(c.id())) {
            m.insert("sensor_range".to_string(), json!(r.to_vec()).to_string());
        }
        out.push((schema::CAMERA.to_string(), m));
    }
    for (id, r) in &rec.sensor_ranges {
        if rec.cameras.iter().all(|c| c.id() != id) {
            let m = BTreeMap::from([
                ("camera".to_string(), id.clone()),
                ("sensor_range".to_string(), json!(r.to_vec()).to_string()),
            ]);
            out.push((schema::CAMERA.to_string(), m));
        }
    }
    out
}

/// A camera file: `[[camera]]` entries (TOML) or `{"camera": [...]}` (JSON).
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct CameraFile {
    camera: Vec<CameraEntry>,
}

/// One camera: the DLT, or intrinsics + pose, or both (then they must agree).
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct CameraEntry {
    id: String,
    /// L1…L11.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    dlt: Option<Vec<f64>>,
    /// Extent of u and v, sensor units.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    sensor_range: Option<[f64; 2]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    intrinsics: Option<Intrinsics>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pose: Option<PoseEntry>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    distortion: Option<Distortion>,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct PoseEntry {
    /// Rotation lab → camera, quaternion [x, y, z, w].
    rotation: [f64; 4],
    /// The lab origin in camera coordinates, m.
    translation: [f64; 3],
}

fn bad_file(path: &Path, what: String) -> Error {
    Error::BadModel {
        path: path.display().to_string(),
        what,
    }
}

fn is_json(path: &Path) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("json"))
}

fn entry_camera(path: &Path, e: &CameraEntry) -> Result<Camera> {
    let d = e.distortion.unwrap_or_default();
    let from_pose = match (&e.intrinsics, &e.pose) {
        (Some(k), Some(p)) => {
            let q = Quaternion::new(p.rotation[3], p.rotation[0], p.rotation[1], p.rotation[2]);
            if !above(1e-6, (q.norm() - 1.0).abs()) {
                return Err(bad_file(
                    path,
                    format!(
                        "camera {:?}: pose.rotation [x, y, z, w] has norm {}, not 1",
                        e.id,
                        q.norm()
                    ),
                ));
            }
            let r: Rotation3<f64> = UnitQuaternion::from_quaternion(q).to_rotation_matrix();
            Some(Camera::from_pinhole(
                &e.id,
                *k,
                r,
                Vector3::from(p.translation),
                d,
                e.sensor_range,
            )?)
        }
        (None, None) => None,
        _ => {
            return Err(bad_file(
                path,
                format!(
                    "camera {:?}: intrinsics and pose go together; give both, or a dlt",
                    e.id
                ),
            ))
        }
    };
    match (&e.dlt, from_pose) {
        (Some(l), pose) => {
            let dlt: [f64; 11] = l.as_slice().try_into().map_err(|_| {
                bad_file(
                    path,
                    format!(
                        "camera {:?}: dlt must have 11 numbers, has {}",
                        e.id,
                        l.len()
                    ),
                )
            })?;
            let c = Camera::from_dlt(&e.id, dlt, d, e.sensor_range)?;
            if let Some(p) = pose {
                let (a, b) = (c.matrix(), p.matrix());
                if (a - b).norm() > 1e-6 * a.norm() {
                    return Err(bad_file(
                        path,
                        format!(
                            "camera {:?}: its dlt and its intrinsics + pose are different \
                             cameras (relative difference {:.2e}); keep one",
                            e.id,
                            (a - b).norm() / a.norm()
                        ),
                    ));
                }
            }
            Ok(c)
        }
        (None, Some(p)) => Ok(p),
        (None, None) => Err(bad_file(
            path,
            format!(
                "camera {:?} has no calibration: give dlt = [11 numbers] or intrinsics + pose",
                e.id
            ),
        )),
    }
}

/// Read a camera file (TOML, or JSON for `*.json`).
pub fn read_camera_file(path: &Path) -> Result<Vec<Camera>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let f: CameraFile = if is_json(path) {
        serde_json::from_str(&text).map_err(|e| bad_file(path, e.to_string()))?
    } else {
        toml::from_str(&text).map_err(|e| bad_file(path, e.to_string()))?
    };
    let mut out: Vec<Camera> = Vec::new();
    for e in &f.camera {
        if out.iter().any(|c| c.id() == e.id) {
            return Err(bad_file(path, format!("camera {:?} is given twice", e.id)));
        }
        out.push(entry_camera(path, e)?);
    }
    Ok(out)
}

/// The text of a camera file for `cameras`: each with its DLT and, equivalently, intrinsics +
/// pose (TOML, or JSON when `json`).
pub fn camera_file_text(cameras: &[Camera], json: bool) -> String {
    let f = CameraFile {
        camera: cameras
            .iter()
            .map(|c| {
                let q = UnitQuaternion::from_rotation_matrix(&c.rotation());
                let t = c.translation();
                CameraEntry {
                    id: c.id().to_string(),
                    dlt: Some(c.dlt().to_vec()),
                    sensor_range: c.sensor_range(),
                    intrinsics: Some(c.intrinsics()),
                    pose: Some(PoseEntry {
                        rotation: [q.i, q.j, q.k, q.w],
                        translation: [t.x, t.y, t.z],
                    }),
                    distortion: (!c.distortion().is_zero()).then(|| c.distortion()),
                }
            })
            .collect(),
    };
    if json {
        serde_json::to_string_pretty(&f).unwrap_or_default() + "\n"
    } else {
        toml::to_string(&f).unwrap_or_default()
    }
}

/// Write a camera file (TOML, or JSON for `*.json`).
pub fn write_camera_file(path: &Path, cameras: &[Camera]) -> Result<()> {
    std::fs::write(path, camera_file_text(cameras, is_json(path))).map_err(|e| Error::io(path, e))
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct PointsFile {
    points: BTreeMap<String, [f64; 3]>,
}

/// Read a calibration-point file: `[points]` `NAME = [x, y, z]` (m, lab frame) in TOML, or
/// `{"points": {"NAME": [x, y, z]}}` for `*.json`.
pub fn read_points_file(path: &Path) -> Result<CalibrationPoints> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let f: PointsFile = if is_json(path) {
        serde_json::from_str(&text).map_err(|e| bad_file(path, e.to_string()))?
    } else {
        toml::from_str(&text).map_err(|e| bad_file(path, e.to_string()))?
    };
    let mut pts = CalibrationPoints::default();
    for (name, p) in f.points {
        if p.iter().any(|c| !c.is_finite()) {
            return Err(bad_file(path, format!("point {name:?} is not finite")));
        }
        pts.names.push(name);
        pts.positions.push(Vector3::from(p));
    }
    Ok(pts)
}

/// Write a calibration-point file (TOML, or JSON for `*.json`).
pub fn write_points_file(path: &Path, points: &CalibrationPoints) -> Result<()> {
    let f = PointsFile {
        points: points
            .names
            .iter()
            .zip(&points.positions)
            .map(|(n, p)| (n.clone(), [p.x, p.y, p.z]))
            .collect(),
    };
    let text = if is_json(path) {
        serde_json::to_string_pretty(&f).unwrap_or_default()
    } else {
        toml::to_string(&f).unwrap_or_default()
    };
    std::fs::write(path, text).map_err(|e| Error::io(path, e))
}
