//! Camera models: the 11-parameter direct linear transformation (DLT, Abdel-Aziz & Karara
//! 1971) with optional Brown lens distortion, and its exact equivalent as intrinsics + pose.
//!
//! DLT: a lab point `X = (x, y, z)` (m) is seen at sensor coordinates
//! `u = (L1 x + L2 y + L3 z + L4) / w`, `v = (L5 x + L6 y + L7 z + L8) / w`,
//! `w = L9 x + L10 y + L11 z + 1` — the 3×4 projection matrix `P` with `P[2][3] = 1`.
//!
//! Pinhole: `P = λ K [R | t]` with `K = [[fx, s, cx], [0, fy, cy], [0, 0, 1]]` (sensor units),
//! `R` the rotation lab → camera, `t` the lab origin in camera coordinates (m). Both forms
//! have 11 degrees of freedom; [`Camera::from_dlt`] decomposes one into the other (RQ), and
//! [`Camera::from_pinhole`] composes. Distortion (Brown–Conrady: radial k1, k2, k3, tangential
//! p1, p2) acts on the normalised camera coordinates `(X_c/Z_c, Y_c/Z_c)` before `K`, so it is
//! defined through the pinhole form also when the camera is given as a DLT.

use nalgebra::{Matrix3, Matrix3x4, Rotation3, Vector2, Vector3};
use serde::{Deserialize, Serialize};

use super::above;
use crate::{Error, Result};

/// Brown–Conrady lens distortion on normalised camera coordinates (dimensionless).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Distortion {
    /// Radial r² coefficient.
    #[serde(default)]
    pub k1: f64,
    /// Radial r⁴ coefficient.
    #[serde(default)]
    pub k2: f64,
    /// Radial r⁶ coefficient.
    #[serde(default)]
    pub k3: f64,
    /// Tangential (decentring) coefficient p1.
    #[serde(default)]
    pub p1: f64,
    /// Tangential (decentring) coefficient p2.
    #[serde(default)]
    pub p2: f64,
}

impl Distortion {
    /// True when every coefficient is zero (the camera is a pure DLT).
    pub fn is_zero(&self) -> bool {
        self.as_array().iter().all(|c| *c == 0.0)
    }
    /// `[k1, k2, k3, p1, p2]`.
    pub fn as_array(&self) -> [f64; 5] {
        [self.k1, self.k2, self.k3, self.p1, self.p2]
    }
    /// From `[k1, k2, k3, p1, p2]`.
    pub fn from_array(a: [f64; 5]) -> Self {
        Distortion {
            k1: a[0],
            k2: a[1],
            k3: a[2],
            p1: a[3],
            p2: a[4],
        }
    }
    /// Distorted normalised coordinates of the ideal ones `x` (Brown–Conrady).
    pub fn apply(&self, x: Vector2<f64>) -> Vector2<f64> {
        let r2 = x.norm_squared();
        let radial = 1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3));
        Vector2::new(
            x.x * radial + 2.0 * self.p1 * x.x * x.y + self.p2 * (r2 + 2.0 * x.x * x.x),
            x.y * radial + self.p1 * (r2 + 2.0 * x.y * x.y) + 2.0 * self.p2 * x.x * x.y,
        )
    }
    /// Ideal normalised coordinates of distorted ones, by fixed-point iteration (converges
    /// for the moderate distortion of measurement lenses; 30 steps reach 1e-15 for |k1 r²|
    /// below ~0.1).
    pub fn remove(&self, xd: Vector2<f64>) -> Vector2<f64> {
        let mut x = xd;
        for _ in 0..30 {
            let r2 = x.norm_squared();
            let radial = 1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3));
            let dx = 2.0 * self.p1 * x.x * x.y + self.p2 * (r2 + 2.0 * x.x * x.x);
            let dy = self.p1 * (r2 + 2.0 * x.y * x.y) + 2.0 * self.p2 * x.x * x.y;
            x = Vector2::new((xd.x - dx) / radial, (xd.y - dy) / radial);
        }
        x
    }
}

/// Camera intrinsics in sensor units: focal lengths, skew and principal point.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Intrinsics {
    /// Focal length along u, sensor units.
    pub fx: f64,
    /// Focal length along v, sensor units.
    pub fy: f64,
    /// Skew (zero for rectangular sensor axes), sensor units.
    #[serde(default)]
    pub skew: f64,
    /// Principal point u, sensor units.
    pub cx: f64,
    /// Principal point v, sensor units.
    pub cy: f64,
}

