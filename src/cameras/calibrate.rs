//! Calibration from a recording of a calibration object with known 3-D points.
//!
//! 1. Linear DLT per camera: the homogeneous system `A p = 0` (two rows per point) solved by
//!    SVD after Hartley normalisation of the 3-D and 2-D points (Hartley 1997, "In defense of
//!    the eight-point algorithm"; Hartley & Zisserman §4.4), then denormalised.
//! 2. Levenberg–Marquardt refinement of all cameras together (intrinsics, pose and, when
//!    asked, Brown distortion) minimising the sum of squared reprojection errors over every
//!    observation of every calibration point. With known object points the normal matrix is
//!    block-diagonal per camera; it is solved as one system all the same, so a later wand
//!    calibration (unknown points shared by cameras) fits the same solver.
//! 3. Report: per camera RMS and worst reprojection error (sensor units, and as a fraction of
//!    the sensor range when known), and the 3-D residual of the known points triangulated
//!    from the calibrated cameras.

use nalgebra::{DMatrix, DVector, Matrix3, Matrix4, Rotation3, Vector2, Vector3};
use serde::Serialize;

use super::above;
use super::model::{camera_error, dlt_matrix, Camera, Distortion, Intrinsics};
use super::reconstruct::triangulate;
use super::{CameraRecording, ReconstructOptions};
use crate::{Error, Result};

/// The known 3-D points of a calibration object, m, lab frame.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CalibrationPoints {
    /// Point names (matching the observation point names).
    pub names: Vec<String>,
    /// Positions, m, lab frame.
    pub positions: Vec<Vector3<f64>>,
}

/// Options of [`calibrate`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CalibrationOptions {
    /// Also estimate Brown distortion (k1, k2, k3, p1, p2) in the refinement.
    pub distortion: bool,
    /// Largest number of Levenberg–Marquardt iterations.
    pub max_iterations: usize,
}

impl Default for CalibrationOptions {
    fn default() -> Self {
        CalibrationOptions {
            distortion: false,
            max_iterations: 100,
        }
    }
}

/// One camera's calibration quality.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CameraReport {
    /// Camera id.
    pub camera: String,
    /// Distinct calibration points it saw.
    pub points: usize,
    /// Observations used (points × frames).
    pub observations: usize,
    /// RMS reprojection error of the linear DLT, sensor units.
    pub rms_linear: f64,
    /// RMS reprojection error after refinement, sensor units.
    pub rms: f64,
    /// Largest reprojection error after refinement, sensor units.
    pub worst: f64,
    /// The point of the largest error.
    pub worst_point: String,
    /// RMS / sensor range (the larger extent), when the range is known.
    pub rms_fraction: Option<f64>,
}

/// The calibration's quality.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CalibrationReport {
    /// Per camera.
    pub cameras: Vec<CameraReport>,
    /// Levenberg–Marquardt iterations.
    pub iterations: usize,
    /// Known points triangulated from the calibrated cameras (those seen by ≥ 2).
    pub points_3d: usize,
    /// RMS distance of triangulated to known points, m.
    pub residual_3d_rms: f64,
    /// Largest distance, m.
    pub residual_3d_max: f64,
    /// The point of the largest distance.
    pub residual_3d_worst_point: String,
}

impl std::fmt::Display for CalibrationReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "{:<10} {:>6} {:>6} {:>12} {:>12} {:>12}  worst point",
            "camera", "points", "obs", "rms linear", "rms", "worst"
        )?;
        for c in &self.cameras {
            write!(
                f,
                "{:<10} {:>6} {:>6} {:>12.4e} {:>12.4e} {:>12.4e}  {}",
                c.camera, c.points, c.observations, c.rms_linear, c.rms, c.worst, c.worst_point
            )?;
            if let Some(x) = c.rms_fraction {
                write!(f, "  (rms {x:.3e} of the sensor range)")?;
            }
            writeln!(f)?;
        }
        writeln!(
            f,
            "3-D residual on {} known points: rms {:.4e} m, max {:.4e} m ({}); {} LM iterations",
            self.points_3d,
            self.residual_3d_rms,
            self.residual_3d_max,
            self.residual_3d_worst_point,
            self.iterations
        )
    }
}

