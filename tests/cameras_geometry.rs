//! Camera calibration and 3-D reconstruction against virtual cameras with known parameters
//! (issue 9): noise-free recovery, behaviour under sensor noise, missing and degenerate
//! input, and multiplexed (non-simultaneous) sampling.

use bodyload::cameras::{
    self, calibrate, linear_dlt, reconstruct, CalibrationOptions, CalibrationPoints, Camera,
    CameraRecording, ReconstructOptions,
};
use bodyload::synth::cameras::{
    calibration_frame, calibration_recording, observe, virtual_cameras, CameraSynthOptions,
};
use bodyload::Error;
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};

const RANGE: f64 = 1000.0;

fn volume() -> (Vector3<f64>, Vector3<f64>) {
    (Vector3::new(0.5, 0.2, 1.0), Vector3::new(1.5, 0.8, 1.0))
}

fn truth_cameras(n: usize) -> Vec<Camera> {
    let (c, h) = volume();
    virtual_cameras(n, c, h, RANGE).unwrap()
}

fn synth(n: usize, noise: f64, seed: u64) -> CameraSynthOptions {
    CameraSynthOptions {
        cameras: n,
        noise,
        seed,
        sensor_range: RANGE,
        ..Default::default()
    }
}

/// Calibrate `n` virtual cameras from a 48-point frame seen for `frames` frames with `noise`.
fn calibrated(n: usize, noise: f64, frames: usize) -> (Vec<Camera>, cameras::CalibrationReport) {
    let (c, h) = volume();
    let points = calibration_frame(c, h);
    let rec = calibration_recording(
        &truth_cameras(n),
        &points,
        frames,
        100.0,
        &synth(n, noise, 7),
    )
    .unwrap();
    calibrate(
        rec.cameras.as_ref().unwrap(),
        &points,
        &CalibrationOptions::default(),
    )
    .unwrap()
}

/// `count` points uniformly in the volume (seeded).
fn random_points(count: usize, seed: u64) -> Vec<Vector3<f64>> {
    let (c, h) = volume();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    (0..count)
        .map(|_| {
            c + Vector3::new(
                h.x * (2.0 * rng.random::<f64>() - 1.0),
                h.y * (2.0 * rng.random::<f64>() - 1.0),
                h.z * (2.0 * rng.random::<f64>() - 1.0),
            )
        })
        .collect()
}

/// Observe `points` as one frame of named markers P0… through `cams` (truth) and reconstruct
/// with `calib`; per-point 3-D errors (m), NaN where missing.
fn reconstruction_errors(
    truth: &[Camera],
    calib: &[Camera],
    points: &[Vector3<f64>],
    noise: f64,
    seed: u64,
) -> Vec<f64> {
    let names: Vec<String> = (0..points.len()).map(|i| format!("P{i}")).collect();
    let obs = observe(
        truth,
        &names,
        &[0.0],
        |_| Ok(points.to_vec()),
        &synth(truth.len(), noise, seed),
    )
    .unwrap();
    let r = reconstruct(&obs.tracks, calib, &ReconstructOptions::default()).unwrap();
    (0..points.len())
        .map(|k| match r.markers.get(0, k) {
            Some(p) => (p - points[k]).norm(),
            None => f64::NAN,
        })
        .collect()
}

fn rms(v: &[f64]) -> f64 {
    (v.iter().map(|e| e * e).sum::<f64>() / v.len() as f64).sqrt()
}