impl Intrinsics {
    /// The calibration matrix `K`.
    pub fn matrix(&self) -> Matrix3<f64> {
        Matrix3::new(
            self.fx, self.skew, self.cx, 0.0, self.fy, self.cy, 0.0, 0.0, 1.0,
        )
    }
}

/// One calibrated camera: the DLT and its pinhole decomposition, the distortion, the extent
/// of its sensor. Built only by [`Camera::from_dlt`] / [`Camera::from_pinhole`], which check
/// that the projection is a real camera (full-rank, finite).
#[derive(Debug, Clone, PartialEq)]
pub struct Camera {
    id: String,
    dlt: [f64; 11],
    intrinsics: Intrinsics,
    rotation: Rotation3<f64>,
    translation: Vector3<f64>,
    distortion: Distortion,
    sensor_range: Option<[f64; 2]>,
}

impl Camera {
    /// A camera from its 11 DLT parameters (`L1…L11`, `L12 = 1`), decomposed into intrinsics
    /// and pose by an RQ factorisation of the left 3×3 block. Errors if the parameters are
    /// not finite or the 3×3 block is singular (not a central projection).
    pub fn from_dlt(
        id: &str,
        dlt: [f64; 11],
        distortion: Distortion,
        sensor_range: Option<[f64; 2]>,
    ) -> Result<Camera> {
        if dlt.iter().any(|c| !c.is_finite()) {
            return Err(camera_error(id, "a DLT parameter is not a finite number"));
        }
        let p = dlt_matrix(&dlt);
        let m = p.fixed_view::<3, 3>(0, 0).into_owned();
        let det = m.determinant();
        let scale = m.norm().powi(3);
        if !above(det.abs(), 1e-12 * scale) {
            return Err(camera_error(
                id,
                "the DLT's 3×3 block is singular (its determinant is ~0): these parameters are \
                 not a camera; recalibrate",
            ));
        }
        // M = λ K R with det K > 0, det R = +1, so sign(λ) = sign(det M).
        let sign = det.signum();
        let (k, r) = rq3(&(m * sign));
        let lambda = k[(2, 2)];
        let k = k / lambda;
        let t = k.try_inverse().unwrap_or_else(Matrix3::identity) * p.column(3) * (sign / lambda);
        let intrinsics = Intrinsics {
            fx: k[(0, 0)],
            fy: k[(1, 1)],
            skew: k[(0, 1)],
            cx: k[(0, 2)],
            cy: k[(1, 2)],
        };
        Camera::checked(Camera {
            id: id.to_string(),
            dlt,
            intrinsics,
            rotation: Rotation3::from_matrix_unchecked(r),
            translation: t,
            distortion,
            sensor_range,
        })
    }

    /// A camera from intrinsics and pose: `rotation` lab → camera, `translation` the lab
    /// origin in camera coordinates (m). Errors if the lab origin lies in the camera's
    /// principal plane (`t_z = 0`: the DLT normalisation `L12 = 1` cannot hold) or a value
    /// is not finite.
    pub fn from_pinhole(
        id: &str,
        intrinsics: Intrinsics,
        rotation: Rotation3<f64>,
        translation: Vector3<f64>,
        distortion: Distortion,
        sensor_range: Option<[f64; 2]>,
    ) -> Result<Camera> {
        let k = intrinsics.matrix();
        if !above(intrinsics.fx.abs(), 0.0) || !above(intrinsics.fy.abs(), 0.0) {
            return Err(camera_error(id, "a focal length is zero"));
        }
        let mut rt = Matrix3x4::zeros();
        rt.fixed_view_mut::<3, 3>(0, 0).copy_from(rotation.matrix());
        rt.set_column(3, &translation);
        let p = k * rt;
        let p34 = p[(2, 3)];
        if !above(p34.abs(), 1e-9 * p.norm()) {
            return Err(camera_error(
                id,
                "the lab origin lies in the camera's principal plane, so the DLT (L12 = 1) \
                 cannot express it; move the lab origin into the capture volume",
            ));
        }
        let p = p / p34;
        let mut dlt = [0.0; 11];
        for (i, d) in dlt.iter_mut().enumerate() {
            *d = p[(i / 4, i % 4)];
        }
        Camera::checked(Camera {
            id: id.to_string(),
            dlt,
            intrinsics,
            rotation,
            translation,
            distortion,
            sensor_range,
        })
    }