/// Linear DLT of one camera from ≥ 6 non-coplanar known points and their sensor coordinates:
/// Hartley-normalised homogeneous system solved by SVD. Errors (naming `camera`) for fewer
/// than 6 points, coplanar or collinear points (the DLT's 11 parameters are then not
/// determined), or a rank-deficient system.
pub fn linear_dlt(
    camera: &str,
    world: &[Vector3<f64>],
    image: &[Vector2<f64>],
) -> Result<[f64; 11]> {
    let n = world.len().min(image.len());
    if n < 6 {
        return Err(camera_error(
            camera,
            &format!(
                "{n} calibration points seen; the 11-parameter DLT needs at least 6 \
                 non-coplanar points (use more points of the calibration object)"
            ),
        ));
    }
    // Coplanarity: the smallest principal spread of the points relative to the largest.
    let c3 = world.iter().sum::<Vector3<f64>>() / n as f64;
    let mut cov = Matrix3::zeros();
    for w in world {
        let d = w - c3;
        cov += d * d.transpose();
    }
    let ev = cov.symmetric_eigenvalues();
    let (lo, hi) = (ev.min(), ev.max());
    if !above(lo, 1e-10 * hi) {
        return Err(camera_error(
            camera,
            "the calibration points are coplanar (or collinear); the DLT needs points that \
             span 3-D space — use a 3-D calibration frame or several wand positions",
        ));
    }
    // Hartley normalisation: centroid at 0, mean distance √3 (3-D) and √2 (2-D).
    let s3 = 3f64.sqrt() / (world.iter().map(|w| (w - c3).norm()).sum::<f64>() / n as f64);
    let c2 = image.iter().sum::<Vector2<f64>>() / n as f64;
    let mean2 = image.iter().map(|u| (u - c2).norm()).sum::<f64>() / n as f64;
    if !above(mean2, 0.0) {
        return Err(camera_error(
            camera,
            "all calibration points are seen at the same sensor position",
        ));
    }
    let s2 = 2f64.sqrt() / mean2;
    let mut a = DMatrix::<f64>::zeros(2 * n, 12);
    for i in 0..n {
        let x = (world[i] - c3) * s3;
        let u = (image[i] - c2) * s2;
        let xh = [x.x, x.y, x.z, 1.0];
        for j in 0..4 {
            a[(2 * i, j)] = xh[j];
            a[(2 * i, 8 + j)] = -u.x * xh[j];
            a[(2 * i + 1, 4 + j)] = xh[j];
            a[(2 * i + 1, 8 + j)] = -u.y * xh[j];
        }
    }
    // The null vector of A: the right singular vector of the smallest singular value.
    let svd = a.svd(false, true);
    let v_t = svd
        .v_t
        .ok_or_else(|| camera_error(camera, "the SVD of the DLT system failed"))?;
    let sv = &svd.singular_values;
    let (imin, _) = sv
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))
        .unwrap_or((0, &0.0));
    let mut sorted: Vec<f64> = sv.iter().copied().collect();
    sorted.sort_by(f64::total_cmp);
    if sorted.len() < 12 || !above(sorted[1], 1e-10 * sorted[11]) {
        return Err(camera_error(
            camera,
            "the DLT system is rank-deficient (points in a degenerate configuration)",
        ));
    }
    let pn = nalgebra::Matrix3x4::from_fn(|i, j| v_t[(imin, 4 * i + j)]);
    // Denormalise: P = T2⁻¹ P̃ T3.
    let t3 = Matrix4::new(
        s3,
        0.0,
        0.0,
        -s3 * c3.x,
        0.0,
        s3,
        0.0,
        -s3 * c3.y,
        0.0,
        0.0,
        s3,
        -s3 * c3.z,
        0.0,
        0.0,
        0.0,
        1.0,
    );
    let t2_inv = Matrix3::new(1.0 / s2, 0.0, c2.x, 0.0, 1.0 / s2, c2.y, 0.0, 0.0, 1.0);
    let pm = t2_inv * pn * t3;
    let p34 = pm[(2, 3)];
    if !above(p34.abs(), 1e-12 * pm.norm()) {
        return Err(camera_error(
            camera,
            "the lab origin lies in this camera's principal plane, so the DLT (L12 = 1) cannot \
             express it; move the lab origin into the capture volume",
        ));
    }
    let pm = pm / p34;
    let mut l = [0.0; 11];
    for (i, d) in l.iter_mut().enumerate() {
        *d = pm[(i / 4, i % 4)];
    }
    Ok(l)
}