/// Noise-free cameras: the linear DLT + LM calibration recovers each camera's 11 DLT
/// parameters (relative to the largest, 1e-6), reprojects with RMS below 1e-6 of the sensor
/// range, and its 3-D residual on the known points is below 1e-6 m; reconstruction of 500
/// random points with the calibrated cameras recovers them to 1e-6 m (exact projection
/// identity: the DLT equations are linear in the point).
#[test]
fn noise_free_calibration_and_reconstruction_recover_the_truth() {
    let truth = truth_cameras(3);
    let (cams, report) = calibrated(3, 0.0, 1);
    for (c, t) in cams.iter().zip(&truth) {
        let (a, b) = (c.dlt(), t.dlt());
        let scale = b.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        let err = a
            .iter()
            .zip(&b)
            .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
            / scale;
        assert!(err < 1e-6, "camera {}: DLT relative error {err:e}", c.id());
        println!("camera {}: DLT relative error {err:.2e}", c.id());
    }
    for c in &report.cameras {
        let f = c.rms_fraction.unwrap();
        assert!(f < 1e-6, "camera {}: rms {f:e} of the range", c.camera);
        assert_eq!(c.points, 48);
    }
    assert_eq!(report.points_3d, 48);
    assert!(report.residual_3d_max < 1e-6, "{report}");
    let pts = random_points(500, 3);
    let e = reconstruction_errors(&truth, &cams, &pts, 0.0, 1);
    let max = e.iter().fold(0.0f64, |m, x| m.max(*x));
    println!("noise-free reconstruction: max 3-D error {max:.2e} m");
    assert!(max < 1e-6, "max 3-D error {max:e} m");
}

/// 0.05 % sensor noise (σ = 0.5 units of a 1000-unit sensor, per coordinate, in calibration
/// and measurement alike): over 2000 random points in a 3 × 1.6 × 2 m volume seen from
/// ~6 m, the RMS 3-D error lies in 0.2–5 mm (σ·depth/f ≈ 0.5 · 6 / 1000 m = 3 mm per ray,
/// plus the calibration's own error; measured 3.3 mm with two cameras, 2.5 mm with three)
/// and three cameras beat two (lower RMS, and lower error for most
/// points): more independent rays average the noise.
#[test]
fn noise_three_cameras_beat_two() {
    let noise = 0.0005;
    let truth3 = truth_cameras(3);
    let (cal3, rep) = calibrated(3, noise, 10);
    println!("{rep}");
    let pts = random_points(2000, 11);
    let e3 = reconstruction_errors(&truth3, &cal3, &pts, noise, 5);
    // The same first two cameras (virtual_cameras puts them at the same places for n = 2, 3)
    // with their own calibration from the same frame.
    let truth2 = truth_cameras(2);
    let (cal2, _) = calibrated(2, noise, 10);
    let e2 = reconstruction_errors(&truth2, &cal2, &pts, noise, 5);
    assert!(e2.iter().chain(&e3).all(|e| e.is_finite()));
    let (r2, r3) = (rms(&e2), rms(&e3));
    let better = e3.iter().zip(&e2).filter(|(a, b)| a < b).count();
    println!(
        "0.05 % noise: RMS 3-D error two cameras {:.3} mm, three {:.3} mm; three better for {better}/2000 points",
        r2 * 1e3,
        r3 * 1e3
    );
    for r in [r2, r3] {
        assert!((2e-4..5e-3).contains(&r), "RMS 3-D error {r} m");
    }
    assert!(r3 < r2, "three cameras {r3} m, two {r2} m");
    assert!(
        better > 1000,
        "three cameras better for {better}/2000 points"
    );
}

/// A marker seen by one camera only is missing (NaN, cameras = 1), never guessed; one seen by
/// none has cameras = 0; the others are reconstructed.
#[test]
fn one_camera_marker_is_missing() {
    let truth = truth_cameras(3);
    let pts = random_points(3, 2);
    let names: Vec<String> = vec!["A".into(), "B".into(), "C".into()];
    let mut obs = observe(
        &truth,
        &names,
        &[0.0, 0.01],
        |_| Ok(pts.clone()),
        &synth(3, 0.0, 1),
    )
    .unwrap();
    // Marker B only in camera 1; marker C in no camera.
    for (c, t) in obs.tracks.iter_mut().enumerate() {
        for f in &mut t.frames {
            f.points
                .retain(|p| !(p.point == 1 && c > 0) && p.point != 2);
        }
    }
    let r = reconstruct(&obs.tracks, &truth, &ReconstructOptions::default()).unwrap();
    for f in 0..2 {
        assert!((r.markers.get(f, 0).unwrap() - pts[0]).norm() < 1e-9);
        assert!(r.markers.get(f, 1).is_none());
        assert!(r.markers.get(f, 2).is_none());
        assert_eq!(r.cameras[f * 3..f * 3 + 3], [3, 1, 0]);
        assert!(r.residual[f * 3 + 1].is_nan());
    }
    assert_eq!(r.one_camera, 2);
}

