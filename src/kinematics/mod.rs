//! Kinematics of the 7-joint arm (paper §3.1), read from its URDF.
//!
//! - [`model`]: the immutable [`ArmModel`] (the only place `urdf_rs` is used);
//! - [`fk`](mod@fk): forward kinematics of every joint frame and the `tcp`;
//! - [`jacobian`](mod@jacobian): the geometric 6×7 Jacobian, analytic;
//! - [`joint_limits`]: the joint-limit objective H(q) of the paper and its gradient;
//! - [`ik`]: gradient-projection IK (eq. 5): resolved-rate steps and full solves.
//!
//! Units: metres, radians. Frames: the URDF root (`arm_base`) is the base frame.

pub mod fk;
pub mod ik;
pub mod jacobian;
pub mod joint_limits;
pub mod model;

pub use fk::{ChainFrames, ChainState, chain_state, fk, fk_frames, fk_matrix};
pub use ik::{
    IkOutcome, IkParams, IkTarget, Posture, StepMode, StepOutcome, StepParams, nullspace_projection, solve,
    step_towards, step_towards_posture, target_error, twins,
};
pub use jacobian::{Jacobian, jacobian, jacobian_of_state};
pub use joint_limits::{
    clamp_to_limits, limit_distance, limit_gradient, limit_objective, mid_range, near_limit, wrap_into_limits,
};
pub use model::{ArmJoint, ArmModel, HandConfig, KinematicsError, LinkShape, ShapeKind, TreeJoint, TreeJointKind};