/// One camera's calibration data: (point index, observation) pairs.
struct CamData {
    id: String,
    obs: Vec<(usize, Vector2<f64>)>,
    range: Option<[f64; 2]>,
}

/// Calibrate every camera of `rec` that observed the known `points`: linear DLT, then joint
/// Levenberg–Marquardt refinement. Observation points whose names are not in `points` are
/// ignored. Every frame's observations are used (a static object seen over several frames
/// averages the noise). Errors name the camera: fewer than 6 known points seen, coplanar
/// points, no observations at all.
pub fn calibrate(
    rec: &CameraRecording,
    points: &CalibrationPoints,
    opts: &CalibrationOptions,
) -> Result<(Vec<Camera>, CalibrationReport)> {
    if rec.tracks.is_empty() {
        return Err(Error::BadOption(
            "calibration: the recording has no camera observations (bodyload.CameraObservation \
             channels)"
                .into(),
        ));
    }
    let mut data = Vec::new();
    let mut cameras = Vec::new();
    let mut linear_rms = Vec::new();
    for track in &rec.tracks {
        let map: Vec<Option<usize>> = track
            .names
            .iter()
            .map(|n| points.names.iter().position(|p| p == n))
            .collect();
        let mut obs = Vec::new();
        for f in &track.frames {
            for p in &f.points {
                if let Some(Some(k)) = map.get(p.point) {
                    obs.push((*k, p.uv));
                }
            }
        }
        // Linear DLT on the mean observation of each distinct point.
        let mut sum: Vec<(Vector2<f64>, usize)> = vec![(Vector2::zeros(), 0); points.names.len()];
        for (k, uv) in &obs {
            sum[*k].0 += uv;
            sum[*k].1 += 1;
        }
        let (world, image): (Vec<_>, Vec<_>) = sum
            .iter()
            .enumerate()
            .filter(|(_, (_, c))| *c > 0)
            .map(|(k, (s, c))| (points.positions[k], s / *c as f64))
            .unzip();
        let range = rec.sensor_range(&track.camera);
        let l = linear_dlt(&track.camera, &world, &image)?;
        let cam = Camera::from_dlt(&track.camera, l, Distortion::default(), range)?;
        linear_rms.push(rms_of(&cam, &obs, points).0);
        cameras.push(cam);
        data.push(CamData {
            id: track.camera.clone(),
            obs,
            range,
        });
    }
    let (cameras, iterations) = refine_cameras(&cameras, &data, points, opts)?;

    // Report.
    let mut reports = Vec::new();
    for ((cam, d), lin) in cameras.iter().zip(&data).zip(&linear_rms) {
        let (rms, worst, wk) = rms_of(cam, &d.obs, points);
        let distinct = {
            let mut v: Vec<usize> = d.obs.iter().map(|o| o.0).collect();
            v.sort_unstable();
            v.dedup();
            v.len()
        };
        reports.push(CameraReport {
            camera: d.id.clone(),
            points: distinct,
            observations: d.obs.len(),
            rms_linear: *lin,
            rms,
            worst,
            worst_point: wk.map(|k| points.names[k].clone()).unwrap_or_default(),
            rms_fraction: d.range.map(|r| rms / r[0].max(r[1])),
        });
    }
    // 3-D residual: triangulate each known point from the mean observation per camera.
    let mut sq = 0.0;
    let mut n3 = 0;
    let (mut max3, mut worst3) = (0.0, String::new());
    let ropts = ReconstructOptions::default();
    for (k, name) in points.names.iter().enumerate() {
        let mut cams = Vec::new();
        let mut uvs = Vec::new();
        for (cam, d) in cameras.iter().zip(&data) {
            let seen: Vec<Vector2<f64>> = d.obs.iter().filter(|o| o.0 == k).map(|o| o.1).collect();
            if !seen.is_empty() {
                cams.push(cam);
                uvs.push(seen.iter().sum::<Vector2<f64>>() / seen.len() as f64);
            }
        }
        if let Some(t) = triangulate(&cams, &uvs, &ropts) {
            let e = (t.position - points.positions[k]).norm();
            sq += e * e;
            n3 += 1;
            if e >= max3 {
                max3 = e;
                worst3 = name.clone();
            }
        }
    }
    let report = CalibrationReport {
        cameras: reports,
        iterations,
        points_3d: n3,
        residual_3d_rms: if n3 > 0 {
            (sq / n3 as f64).sqrt()
        } else {
            f64::NAN
        },
        residual_3d_max: max3,
        residual_3d_worst_point: worst3,
    };
    Ok((cameras, report))
}

