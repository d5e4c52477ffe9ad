//! Inverse dynamics (paper §2.1, Eq. 1–3): joint reaction forces, net joint torques, passive
//! and muscular torques, and the residual wrench left at the root.
//!
//! Everything is computed in the lab frame, as the paper does ("the calculation was done in
//! the absolute coordinate system"), by a recursive Newton–Euler pass from the terminal
//! segments (feet, hands, head) to the root (`model.segments[0]`, the upper trunk).
//!
//! # Sign conventions (for the README)
//!
//! * **Joint reaction force** `force`: the force the parent segment exerts on the child, lab
//!   frame, N, acting at the joint centre.
//! * **Net joint torque** `torque`: the couple the parent exerts on the child across the joint
//!   (muscles, ligaments and joint contact together), lab frame, N·m, about the joint centre.
//! * **Resolved torque** `torque_axes` `[flexion, adduction, rotation]`: the components of the
//!   net torque on the parent (proximal) segment's frame axes `y`, `x`, `z`. A positive
//!   component tends to rotate the child about the parent's `+y` / `+x` / `+z` axis, i.e. to
//!   *increase* the joint's Cardan angle of the same name (exactly so for flexion, whose Cardan
//!   axis is the parent's `y`; for adduction and rotation at small angles of the other axes).
//! * **Joint angles** `[flexion, adduction, rotation]`: the Cardan angles `y–x′–z″` of
//!   [`crate::kinematics`]: `T_parentᵀ·T_child = Ry(θf)·Rx(θa)·Rz(θr)·rest`.
//! * **Passive torque** `passive` (Eq. 1): the torque the joint's passive elements exert on the
//!   child about each parent axis, with the same sign convention (positive increases the
//!   angle, so the elastic terms resist large excursions and `−c·φ̇` damps).
//! * **Muscular torque** `muscular = net − passive`: what the muscles must make.
//! * **Residual**: the wrench the environment would have to add to the root segment for the
//!   motion and the measured external loads to be consistent — force, N, and moment about the
//!   whole-body centre of mass, N·m, both lab frame. Zero for perfect data.

mod newton_euler;
mod passive;
mod plates;

pub use newton_euler::{
    inverse_dynamics, momentum_rate, required_external_wrench, DynamicsFrame, ExternalWrench,
    JointLoad, Residual, SegmentMotion,
};
pub use passive::{cardan_rate_matrix, cardan_rate_matrix_dot, cardan_rates};
pub use plates::{
    assign_plates_to_feet, foot_segments, plate_load, PlateLoad, DEFAULT_LOAD_THRESHOLD,
};
