//! What the camera sees beside the known targets, as the planner's obstacles: the regions no
//! known target explains, the check of the path ahead (and the fingers' closing) against what
//! was seen after a motion was planned, and whether a failed plan may wait for it to go.

use super::{Machine, Percept, Phase, RECHECK_DT_S, REGION_ID_BASE, watches_workspace};
use crate::kinematics::HandConfig;
use crate::math::{JointVector, Vec3};
use crate::task::outcome::{Event, TaskState};
use crate::task::perceive::{SeenRegion, TargetInfo};

/// A region counts as a known target's when this share of its rectangle's grid lies within
/// the target's estimated footprint grown by [`EXPLAINED_GROW_M`].
const EXPLAINED_SHARE: f64 = 0.8;
/// See [`EXPLAINED_SHARE`], m.
const EXPLAINED_GROW_M: f64 = 0.03;
/// A region this close to a plan's target (base centres, m) or moving may be what blocks it.
const REGION_NEAR_M: f64 = 0.45;
/// A region whose rectangle moved or grew by less than this since the path ahead was checked
/// against it is not checked again, m.
const RECHECK_REGION_M: f64 = 0.01;

/// The planner's margin, m, that the path ahead keeps from what the camera sees.
const MARGIN: f64 = crate::collision::DEFAULT_MARGIN;

/// A plan that fails beside something seen but not yet recognised (an object being set down,
/// one the arm hid, a hand) is tried again after this long, s ...
pub(super) const REGION_RETRY_S: f64 = 1.0;
/// ... for at most this long; then it fails as any other plan does, s.
const MAX_REGION_WAIT_S: f64 = 12.0;

impl Machine {
    /// The known targets other than `id` and what the camera sees that none of the known
    /// targets explains (each as a box: its region's solid): the obstacles of a plan.
    ///
    /// A region the robot stands in now (the arm at `p`'s joints, its hand, what it carries) is
    /// left out: it is not solid where the robot is (the space under an arm or hand reaching
    /// over it, or the robot's own fringe), and a plan could not start in it.
    pub(super) fn obstacles(&self, id: Option<usize>, p: &Percept) -> Vec<TargetInfo> {
        let mut out: Vec<TargetInfo> = self.ledger.known.iter().filter(|k| Some(k.id) != id).cloned().collect();
        let hand = HandConfig { spread: p.hand_state.spread, proximal: p.hand_state.proximal };
        let regions = self.unexplained().map(|(k, r)| region_target(k, r));
        out.extend(regions.filter(|r| !self.robot_in(&p.q, hand, r)));
        out
    }

    /// True when the robot at `q` with the hand at `hand` (and what it carries) meets `region`.
    pub(super) fn robot_in(&self, q: &JointVector, hand: HandConfig, region: &TargetInfo) -> bool {
        self.motion.path_meets(&[*q], hand, region, self.carried.as_ref(), 0.0).is_some()
    }

