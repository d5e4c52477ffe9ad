//! Force-plate geometry and wrench formulas shared by the importers.
//!
//! Conventions (C3D User Guide, FORCE_PLATFORM group):
//! * `CORNERS` are numbered by the quadrants of the plate's own x–y plane: 1 = (+x, +y),
//!   2 = (−x, +y), 3 = (−x, −y), 4 = (+x, −y). So the plate x axis runs from corner 2 to 1
//!   (and 3 to 4), y from corner 4 to 1 (and 3 to 2), z = x × y — for the usual corner order
//!   of a floor plate that is *downwards*, as AMTI and Kistler define it.
//! * `ORIGIN` (types 2 and 4) is the vector from the sensor origin (where the moments are
//!   measured) to the centre of the top surface, in the plate frame; with z down its z is
//!   negative. Several writers (Vicon among them, e.g. gait-pig.c3d) store the opposite sign;
//!   the importer negates an ORIGIN that would put the sensor origin above the top surface.
//! * Type 3 (Kistler): `ORIGIN = (a, b, az0)`, the sensor offsets from the plate centre along
//!   x and y and the (negative, z down) height of the top surface above the sensor plane;
//!   sensors 1–4 sit at (+a, +b), (−a, +b), (−a, −b), (+a, −b).

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};

use crate::recording::PlateGeometry;

/// Centre of the top surface and rotation plate → lab from the four corners (lab frame, C3D
/// order). `None` when the corners are degenerate (coincident or collinear).
pub fn frame_from_corners(c: &[Vector3<f64>; 4]) -> Option<(Vector3<f64>, Rotation3<f64>)> {
    let centre = (c[0] + c[1] + c[2] + c[3]) / 4.0;
    // Average the two parallel edges of each axis, so a slightly skewed plate still gives the
    // best-fit axes.
    let x = (c[0] - c[1]) + (c[3] - c[2]);
    let y_raw = (c[0] - c[3]) + (c[1] - c[2]);
    let z = x.cross(&y_raw);
    if x.norm() < 1e-9 || z.norm() < 1e-12 {
        return None;
    }
    let x = x.normalize();
    let z = z.normalize();
    let y = z.cross(&x);
    let m = Matrix3::from_columns(&[x, y, z]);
    Some((centre, Rotation3::from_matrix_unchecked(m)))
}

/// Kistler (C3D type 3) wrench from its eight channels
/// `[fx12, fx34, fy14, fy23, fz1, fz2, fz3, fz4]` (N): the force on the plate and its moment
/// about the centre of the sensor plane (N·m), plate frame; `a`, `b` in m.
///
/// With sensor i at (xᵢ, yᵢ, 0): Mx = Σ yᵢ fzᵢ, My = −Σ xᵢ fzᵢ, Mz = Σ (xᵢ fyᵢ − yᵢ fxᵢ), which
/// gives Kistler's published formulas below.
pub fn kistler_wrench(ch: &[f64; 8], a: f64, b: f64) -> (Vector3<f64>, Vector3<f64>) {
    let [fx12, fx34, fy14, fy23, fz1, fz2, fz3, fz4] = *ch;
    let f = Vector3::new(fx12 + fx34, fy14 + fy23, fz1 + fz2 + fz3 + fz4);
    let m = Vector3::new(
        b * (fz1 + fz2 - fz3 - fz4),
        a * (-fz1 + fz2 + fz3 - fz4),
        b * (-fx12 + fx34) + a * (fy14 - fy23),
    );
    (f, m)
}

/// Geometry of a *virtual plate*: the frame of the lab at the lab origin (so a force set given
/// as force, point and free torque in the lab becomes a wrench about the origin,
/// M = p × F + T), with a horizontal rectangle at height `height` spanning `[min, max]` of the
/// loaded points in x and y, widened by `margin` (m). Corners follow the C3D quadrant order in
/// the lab x–y plane; they only serve display and foot assignment.
pub fn virtual_plate(
    id: &str,
    min: Vector3<f64>,
    max: Vector3<f64>,
    height: f64,
    margin: f64,
) -> PlateGeometry {
    let (x0, x1) = (min.x - margin, max.x + margin);
    let (y0, y1) = (min.y - margin, max.y + margin);
    PlateGeometry {
        plate: id.to_string(),
        origin: Vector3::zeros(),
        rotation: UnitQuaternion::identity(),
        corners: [
            Vector3::new(x1, y1, height),
            Vector3::new(x0, y1, height),
            Vector3::new(x0, y0, height),
            Vector3::new(x1, y0, height),
        ],
        segment: None,
    }
}