/// A camera with observations but no calibration, coplanar calibration points, fewer than
/// six points: each is an `Error::Camera` naming the camera and the cause.
#[test]
fn missing_or_degenerate_calibration_is_an_error() {
    let truth = truth_cameras(3);
    let pts = random_points(4, 2);
    let names: Vec<String> = (0..4).map(|i| format!("P{i}")).collect();
    let obs = observe(
        &truth,
        &names,
        &[0.0],
        |_| Ok(pts.clone()),
        &synth(3, 0.0, 1),
    )
    .unwrap();
    let e = reconstruct(&obs.tracks, &truth[..2], &ReconstructOptions::default()).unwrap_err();
    assert!(
        matches!(&e, Error::Camera { camera, what } if camera == "cam3" && what.contains("no calibration")),
        "{e}"
    );

    // Coplanar: the frame's bottom layer only (z fixed).
    let (c, h) = volume();
    let frame = calibration_frame(c, h);
    let flat: Vec<usize> = (0..frame.names.len())
        .filter(|&k| frame.names[k].ends_with('0'))
        .collect();
    let world: Vec<Vector3<f64>> = flat.iter().map(|&k| frame.positions[k]).collect();
    let image: Vec<_> = world.iter().map(|p| truth[0].project(p).unwrap()).collect();
    let e = linear_dlt("cam1", &world, &image).unwrap_err();
    assert!(e.to_string().contains("coplanar"), "{e}");
    let e = linear_dlt("cam1", &frame.positions[..5], &image[..5]).unwrap_err();
    assert!(e.to_string().contains("at least 6"), "{e}");

    // Through `calibrate`: a calibration object with a flat subset only.
    let flat_pts = CalibrationPoints {
        names: flat.iter().map(|&k| frame.names[k].clone()).collect(),
        positions: world.clone(),
    };
    let rec = calibration_recording(&truth, &flat_pts, 1, 100.0, &synth(3, 0.0, 1)).unwrap();
    let e = calibrate(
        rec.cameras.as_ref().unwrap(),
        &flat_pts,
        &CalibrationOptions::default(),
    )
    .unwrap_err();
    assert!(
        matches!(e, Error::Camera { .. }) && e.to_string().contains("coplanar"),
        "{e}"
    );
    let e = calibrate(
        &CameraRecording::default(),
        &flat_pts,
        &CalibrationOptions::default(),
    )
    .unwrap_err();
    assert!(e.to_string().contains("no camera observations"), "{e}");
}

