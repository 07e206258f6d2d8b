//! What a closed-loop run reports: events (the log), per-object outcomes, and the hooks through
//! which a scorer (kept apart from the pipeline) reads the simulator's ground truth.

use crate::math::Vec3;
use crate::sim::Sim;
use serde::{Deserialize, Serialize};

/// The stage at which an object was lost.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, PartialOrd, Ord)]
#[serde(rename_all = "snake_case")]
pub enum FailureStage {
    /// Never detected (or detected too late).
    Detection,
    /// No collision-free IK solution at the grasp pose.
    Unreachable,
    /// The planner found no path within its budget.
    Planning,
    /// The hand closed on air or lost the object while lifting.
    Grasp,
    /// The object slipped out of the hand while carried.
    Slip,
    /// Released above the bin but did not land in it.
    ThrowMiss,
    /// Time limit reached with the object still on the table.
    Timeout,
    /// The physics diverged.
    SimulationUnstable,
    /// Not attempted: the scenario marked it impossible (off the table, too big, ...).
    Skipped,
    /// The trial crashed (a bug): recorded, the batch goes on.
    Crash,
}

impl FailureStage {
    /// The stage's name as the JSON records write it (snake_case).
    pub fn as_str(&self) -> &'static str {
        match self {
            Self::Detection => "detection",
            Self::Unreachable => "unreachable",
            Self::Planning => "planning",
            Self::Grasp => "grasp",
            Self::Slip => "slip",
            Self::ThrowMiss => "throw_miss",
            Self::Timeout => "timeout",
            Self::SimulationUnstable => "simulation_unstable",
            Self::Skipped => "skipped",
            Self::Crash => "crash",
        }
    }
}

/// The state of the §4.4 state machine.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TaskState {
    /// Learning the empty table.
    Background,
    /// At the zero pose, watching.
    Idle,
    /// Moving to the pre-grasp pose.
    ToGrasp,
    /// Straight final approach onto the grasp point.
    Approach,
    /// Closing the hand.
    Closing,
    /// Lifting the object.
    Lifting,
    /// Carrying it to the throw point.
    ToThrow,
    /// Opening the hand above the bin.
    Releasing,
    /// Going back to the zero pose.
    ToZero,
}

/// What kind of grasp: from the side (the paper's) or from above, palm down.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum GraspKind {
    /// Approach across the object, pitched down by the tilt.
    Side,
    /// Approach straight down onto its top.
    Top,
}

impl GraspKind {
    /// The name a trial line writes.
    pub fn as_str(&self) -> &'static str {
        match self {
            GraspKind::Side => "side",
            GraspKind::Top => "top",
        }
    }
}

/// Which face of the estimated shape a grasp takes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GraspFace {
    /// A box's end face the detector chose (the paper's left side).
    End,
    /// A box's other end face.
    FarEnd,
    /// One of a box's long faces.
    Long,
    /// A cylinder's side.
    Round,
    /// The top.
    Top,
}

impl GraspFace {
    /// The name a trial line writes.
    pub fn as_str(&self) -> &'static str {
        match self {
            GraspFace::End => "end",
            GraspFace::FarEnd => "far_end",
            GraspFace::Long => "long",
            GraspFace::Round => "round",
            GraspFace::Top => "top",
        }
    }
}

/// The grasp a plan took, as a trial records it, with how many candidates were tried.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GraspChoice {
    /// Side or top.
    pub kind: GraspKind,
    /// The face taken.
    pub face: GraspFace,
    /// See `GraspCandidate::azimuth_deg` (task::grasps).
    pub azimuth_deg: f64,
    /// See `GraspCandidate::tilt_deg`.
    pub tilt_deg: f64,
    /// Candidates planned for before this one was taken, it included.
    pub candidates_tried: usize,
}

/// One event of the run log.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Event {
    /// Simulated time, s.
    pub t: f64,
    /// State entered or in.
    pub state: TaskState,
    /// Detector target id the event is about.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub target: Option<usize>,
    /// What happened.
    pub what: String,
    /// Estimated grasp point (base frame, m), on detection and grasp events.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub grasp_point: Option<[f64; 3]>,
    /// Planning time, ms (wall clock), on plan events.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub planning_ms: Option<f64>,
    /// The planner whose tree found the motion (`workspace` or `joint`), on plan events.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub planner: Option<String>,
    /// The grasp a reach was planned for, on grasp plan events.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub grasp: Option<GraspChoice>,
    /// Why each grasp candidate was not taken, on the event of a reach that was planned after
    /// rejections or could not be planned.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub rejected: Vec<String>,
    /// Scorer annotations (ground truth comparisons), filled by the observer.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub detection_error_m: Option<f64>,
    /// tcp error at the grasp or throw point, m (scorer).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tcp_error_m: Option<f64>,
    /// Scenario object the scorer matched the target to.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub object: Option<String>,
}

