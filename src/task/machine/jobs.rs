//! The machine's book-keeping: a target's job (its plans and waits) and the ledger of the
//! objects it has been told of.

use crate::math::Vec3;
use crate::task::motion::PlannedMotion;
use crate::task::perceive::TargetInfo;

pub(super) struct Job {
    pub(super) target: TargetInfo,
    pub(super) attempts: usize,
    pub(super) approach: Option<PlannedMotion>,
    /// The grasp point the current plan ends at (the detector's, or the side of an upright
    /// cylinder turned about its axis); `None` before a plan.
    pub(super) grasp_point: Option<Vec3>,
    /// Times this target was put back in the queue because a neighbour blocked every grasp.
    pub(super) deferred: usize,
    /// Not planned again before this time (a wait for something not yet recognised), s.
    pub(super) retry_at: f64,
    /// When the first wait for something not yet recognised began, s.
    pub(super) waiting_since: Option<f64>,
}

impl Job {
    pub(super) fn new(target: TargetInfo, attempts: usize) -> Self {
        Self {
            target,
            attempts,
            approach: None,
            grasp_point: None,
            deferred: 0,
            retry_at: f64::NEG_INFINITY,
            waiting_since: None,
        }
    }

    /// The grasp point the hand is sent to.
    pub(super) fn commanded(&self) -> Vec3 {
        self.grasp_point.unwrap_or(self.target.grasp_point)
    }
}

/// What the machine knows of the objects it has been told of.
#[derive(Default)]
pub(super) struct Ledger {
    /// The targets standing on the table: the obstacles of every plan.
    pub(super) known: Vec<TargetInfo>,
    /// Where a grasp failed once, by base centre, and how many attempts were made.
    pub(super) failed_grasps: Vec<(Vec3, usize)>,
    /// Where a target was given up after its second failed grasp.
    pub(super) given_up: Vec<Vec3>,
    /// Objects queued, in hand or given up, by their base centre (dropped when thrown).
    pub(super) handled: Vec<(Vec3, usize)>,
}