/// Multiplexed sampling (each camera and each LED at its own instant, within a 10 ms frame):
/// interpolating each camera's observations to the common instants reconstructs the closed-
/// form analytic markers within the linear-interpolation bound a·T²/8 (T = 10 ms, a the
/// largest marker acceleration; ×3 for the projection's curvature); treating the samples as
/// simultaneous instead errs by about speed × offset, far more.
#[test]
fn multiplexed_sampling_is_interpolated() {
    use bodyload::synth::{analytic_marker, MARKER_NAMES};
    let truth = truth_cameras(3);
    let names: Vec<String> = MARKER_NAMES.iter().map(|s| s.to_string()).collect();
    let rate = 100.0;
    let times: Vec<f64> = (0..200).map(|i| i as f64 / rate).collect();
    let at = |t: f64| -> Vec<Vector3<f64>> {
        (0..names.len()).map(|k| analytic_marker(k, t).0).collect()
    };
    let opts = CameraSynthOptions {
        multiplexed: true,
        ..synth(3, 0.0, 1)
    };
    let obs = observe(&truth, &names, &times, |t| Ok(at(t)), &opts).unwrap();
    let r = reconstruct(&obs.tracks, &truth, &ReconstructOptions::default()).unwrap();
    let amax = times
        .iter()
        .flat_map(|&t| (0..names.len()).map(move |k| analytic_marker(k, t).2.norm()))
        .fold(0.0f64, f64::max);
    let bound = 3.0 * amax * (1.0 / rate).powi(2) / 8.0;
    let mut worst: f64 = 0.0;
    let mut seen = 0;
    for (f, &t) in r.markers.times.iter().enumerate() {
        let truth_t = at(t);
        for (k, tk) in truth_t.iter().enumerate() {
            if let Some(p) = r.markers.get(f, k) {
                worst = worst.max((p - tk).norm());
                seen += 1;
            }
        }
    }
    println!(
        "multiplexed: worst 3-D error {worst:.2e} m, bound {bound:.2e} m, {seen} marker-instants"
    );
    assert!(seen > 180 * names.len(), "{seen}");
    assert!(worst < bound, "worst {worst} m, bound {bound} m");

    // The naive alternative: the same samples taken as simultaneous.
    let mut naive = obs.clone();
    for t in &mut naive.tracks {
        for (i, f) in t.frames.iter_mut().enumerate() {
            f.time = i as f64 / rate;
            for p in &mut f.points {
                p.dt = 0.0;
            }
        }
    }
    let rn = reconstruct(&naive.tracks, &truth, &ReconstructOptions::default()).unwrap();
    let mut worst_naive: f64 = 0.0;
    for (f, &t) in rn.markers.times.iter().enumerate() {
        let truth_t = at(t);
        for (k, tk) in truth_t.iter().enumerate() {
            if let Some(p) = rn.markers.get(f, k) {
                worst_naive = worst_naive.max((p - tk).norm());
            }
        }
    }
    println!("multiplexed taken as simultaneous: worst {worst_naive:.2e} m");
    assert!(worst_naive > 5.0 * worst, "{worst_naive} vs {worst}");
}

/// Brown distortion (k1 = −0.05, k2 = 0.01, p1 = 5e-4, p2 = −3e-4), noise-free: the linear
/// DLT cannot model it (its RMS is far above 1e-6 of the range), the refinement with
/// distortion brings the RMS below 1e-6 of the range and recovers the coefficients (to 1e-4
/// absolute), and reconstruction through the distorted cameras recovers points to 1e-6 m
/// (undistortion before the linear step, distorted projection in the refinement).
#[test]
fn distortion_is_calibrated_and_removed() {
    let d = cameras::Distortion {
        k1: -0.05,
        k2: 0.01,
        k3: 0.0,
        p1: 5e-4,
        p2: -3e-4,
    };
    let truth: Vec<Camera> = truth_cameras(3)
        .into_iter()
        .map(|c| {
            Camera::from_pinhole(
                c.id(),
                c.intrinsics(),
                c.rotation(),
                c.translation(),
                d,
                c.sensor_range(),
            )
            .unwrap()
        })
        .collect();
    let (c, h) = volume();
    let points = calibration_frame(c, h);
    let rec = calibration_recording(&truth, &points, 1, 100.0, &synth(3, 0.0, 1)).unwrap();
    let opts = CalibrationOptions {
        distortion: true,
        ..Default::default()
    };
    let (cams, report) = calibrate(rec.cameras.as_ref().unwrap(), &points, &opts).unwrap();
    println!("{report}");
    for (r, cam) in report.cameras.iter().zip(&cams) {
        assert!(r.rms_linear > 1e-3 * RANGE * 1e-2, "{r:?}");
        assert!(r.rms_fraction.unwrap() < 1e-6, "{r:?}");
        let got = cam.distortion().as_array();
        for (g, w) in got.iter().zip(d.as_array()) {
            assert!((g - w).abs() < 1e-4, "{got:?}");
        }
    }
    let pts = random_points(200, 4);
    let e = reconstruction_errors(&truth, &cams, &pts, 0.0, 1);
    let max = e.iter().fold(0.0f64, |m, x| m.max(*x));
    println!("distorted cameras: max 3-D error {max:.2e} m");
    assert!(max < 1e-6, "{max}");
}