/// Centre of pressure on the horizontal plane `z = height` (lab) and free moment about the
/// vertical, from a lab-frame wrench about `origin`: solves M = (p − origin) × F + (0, 0, Tz)
/// for p. `None` when |Fz| ≤ `min_fz` (no load: the point is undefined).
pub fn cop_on_plane(
    origin: Vector3<f64>,
    force: Vector3<f64>,
    moment: Vector3<f64>,
    height: f64,
    min_fz: f64,
) -> Option<(Vector3<f64>, f64)> {
    if force.z.is_nan() || force.z.abs() <= min_fz {
        return None;
    }
    let rz = height - origin.z;
    let rx = (rz * force.x - moment.y) / force.z;
    let ry = (rz * force.y + moment.x) / force.z;
    let r = Vector3::new(rx, ry, rz);
    let tz = moment.z - r.cross(&force).z;
    Some((origin + r, tz))
}

#[cfg(test)]
mod tests {
    use super::*;

    // Identity: corners in the standard C3D order of a plate lying flat, seen from above with
    // lab x to corner 1's side — the plate frame is x along lab x, z down (so y = −lab y).
    // Exact arithmetic, tolerance 1e-12.
    #[test]
    fn corners_give_z_down_frame() {
        let c = [
            Vector3::new(0.3, -0.2, 0.0),
            Vector3::new(-0.3, -0.2, 0.0),
            Vector3::new(-0.3, 0.2, 0.0),
            Vector3::new(0.3, 0.2, 0.0),
        ];
        let (centre, r) = frame_from_corners(&c).unwrap();
        assert!(centre.norm() < 1e-12);
        let m = r.matrix();
        assert!((m.column(0) - Vector3::x()).norm() < 1e-12);
        assert!((m.column(1) + Vector3::y()).norm() < 1e-12);
        assert!((m.column(2) + Vector3::z()).norm() < 1e-12);
        assert!((m.determinant() - 1.0).abs() < 1e-12);
    }

    // Closed form: a single vertical load W on sensor 1 at (a, b) gives Mx = b W, My = −a W,
    // and its centre of pressure (sensor plane) is (a, b). Tolerance 1e-12.
    #[test]
    fn kistler_point_load_on_one_sensor() {
        let (a, b, w) = (0.12, 0.2, 700.0);
        let (f, m) = kistler_wrench(&[0.0, 0.0, 0.0, 0.0, w, 0.0, 0.0, 0.0], a, b);
        assert!((f - Vector3::new(0.0, 0.0, w)).norm() < 1e-12);
        assert!((m - Vector3::new(b * w, -a * w, 0.0)).norm() < 1e-12);
        let (p, tz) = cop_on_plane(Vector3::zeros(), f, m, 0.0, 1.0).unwrap();
        assert!((p - Vector3::new(a, b, 0.0)).norm() < 1e-12 && tz.abs() < 1e-12);
    }

    // Round trip: a wrench built from a chosen point, force and free moment about an offset
    // origin recovers that point and free moment; below the threshold it gives None.
    #[test]
    fn cop_inverts_moment_construction() {
        let o = Vector3::new(0.1, -0.3, -0.04);
        let p = Vector3::new(0.25, 0.05, 0.0);
        let f = Vector3::new(30.0, -12.0, 650.0);
        let t = 4.5;
        let m = (p - o).cross(&f) + Vector3::new(0.0, 0.0, t);
        let (q, tz) = cop_on_plane(o, f, m, 0.0, 1.0).unwrap();
        assert!((q - p).norm() < 1e-12, "{q} vs {p}");
        assert!((tz - t).abs() < 1e-12);
        assert!(cop_on_plane(o, Vector3::new(1.0, 0.0, 0.5), m, 0.0, 1.0).is_none());
    }
}