/// RMS and largest reprojection error of a camera over its observations, and the worst
/// point's index.
fn rms_of(
    cam: &Camera,
    obs: &[(usize, Vector2<f64>)],
    points: &CalibrationPoints,
) -> (f64, f64, Option<usize>) {
    let mut sq = 0.0;
    let (mut worst, mut wk) = (0.0, None);
    for (k, uv) in obs {
        let e = match cam.project(&points.positions[*k]) {
            Some(p) => (p - uv).norm(),
            None => f64::INFINITY,
        };
        sq += e * e;
        if e >= worst {
            worst = e;
            wk = Some(*k);
        }
    }
    ((sq / obs.len().max(1) as f64).sqrt(), worst, wk)
}

/// Parameters per camera in the refinement: fx, fy, skew, cx, cy, rotation increment (3,
/// rad, R = exp(δ)·R₀), translation (3, m), then Brown k1, k2, k3, p1, p2 when estimated.
fn n_params(opts: &CalibrationOptions) -> usize {
    if opts.distortion {
        16
    } else {
        11
    }
}

fn camera_from_params(base: &Camera, x: &[f64], distortion: bool) -> Result<Camera> {
    let k = Intrinsics {
        fx: x[0],
        fy: x[1],
        skew: x[2],
        cx: x[3],
        cy: x[4],
    };
    let r = Rotation3::new(Vector3::new(x[5], x[6], x[7])) * base.rotation();
    let t = Vector3::new(x[8], x[9], x[10]);
    let d = if distortion {
        Distortion::from_array([x[11], x[12], x[13], x[14], x[15]])
    } else {
        Distortion::default()
    };
    Camera::from_pinhole(base.id(), k, r, t, d, base.sensor_range())
}

fn params_of(cam: &Camera, distortion: bool) -> Vec<f64> {
    let k = cam.intrinsics();
    let t = cam.translation();
    let mut v = vec![k.fx, k.fy, k.skew, k.cx, k.cy, 0.0, 0.0, 0.0, t.x, t.y, t.z];
    if distortion {
        v.extend(cam.distortion().as_array());
    }
    v
}

/// Residuals of all cameras: (predicted − observed) u and v per observation. A point behind
/// a camera gets a large residual (the sensor range, or 1e6) so that LM steps away from it.
fn residuals(
    bases: &[Camera],
    data: &[CamData],
    points: &CalibrationPoints,
    x: &[f64],
    opts: &CalibrationOptions,
    out: &mut Vec<f64>,
) -> Result<()> {
    out.clear();
    let np = n_params(opts);
    for (c, (base, d)) in bases.iter().zip(data).enumerate() {
        let cam = camera_from_params(base, &x[c * np..(c + 1) * np], opts.distortion)?;
        let big = d.range.map(|r| r[0].max(r[1])).unwrap_or(1e6);
        for (k, uv) in &d.obs {
            match cam.project(&points.positions[*k]) {
                Some(p) => {
                    out.push(p.x - uv.x);
                    out.push(p.y - uv.y);
                }
                None => {
                    out.push(big);
                    out.push(big);
                }
            }
        }
    }
    Ok(())
}