impl Event {
    /// A plain event.
    pub fn new(t: f64, state: TaskState, target: Option<usize>, what: impl Into<String>) -> Self {
        Self {
            t,
            state,
            target,
            what: what.into(),
            grasp_point: None,
            planning_ms: None,
            planner: None,
            grasp: None,
            rejected: Vec::new(),
            detection_error_m: None,
            tcp_error_m: None,
            object: None,
        }
    }
}

/// The kind of event the observer is told about.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Milestone {
    /// A target became stable and was queued, with its grasp point estimate.
    Detected {
        /// Target id.
        target: usize,
        /// Estimated grasp point.
        grasp_point: Vec3,
    },
    /// The reach to a target's pre-grasp pose begins.
    StartReach {
        /// Target id.
        target: usize,
    },
    /// The final straight approach onto a target begins.
    StartApproach {
        /// Target id.
        target: usize,
        /// The commanded grasp point.
        grasp_point: Vec3,
    },
    /// The hand reached the grasp point and starts closing.
    AtGraspPoint {
        /// Target id.
        target: usize,
        /// The commanded grasp point.
        grasp_point: Vec3,
    },
    /// The hand reached the throw point and opens.
    AtThrowPoint {
        /// Target id.
        target: usize,
        /// The commanded throw point.
        throw_point: Vec3,
    },
}

/// A scorer watching the run: reads ground truth, never feeds anything back to the pipeline.
pub trait Observer {
    /// Called once, after the scene is built and before the first step.
    fn on_start(&mut self, sim: &Sim);
    /// Called after every physics step.
    fn on_step(&mut self, sim: &Sim);
    /// Called at milestones; returns annotations for the event log.
    fn on_milestone(&mut self, sim: &Sim, m: &Milestone, event: &mut Event);
}

/// An observer that scores nothing.
#[derive(Debug, Default)]
pub struct NoObserver;

impl Observer for NoObserver {
    fn on_start(&mut self, _sim: &Sim) {}
    fn on_step(&mut self, _sim: &Sim) {}
    fn on_milestone(&mut self, _sim: &Sim, _m: &Milestone, _event: &mut Event) {}
}

/// Wall time of a run by stage, s.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct StageProfile {
    /// Physics stepping.
    pub physics_s: f64,
    /// Depth rendering.
    pub render_s: f64,
    /// Kinect noise model.
    pub noise_s: f64,
    /// Detection (including masks).
    pub detect_s: f64,
    /// Planning.
    pub plan_s: f64,
    /// RGB frames for people (GIF).
    pub gif_s: f64,
    /// Everything else (control, logging, scoring).
    pub other_s: f64,
    /// Depth frames taken.
    #[serde(default)]
    pub depth_frames: u64,
    /// Of them, the ones drawn (the others were the last frame again: nothing in view moved).
    #[serde(default)]
    pub depth_frames_drawn: u64,
    /// With [`crate::task::RunOptions::verify_frames`]: the frames checked against a fresh
    /// whole render.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub depth_frames_verified: Option<FrameCheck>,
    /// Where the physics time went, by MuJoCo's stage timers (absent in records from before).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub physics_stages: Option<crate::sim::PhysicsStages>,
}

/// Depth frames checked against a fresh whole render of the same state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct FrameCheck {
    /// Frames checked (every frame of the run).
    pub checked: u64,
    /// Of them, frames that were the last frame again (not drawn).
    pub reused: u64,
    /// Of them, frames that differed from the fresh render in any bit of the pixels read.
    pub mismatched: u64,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stage_names_are_the_json_names() {
        use FailureStage::*;
        for s in [Detection, Unreachable, Planning, Grasp, Slip, ThrowMiss, Timeout, SimulationUnstable, Skipped, Crash]
        {
            assert_eq!(serde_json::to_value(s).expect("json"), serde_json::Value::from(s.as_str()));
        }
    }
}
