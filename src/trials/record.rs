//! One JSON line per finished trial.

use crate::task::FailureStage;
use serde::{Deserialize, Serialize};

/// The scored outcome of one object of a trial.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObjectRecord {
    /// Object name.
    pub name: String,
    /// `box` or `cylinder`.
    pub kind: String,
    /// Table pose where it was set down: x, y (m), yaw (deg).
    pub x: f64,
    /// See `x`.
    pub y: f64,
    /// See `x`.
    pub yaw_deg: f64,
    /// In the bin at the end.
    pub in_bin: bool,
    /// Where it failed (null on success).
    pub failure_stage: Option<FailureStage>,
    /// Why, in words.
    #[serde(default)]
    pub reason: Option<String>,
    /// Grasp-point detection error, m.
    #[serde(default)]
    pub detection_error_m: Option<f64>,
    /// tcp error at the grasp point, m.
    #[serde(default)]
    pub tcp_error_grasp_m: Option<f64>,
    /// tcp error at the throw point, m.
    #[serde(default)]
    pub tcp_error_throw_m: Option<f64>,
    /// How far the object's centre moved in the hand (in the tcp's frame) from when the hand
    /// first carried it 1 cm clear of the table to the throw point, m: the grasp's slip and
    /// creep through the lift and carry (scorer).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub carry_slip_m: Option<f64>,
    /// How far the object's centre moved in the hand (in the tcp's frame) from the grasp point
    /// (before closing) to when the hand first carried it 1 cm clear of the table, m: how far
    /// closing and lifting moved it from where the planner holds it (scorer).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lift_shift_m: Option<f64>,
    /// Planning times, ms (wall clock).
    #[serde(default)]
    pub planning_ms: Vec<f64>,
    /// The planner whose tree found each of the object's planned motions (the reach, then the
    /// throw; a reach again after a failed grasp), `workspace` or `joint`: the closed loop plans
    /// with the paper's workspace tree and, when that finds nothing, with the joint-space one.
    #[serde(default)]
    pub planners: Vec<String>,
    /// The grasp each reach was planned for (side or top, the face, its azimuth and tilt, and
    /// how many candidates were planned for before it).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub grasps: Vec<crate::task::GraspChoice>,
    /// For an object not in the bin: why each grasp candidate of its last planned reach was not
    /// taken (IK, collision with what, the approach, the closing, the lift).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub rejected: Vec<String>,
    /// For an object not in the bin: the first thing in its history that made it fail (the
    /// scorer's reading of the run: a knock, a slip, or the stage's own reason).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cause: Option<Cause>,
}

/// Why an object failed, as the scorer reads the run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Cause {
    /// The kind, for counting.
    pub kind: CauseKind,
    /// In words, with the time and what was being done.
    pub what: String,
}

/// The kinds of [`Cause`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CauseKind {
    /// The robot touched it and moved it (more than [`super::scoring::MOVED_M`]) before it failed.
    Knocked,
    /// It moved after it was seen standing still, with nothing of the robot touching it (the
    /// person setting down another object against it, or it rolled or tipped).
    Moved,
    /// Lifted, then lost from the hand before the throw point.
    Slipped,
    /// Released above the bin but not in it.
    ThrowMissed,
    /// Never seen as a stable target.
    NotDetected,
    /// No grasp candidate could be reached or kept clear (the stage `unreachable`).
    NoGrasp,
    /// No path was found (the stage `planning`).
    NoPath,
    /// The hand closed on air or lost it in the lift.
    GraspFailed,
    /// Still on the table when the run ended.
    Timeout,
    /// The physics diverged.
    Unstable,
}

impl CauseKind {
    /// The name as the records write it.
    pub fn as_str(&self) -> &'static str {
        match self {
            Self::Knocked => "knocked",
            Self::Moved => "moved",
            Self::Slipped => "slipped",
            Self::ThrowMissed => "throw_missed",
            Self::NotDetected => "not_detected",
            Self::NoGrasp => "no_grasp",
            Self::NoPath => "no_path",
            Self::GraspFailed => "grasp_failed",
            Self::Timeout => "timeout",
            Self::Unstable => "unstable",
        }
    }
}

