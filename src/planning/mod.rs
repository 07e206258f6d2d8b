//! Path planning (paper §3.2): the workspace RRT whose every extension is a gradient-projection
//! resolved-rate step ([`rrt`]), the goal region φ < ε ([`goal_region`]), a final straight
//! Cartesian approach along v, shortcut smoothing ([`path`]), time parameterisation
//! ([`timing`]), and the joint-space RRT-Connect baseline ([`rrt_connect`]) behind the same
//! interface ([`plan_grasp`], [`plan_throw`]).
//!
//! ```text
//! grasp: q_start ──tree (margin 1 cm)──▶ node with φ < ε ──straight approach along v
//!        (approach margin, fingers may touch the target)──▶ tcp on the grasp point
//! throw: q_grasp ──straight lift (object may touch its support)──▶ tree (object carried)──▶
//!        tcp at the throw point
//! ```
//! Units: metres, radians, seconds; poses in the arm's base frame.

pub mod goal_region;
pub mod path;
mod planner;
pub mod rrt;
pub mod rrt_connect;
pub mod timing;

pub use goal_region::{GraspGoal, PhiParams, phi, side_grasp};
pub use path::carry_lower_bound;
pub use planner::{
    GraspRequest, LIFT_FRACTIONS, Plan, PlanOutcome, PlanParams, PlanStats, Planner, ThrowGoal, ThrowRequest,
    Unreachable, UnreachableReason, grasp_approach_feasible, grasp_feasible, plan_escape, plan_grasp, plan_lift,
    plan_throw, plan_to_joints,
};
pub use timing::{TimingParams, Trajectory, TrajectoryPoint};

/// Errors of the planning module: broken input to a stage (not an unreachable target, which is
/// a [`PlanOutcome::Unreachable`]).
#[derive(Debug, thiserror::Error)]
pub enum PlanningError {
    /// A path given to the time parameterisation is unusable.
    #[error("time parameterisation: {message}")]
    BadPath {
        /// What is wrong.
        message: String,
    },
    /// A velocity or acceleration limit is not a finite positive number.
    #[error(
        "time parameterisation: joint {joint} has velocity limit {velocity} rad/s and acceleration limit {acceleration} rad/s²; both must be finite and > 0 (check the URDF's <limit velocity=..>)"
    )]
    BadLimits {
        /// Joint number, 1-based.
        joint: usize,
        /// The velocity limit given.
        velocity: f64,
        /// The acceleration limit given.
        acceleration: f64,
    },
}
