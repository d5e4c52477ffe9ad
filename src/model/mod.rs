//! The immutable body model: segments, joints and passive elements, built from data (the
//! embedded standard model, or a user's file) for a subject and a variant.
//!
//! Frames (paper §2.2): each segment's frame has its origin at the segment's distal joint,
//! z along the long axis towards the proximal joint, y the joint's flexion axis, x = y × z.
//! The tree is rooted at the upper trunk, as the paper's recursion ends there (§2.1).
//!
//! This file fixes the types that the other stages rely on; building a [`Model`] from data
//! lives beside it.

use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use serde::Serialize;

/// Standard gravity, m/s².
pub const STANDARD_GRAVITY: f64 = 9.80665;

/// A rigid-body model of one subject, in one variant. Immutable once built.
#[derive(Debug, Clone, Serialize)]
pub struct Model {
    /// The variant's name (`whole-body`, `gait`, `rowing`, or a user's list).
    pub variant: String,
    /// Segments, parents before children; index 0 is the root.
    pub segments: Vec<Segment>,
    /// Joints, one per non-root segment, in the order of their child segments.
    pub joints: Vec<Joint>,
    /// Gravity in the lab frame, m/s² (default (0, 0, −9.80665)).
    pub gravity: Vector3<f64>,
    /// Hex SHA-256 of the model data and the variant, recorded in every output.
    pub data_hash: String,
}

/// One rigid segment.
#[derive(Debug, Clone, Serialize)]
pub struct Segment {
    /// Name, e.g. `thigh_r`.
    pub name: String,
    /// Parent segment index; `None` for the root.
    pub parent: Option<usize>,
    /// Index into [`Model::joints`] of the joint to the parent; `None` for the root.
    pub joint: Option<usize>,
    /// Mass, kg.
    pub mass: f64,
    /// Centre of mass in the segment frame, m.
    pub com: Vector3<f64>,
    /// Inertia tensor about the centre of mass, in the segment frame, kg·m².
    pub inertia: Matrix3<f64>,
    /// Segment length (distal to proximal joint), m: the normalisation length of muscle and
    /// marker points (Table 2).
    pub length: f64,
    /// The standard-model segments this one stands for (itself first; more after merging).
    pub merged: Vec<String>,
}

/// A ball joint between a parent and a child segment.
#[derive(Debug, Clone, Serialize)]
pub struct Joint {
    /// Name, e.g. `knee_r`.
    pub name: String,
    /// Parent segment index.
    pub parent: usize,
    /// Child segment index.
    pub child: usize,
    /// Joint centre in the parent's frame, m.
    pub in_parent: Vector3<f64>,
    /// Joint centre in the child's frame, m.
    pub in_child: Vector3<f64>,
    /// Orientation of the child frame relative to the parent frame in the standing posture
    /// (rotation child → parent). Joint angles are measured from it.
    pub rest: UnitQuaternion<f64>,
    /// Which rotational degrees of freedom are free, in the order of [`Axis`].
    pub free: [bool; 3],
    /// Passive element per axis (Eq. 1, Table 1), in the order of [`Axis`].
    pub passive: [Option<PassiveElement>; 3],
}

/// The three anatomical axes of a joint, resolved in the proximal (parent) segment's frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Axis {
    /// About y: flexion–extension.
    Flexion = 0,
    /// About x: ab–adduction.
    Adduction = 1,
    /// About z: axial rotation.
    Rotation = 2,
}

impl Axis {
    /// All three, in index order.
    pub const ALL: [Axis; 3] = [Axis::Flexion, Axis::Adduction, Axis::Rotation];
    /// Name used in channel fields.
    pub fn name(self) -> &'static str {
        match self {
            Axis::Flexion => "flexion",
            Axis::Adduction => "adduction",
            Axis::Rotation => "rotation",
        }
    }
}

/// Passive resistive torque about one joint axis (Eq. 1):
/// `n_p = k1·exp(−k2(φ − k3)) − k4·exp(−k5(k6 − φ)) − c·φ̇`,
/// with `φ = sign·θ + offset` mapping the model's joint angle θ (rad) onto the angle
/// convention of the coefficients' source.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PassiveElement {
    pub k1: f64,
    pub k2: f64,
    pub k3: f64,
    pub k4: f64,
    pub k5: f64,
    pub k6: f64,
    pub c: f64,
    pub sign: f64,
    pub offset: f64,
}