    fn checked(c: Camera) -> Result<Camera> {
        let finite = c.dlt.iter().all(|v| v.is_finite())
            && c.rotation.matrix().iter().all(|v| v.is_finite())
            && c.translation.iter().all(|v| v.is_finite())
            && c.distortion.as_array().iter().all(|v| v.is_finite())
            && [c.intrinsics.fx, c.intrinsics.fy, c.intrinsics.skew]
                .iter()
                .chain(&[c.intrinsics.cx, c.intrinsics.cy])
                .all(|v| v.is_finite());
        if !finite {
            return Err(camera_error(&c.id, "a camera parameter is not finite"));
        }
        if let Some(r) = c.sensor_range {
            if !(r[0].is_finite() && r[1].is_finite() && above(r[0], 0.0) && above(r[1], 0.0)) {
                return Err(camera_error(
                    &c.id,
                    "sensor_range must be two positive numbers (the extent of u and v)",
                ));
            }
        }
        Ok(c)
    }

    /// Camera id.
    pub fn id(&self) -> &str {
        &self.id
    }
    /// The 11 DLT parameters `L1…L11`.
    pub fn dlt(&self) -> [f64; 11] {
        self.dlt
    }
    /// Intrinsics (sensor units).
    pub fn intrinsics(&self) -> Intrinsics {
        self.intrinsics
    }
    /// Rotation lab → camera.
    pub fn rotation(&self) -> Rotation3<f64> {
        self.rotation
    }
    /// The lab origin in camera coordinates, m.
    pub fn translation(&self) -> Vector3<f64> {
        self.translation
    }
    /// The camera centre in the lab, m (`−Rᵀ t`).
    pub fn centre(&self) -> Vector3<f64> {
        -(self.rotation.inverse() * self.translation)
    }
    /// Lens distortion.
    pub fn distortion(&self) -> Distortion {
        self.distortion
    }
    /// Extent of the sensor's u and v, sensor units, when known.
    pub fn sensor_range(&self) -> Option<[f64; 2]> {
        self.sensor_range
    }
    /// The same camera with another id.
    pub fn with_id(mut self, id: &str) -> Camera {
        self.id = id.to_string();
        self
    }
    /// The same camera with a sensor range.
    pub fn with_sensor_range(mut self, r: Option<[f64; 2]>) -> Camera {
        self.sensor_range = r;
        self
    }

    /// Depth of a lab point along the optical axis, m (positive in front of the camera).
    pub fn depth(&self, x: &Vector3<f64>) -> f64 {
        (self.rotation * x + self.translation).z
    }

    /// Sensor coordinates of a lab point (m), with distortion; `None` behind the camera.
    pub fn project(&self, x: &Vector3<f64>) -> Option<Vector2<f64>> {
        if self.distortion.is_zero() {
            let l = &self.dlt;
            let w = l[8] * x.x + l[9] * x.y + l[10] * x.z + 1.0;
            // Same sign as the depth (w = λ·depth, sign λ fixed by the decomposition).
            if self.depth(x) <= 0.0 || w == 0.0 {
                return None;
            }
            return Some(Vector2::new(
                (l[0] * x.x + l[1] * x.y + l[2] * x.z + l[3]) / w,
                (l[4] * x.x + l[5] * x.y + l[6] * x.z + l[7]) / w,
            ));
        }
        let xc = self.rotation * x + self.translation;
        if xc.z <= 0.0 {
            return None;
        }
        let xd = self
            .distortion
            .apply(Vector2::new(xc.x / xc.z, xc.y / xc.z));
        Some(self.to_sensor(xd))
    }

    fn to_sensor(&self, x: Vector2<f64>) -> Vector2<f64> {
        let k = &self.intrinsics;
        Vector2::new(k.fx * x.x + k.skew * x.y + k.cx, k.fy * x.y + k.cy)
    }

    /// The sensor point the ideal (undistorted) DLT would have given for an observed one:
    /// the identity without distortion.
    pub fn undistort(&self, uv: &Vector2<f64>) -> Vector2<f64> {
        if self.distortion.is_zero() {
            return *uv;
        }
        let k = &self.intrinsics;
        let y = (uv.y - k.cy) / k.fy;
        let x = (uv.x - k.cx - k.skew * y) / k.fx;
        self.to_sensor(self.distortion.remove(Vector2::new(x, y)))
    }

    /// The 3×4 projection matrix `P` (with `P[2][3] = 1`).
    pub fn matrix(&self) -> Matrix3x4<f64> {
        dlt_matrix(&self.dlt)
    }
}