    /// The regions no known target (nor the object in hand) explains, with their index.
    pub(super) fn unexplained(&self) -> impl Iterator<Item = (usize, &SeenRegion)> + '_ {
        let known: Vec<&TargetInfo> = self.ledger.known.iter().chain(self.carried.iter()).collect();
        self.regions.iter().enumerate().filter(move |(_, r)| !known.iter().any(|t| explains(t, r)))
    }

    /// True when something not yet recognised is near `near` (base frame) or moving: what may
    /// have made a plan there fail, so that waiting may help.
    pub(super) fn unrecognised_near(&self, near: Option<&Vec3>) -> bool {
        self.unexplained().any(|(_, r)| {
            let c = Vec3::new(r.footprint.centre[0], r.footprint.centre[1], 0.0);
            r.moving || near.is_none_or(|n| (n.xy() - c.xy()).norm() < REGION_NEAR_M)
        })
    }

    /// On a still frame during a watched motion: the regions not yet checked against the path
    /// ahead (new ones, or ones that moved or grew) are; one that the path meets stops it.
    pub(super) fn check_regions_ahead(&mut self, t: f64, hand: HandConfig, q: &JointVector) {
        if self.replan {
            return;
        }
        let due: Vec<(usize, SeenRegion)> = self
            .unexplained()
            .filter(|(_, r)| !self.checked.iter().any(|c| same_footprint(c, &r.footprint)))
            .map(|(k, r)| (k, *r))
            .collect();
        for (k, r) in due {
            self.checked.push(r.footprint);
            let region = region_target(k, &r);
            if self.robot_in(q, hand, &region) {
                continue; // see [`Self::obstacles`]
            }
            // a region the robot is already within the margin of (the re-planned motion starts
            // there and first escapes out of the margin) stops the motion only if the path ahead
            // would touch it: checked with the margin, the path's first sample would meet it
            // again on every still frame and the reach be stopped and re-planned without end
            let margin = if self.motion.path_meets(&[*q], hand, &region, self.carried.as_ref(), MARGIN).is_some() {
                0.0
            } else {
                MARGIN
            };
            if let Some(why) = self.path_ahead_meets(hand, &region, margin) {
                let [x, y, _] = r.footprint.centre;
                let what = format!(
                    "the path ahead meets something not yet recognised at ({x:.3}, {y:.3}) m ({why}); stopping to plan again"
                );
                let e = Event::new(t, self.state(), self.current.as_ref().map(|j| j.target.id), what);
                self.log(e);
                self.replan = true;
                return;
            }
        }
    }

    /// Where the motion under way (a reach with the final approach after it, a throw carrying
    /// the object in hand, the way home) comes within the margin of `object`, seen after it was
    /// planned; `None` when it keeps clear, or nothing is under way.
    pub(super) fn path_ahead_meets(&self, hand: HandConfig, object: &TargetInfo, margin: f64) -> Option<String> {
        let Phase::Following { follower, state, .. } = &self.phase else { return None };
        if !watches_workspace(*state) {
            return None;
        }
        let mut path = follower.remaining(RECHECK_DT_S);
        if *state == TaskState::ToGrasp
            && let Some(a) = self.current.as_ref().and_then(|j| j.approach.as_ref())
        {
            path.extend(crate::control::sampled(a.trajectory.as_ref(), RECHECK_DT_S));
        }
        let carried = if *state == TaskState::ToThrow { self.carried.as_ref() } else { None };
        if let Some(hit) = self.motion.path_meets(&path, hand, object, carried, margin) {
            return Some(hit);
        }
        // the fingers closing at the end of the approach must keep clear of it too
        match (state, self.current.as_ref(), path.last()) {
            (TaskState::ToGrasp | TaskState::Approach, Some(job), Some(end)) => {
                self.motion.closing_meets_object(end, hand, &job.target, object)
            }
            _ => None,
        }
    }

    /// True when a plan that failed may be tried again later: something not yet recognised is
    /// near `near` (or anywhere, for `None`) or moving, and the wait that began at `since`
    /// (none yet: `None`) is shorter than [`MAX_REGION_WAIT_S`] at `t`.
    pub(super) fn may_wait(&self, since: Option<f64>, t: f64, near: Option<&Vec3>) -> bool {
        since.is_none_or(|s| t - s < MAX_REGION_WAIT_S) && self.unrecognised_near(near)
    }
}

/// Region `k` as an obstacle for the planner: a box standing on the table, its solid.
fn region_target(k: usize, r: &SeenRegion) -> TargetInfo {
    let f = r.footprint;
    let c = Vec3::new(f.centre[0], f.centre[1], f.centre[2]);
    TargetInfo {
        id: REGION_ID_BASE + k,
        grasp_point: c,
        normal: Vec3::x(),
        shape: crate::math::ObjectShape::Box { size: [2.0 * f.half[0], 2.0 * f.half[1], f.height] },
        base_centre: c,
        yaw: f.yaw,
    }
}

/// [`region_target`] of a lone region, for tests.
#[cfg(test)]
pub(super) fn region_target_for_test(r: &SeenRegion) -> TargetInfo {
    region_target(0, r)
}

/// True when region `r` is target `t` as the detector saw it: its track, or
/// [`EXPLAINED_SHARE`] of its rectangle within the target's footprint grown by
/// [`EXPLAINED_GROW_M`].
fn explains(t: &TargetInfo, r: &SeenRegion) -> bool {
    if r.track == Some(t.id as u64) {
        return true;
    }
    let (c, (s, co)) = (t.base_centre, t.yaw.sin_cos());
    let half = match t.shape {
        crate::math::ObjectShape::Box { size } => [size[0] / 2.0, size[1] / 2.0],
        crate::math::ObjectShape::Cylinder { radius, .. } => [radius, radius],
    };
    let grid = r.footprint.samples(5);
    let inside = grid
        .iter()
        .filter(|p| {
            let (dx, dy) = (p[0] - c.x, p[1] - c.y);
            (co * dx + s * dy).abs() <= half[0] + EXPLAINED_GROW_M
                && (-s * dx + co * dy).abs() <= half[1] + EXPLAINED_GROW_M
        })
        .count();
    inside as f64 >= EXPLAINED_SHARE * grid.len() as f64
}

/// True when footprints `a` and `b` differ by less than [`RECHECK_REGION_M`] (centre, size,
/// height).
fn same_footprint(a: &crate::perception::Footprint, b: &crate::perception::Footprint) -> bool {
    let d = RECHECK_REGION_M;
    (a.centre[0] - b.centre[0]).abs() < d
        && (a.centre[1] - b.centre[1]).abs() < d
        && (a.half[0] - b.half[0]).abs() < d
        && (a.half[1] - b.half[1]).abs() < d
        && (a.height - b.height).abs() < d
}