/// Levenberg–Marquardt (Marquardt's diagonal scaling) over all cameras' parameters, with a
/// central-difference Jacobian. Returns the refined cameras and the iterations taken.
fn refine_cameras(
    initial: &[Camera],
    data: &[CamData],
    points: &CalibrationPoints,
    opts: &CalibrationOptions,
) -> Result<(Vec<Camera>, usize)> {
    let np = n_params(opts);
    let mut x: Vec<f64> = initial
        .iter()
        .flat_map(|c| params_of(c, opts.distortion))
        .collect();
    let n = x.len();
    let mut r = Vec::new();
    residuals(initial, data, points, &x, opts, &mut r)?;
    let mut cost: f64 = r.iter().map(|v| v * v).sum();
    let mut lambda = 1e-3;
    let mut iterations = 0;
    let (mut rp, mut rm) = (Vec::new(), Vec::new());
    let m = r.len();
    while iterations < opts.max_iterations && cost > 0.0 {
        iterations += 1;
        // Jacobian, column by column; a parameter moves only its own camera's residuals, but
        // the whole vector is evaluated (cheap at calibration sizes).
        let mut jac = DMatrix::<f64>::zeros(m, n);
        for j in 0..n {
            let h = 1e-6 * x[j].abs().max(1e-2);
            let mut xp = x.clone();
            xp[j] += h;
            residuals(initial, data, points, &xp, opts, &mut rp)?;
            xp[j] -= 2.0 * h;
            residuals(initial, data, points, &xp, opts, &mut rm)?;
            for i in 0..m {
                jac[(i, j)] = (rp[i] - rm[i]) / (2.0 * h);
            }
        }
        let rv = DVector::from_column_slice(&r);
        let a = jac.transpose() * &jac;
        let g = jac.transpose() * rv;
        let mut accepted = false;
        while lambda < 1e16 {
            let mut damped = a.clone();
            for j in 0..n {
                damped[(j, j)] += lambda * a[(j, j)].max(1e-12);
            }
            let Some(step) = damped.cholesky().map(|c| c.solve(&(-&g))) else {
                lambda *= 10.0;
                continue;
            };
            let xn: Vec<f64> = x.iter().zip(step.iter()).map(|(a, b)| a + b).collect();
            let mut rn = Vec::new();
            if residuals(initial, data, points, &xn, opts, &mut rn).is_err() {
                lambda *= 10.0;
                continue;
            }
            let cn: f64 = rn.iter().map(|v| v * v).sum();
            if cn < cost {
                let small = cost - cn <= 1e-15 * cost
                    || step.norm() <= 1e-14 * x.iter().map(|v| v * v).sum::<f64>().sqrt();
                x = xn;
                r = rn;
                cost = cn;
                lambda = (lambda / 10.0).max(1e-12);
                accepted = true;
                if small {
                    lambda = f64::INFINITY; // converged: leave both loops
                }
                break;
            }
            lambda *= 10.0;
        }
        if !accepted || !lambda.is_finite() {
            break;
        }
    }
    let cams = initial
        .iter()
        .enumerate()
        .map(|(c, base)| camera_from_params(base, &x[c * np..(c + 1) * np], opts.distortion))
        .collect::<Result<Vec<_>>>()?;
    Ok((cams, iterations))
}

/// The DLT matrix of a camera, for comparisons in tests and reports.
pub fn dlt_of(cam: &Camera) -> nalgebra::Matrix3x4<f64> {
    dlt_matrix(&cam.dlt())
}
