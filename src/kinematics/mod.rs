//! Forward kinematics of the rigid link model and the joint-angle decomposition.
//!
//! A joint's rotation is the child's orientation relative to the parent with the standing
//! (rest) orientation removed, expressed in the parent's (proximal) frame:
//! `R_parentᵀ·R_child = q · rest`, so `q = identity` is the standing posture.
//!
//! Joint angles are Cardan angles of `q` in the sequence **y – x′ – z″** (intrinsic):
//! `q = R_y(flexion) · R_x(adduction) · R_z(rotation)`: first about the proximal segment's y
//! (flexion axis), then about the once-rotated x (ab–adduction), then about the child's own z
//! (axial rotation) — the joint-coordinate-system order of biomechanics. Every angle is
//! right-handed about its axis (radians). In the standing frames (x forward, y left, z up)
//! that means: about y, positive moves a hanging child's far end backwards (hip extension,
//! knee flexion, ankle and MTP plantarflexion, shoulder extension, elbow extension, wrist
//! extension, trunk extension at `lumbar`/`thoracolumbar`) and tips an upward child
//! forwards (neck and head flexion); about x, positive is right-side adduction and
//! left-side abduction; about z, positive is right-side internal and left-side external
//! rotation. The adduction angle is kept in (−π/2, π/2): at ±π/2 (gimbal lock) flexion and
//! rotation are not separable and the decomposition puts all of it in flexion.

pub mod calibrate;
pub mod ik;
pub mod protocol;
pub mod stage;

use nalgebra::{Isometry3, Rotation3, Translation3, UnitQuaternion, Vector3};

use crate::model::Model;

/// Segment poses in the lab from the root's pose and each joint's rotation (index = joint
/// index; the deviation `q` from rest, see the module docs). The child's origin follows from
/// the joint centre being one point of both segments:
/// `p_child = p_parent + R_parent·in_parent − R_child·in_child`.
///
/// Joints beyond `joint_rotations.len()` are taken at rest.
pub fn forward_kinematics(
    model: &Model,
    root_pose: &Isometry3<f64>,
    joint_rotations: &[UnitQuaternion<f64>],
) -> Vec<Isometry3<f64>> {
    let mut poses = vec![*root_pose; model.segments.len()];
    // Segments are stored parents first, so one pass suffices.
    for (i, seg) in model.segments.iter().enumerate() {
        let Some(j) = seg.joint else { continue };
        let joint = &model.joints[j];
        let parent = poses[joint.parent];
        let q = joint_rotations
            .get(j)
            .copied()
            .unwrap_or_else(UnitQuaternion::identity);
        let rot = parent.rotation * q * joint.rest;
        let centre = parent.transform_point(&joint.in_parent.into()).coords;
        let origin = centre - rot * joint.in_child;
        poses[i] = Isometry3::from_parts(Translation3::from(origin), rot);
    }
    poses
}

/// Each joint's rotation from rest, `q = R_parentᵀ·R_child·restᵀ`, from segment poses.
pub fn joint_rotations(model: &Model, poses: &[Isometry3<f64>]) -> Vec<UnitQuaternion<f64>> {
    model
        .joints
        .iter()
        .map(|j| match (poses.get(j.parent), poses.get(j.child)) {
            (Some(p), Some(c)) => p.rotation.inverse() * c.rotation * j.rest.inverse(),
            _ => UnitQuaternion::identity(),
        })
        .collect()
}

/// Joint angles `[flexion, adduction, rotation]` (rad, in [`crate::model::Axis`] order) of
/// every joint, from segment poses; sequence and signs in the module docs.
pub fn joint_angles(model: &Model, poses: &[Isometry3<f64>]) -> Vec<[f64; 3]> {
    joint_rotations(model, poses)
        .iter()
        .map(angles_from_rotation)
        .collect()
}

/// `R_y(a)·R_x(b)·R_z(c)` for angles `[a, b, c]` = `[flexion, adduction, rotation]`.
pub fn rotation_from_angles(angles: [f64; 3]) -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(&Vector3::y_axis(), angles[0])
        * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), angles[1])
        * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), angles[2])
}

/// The inverse of [`rotation_from_angles`] (adduction in [−π/2, π/2]).
pub fn angles_from_rotation(q: &UnitQuaternion<f64>) -> [f64; 3] {
    let r: Rotation3<f64> = q.to_rotation_matrix();
    angles_from_matrix(r.matrix())
}

/// [`angles_from_rotation`] for a rotation matrix (no quaternion round trip: the dynamics
/// calls it per joint per frame).
pub fn angles_from_matrix(m: &nalgebra::Matrix3<f64>) -> [f64; 3] {
    // R = Ry(a)Rx(b)Rz(c) has R12 = −sin b, R02 = sin a cos b, R22 = cos a cos b,
    // R10 = cos b sin c, R11 = cos b cos c.
    let b = (-m[(1, 2)]).clamp(-1.0, 1.0).asin();
    if m[(1, 0)].hypot(m[(1, 1)]) < 1e-12 {
        // Gimbal lock (cos b = 0): only a ± c is defined; put it all in flexion.
        let a = (-m[(2, 0)]).atan2(m[(0, 0)]);
        return [a, b, 0.0];
    }
    let a = m[(0, 2)].atan2(m[(2, 2)]);
    let c = m[(1, 0)].atan2(m[(1, 1)]);
    [a, b, c]
}
