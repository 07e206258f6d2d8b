//! Control (paper §4): following time-parameterised joint trajectories with the arm's position
//! servos, and the BarrettHand's grasp control (open, close until the fingers stall on the
//! object, hold, release). The grasp holds the object by contact friction alone.

pub mod hand;
pub mod trajectory;

pub use hand::{GraspParams, HandController, HandPhase};
pub use trajectory::{Follower, JointTrajectory, TrackingStats, sampled};