/// One trial.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialRecord {
    /// Index in the batch.
    pub trial: u64,
    /// The trial's own seed (replay with `trials --replay SEED`).
    pub seed: u64,
    /// Every object in the bin at the end.
    pub success: bool,
    /// First failing stage over the objects (null on success).
    pub failure_stage: Option<FailureStage>,
    /// Per object.
    pub objects: Vec<ObjectRecord>,
    /// Contacts of the arm or hand with the table, bin or other objects (MuJoCo's contacts).
    pub unexpected_contacts: usize,
    /// The unexpected contacts by pair (robot part class x what it touched), with the time of
    /// the first episode and the number of episodes.
    #[serde(default)]
    pub contacts: Vec<UnexpectedContact>,
    /// Simulated time, s.
    pub sim_time_s: f64,
    /// Wall time, s.
    pub wall_time_s: f64,
    /// Wall time by stage, s.
    #[serde(default)]
    pub profile: crate::task::StageProfile,
    /// Unix time the trial started and finished, s (throughput of merged shards).
    #[serde(default)]
    pub started_unix_s: f64,
    /// See `started_unix_s`.
    #[serde(default)]
    pub finished_unix_s: f64,
    /// A crash message, if the trial crashed.
    #[serde(default)]
    pub error: Option<String>,
}

impl TrialRecord {
    /// A record of trial `trial` with seed `seed`, no objects and no contacts, 1 s simulated
    /// in 0.1 s (for tests).
    #[cfg(test)]
    pub(crate) fn blank(trial: u64, seed: u64, success: bool) -> Self {
        Self {
            trial,
            seed,
            success,
            failure_stage: None,
            objects: vec![],
            unexpected_contacts: 0,
            contacts: vec![],
            sim_time_s: 1.0,
            wall_time_s: 0.1,
            profile: Default::default(),
            started_unix_s: 0.0,
            finished_unix_s: 0.0,
            error: None,
        }
    }

    /// The line with wall-clock fields blanked: what must repeat for the same seed.
    pub fn outcome_line(&self) -> String {
        let mut r = self.clone();
        r.wall_time_s = 0.0;
        r.profile = Default::default();
        r.started_unix_s = 0.0;
        r.finished_unix_s = 0.0;
        for o in &mut r.objects {
            o.planning_ms.clear();
        }
        serde_json::to_string(&r).unwrap_or_default()
    }
}

/// A contact the pipeline should never have made: one robot part class against one other
/// thing, with when it first happened and how many separate episodes it had.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct UnexpectedContact {
    /// Simulated time of the first episode, s.
    pub t: f64,
    /// Robot geom class.
    pub robot: String,
    /// What it touched.
    pub other: String,
    /// Episodes (a contact that starts again after a step without it is a new episode).
    #[serde(default)]
    pub episodes: usize,
    /// What was touched.
    #[serde(default)]
    pub touched: Touched,
    /// For an object: the most it was moved by these episodes (from where it stood when an
    /// episode began to where it was up to [`super::scoring::SETTLE_S`] after it ended), m.
    #[serde(default)]
    pub moved_m: f64,
}

/// What an unexpected contact touched.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Touched {
    /// The object being grasped, where the hand may not touch it yet (before the final
    /// approach) or with the arm.
    Target,
    /// Any other object: a neighbour, one being set down, one not yet seen.
    Neighbour,
    /// The table.
    Table,
    /// The bin.
    Bin,
    /// The floor or the arm's pedestal.
    #[default]
    Other,
}

impl Touched {
    /// The name as the records write it.
    pub fn as_str(&self) -> &'static str {
        match self {
            Self::Target => "target",
            Self::Neighbour => "neighbour",
            Self::Table => "table",
            Self::Bin => "bin",
            Self::Other => "other",
        }
    }
}