/// The 3×4 matrix of 11 DLT parameters (`L12 = 1`).
pub fn dlt_matrix(l: &[f64; 11]) -> Matrix3x4<f64> {
    Matrix3x4::new(
        l[0], l[1], l[2], l[3], l[4], l[5], l[6], l[7], l[8], l[9], l[10], 1.0,
    )
}

/// RQ factorisation of a 3×3 matrix with det > 0: `M = K R`, `K` upper triangular with a
/// positive diagonal, `R` a rotation.
fn rq3(m: &Matrix3<f64>) -> (Matrix3<f64>, Matrix3<f64>) {
    // Reverse the rows (flip F), QR of (F M)ᵀ, and reverse back.
    let f = Matrix3::new(0.0, 0.0, 1.0, 0.0, 1.0, 0.0, 1.0, 0.0, 0.0);
    let qr = (f * m).transpose().qr();
    let (q, r) = (qr.q(), qr.r());
    let mut k = f * r.transpose() * f;
    let mut rot = f * q.transpose();
    // Make K's diagonal positive: K D, D R with D = diag(±1).
    for i in 0..3 {
        if k[(i, i)] < 0.0 {
            k.column_mut(i).neg_mut();
            rot.row_mut(i).neg_mut();
        }
    }
    (k, rot)
}

pub(crate) fn camera_error(id: &str, what: &str) -> Error {
    Error::Camera {
        camera: id.to_string(),
        what: what.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pinhole() -> Camera {
        let r = Rotation3::from_euler_angles(0.3, -1.2, 0.4);
        Camera::from_pinhole(
            "c",
            Intrinsics {
                fx: 1200.0,
                fy: 1180.0,
                skew: 0.5,
                cx: 510.0,
                cy: 490.0,
            },
            r,
            Vector3::new(0.2, -0.3, 4.5),
            Distortion::default(),
            Some([1000.0, 1000.0]),
        )
        .unwrap()
    }

    /// Round trip pinhole → DLT → pinhole recovers intrinsics and pose to 1e-9 (relative),
    /// and both forms project a point identically (to 1e-9 sensor units): the two forms are
    /// the same 11-parameter camera.
    #[test]
    fn dlt_and_pinhole_round_trip() {
        let c = pinhole();
        let d = Camera::from_dlt("c", c.dlt(), Distortion::default(), None).unwrap();
        let (a, b) = (c.intrinsics(), d.intrinsics());
        for (x, y) in [(a.fx, b.fx), (a.fy, b.fy), (a.skew, b.skew), (a.cx, b.cx)] {
            assert!((x - y).abs() < 1e-9 * x.abs().max(1.0), "{x} vs {y}");
        }
        assert!((c.rotation().matrix() - d.rotation().matrix()).norm() < 1e-12);
        assert!((c.translation() - d.translation()).norm() < 1e-12);
        let x = Vector3::new(0.3, 0.1, 1.2);
        let (p, q) = (c.project(&x).unwrap(), d.project(&x).unwrap());
        assert!((p - q).norm() < 1e-9);
        // A point behind the camera is not seen.
        let behind = c.centre() * 2.0 - x;
        assert!(c.depth(&behind) < 0.0 && c.project(&behind).is_none());
    }

    /// Undistortion inverts distortion (fixed point) to 1e-9 sensor units for Brown
    /// coefficients typical of measurement lenses.
    #[test]
    fn distortion_round_trip() {
        let c = pinhole();
        let d = Distortion {
            k1: -0.08,
            k2: 0.01,
            k3: 0.0,
            p1: 1e-3,
            p2: -5e-4,
        };
        let cd = Camera::from_pinhole("c", c.intrinsics(), c.rotation(), c.translation(), d, None)
            .unwrap();
        let x = Vector3::new(0.5, -0.4, 0.9);
        let ideal = c.project(&x).unwrap();
        let seen = cd.project(&x).unwrap();
        assert!(
            (ideal - seen).norm() > 0.1,
            "distortion must move the point"
        );
        assert!((cd.undistort(&seen) - ideal).norm() < 1e-9);
    }

    /// A singular DLT (zero left block) is refused with a camera error.
    #[test]
    fn singular_dlt_is_an_error() {
        let e = Camera::from_dlt("bad", [0.0; 11], Distortion::default(), None).unwrap_err();
        assert!(e.to_string().contains("bad") && e.to_string().contains("singular"));
    }
}
