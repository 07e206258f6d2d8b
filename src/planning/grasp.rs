//! The grasp (the paper's Fig. 9, first problem): start → goal region φ < ε → straight approach
//! along v onto the grasp point, with the feasibility checks of a grasp that plan nothing.
//! Poses in the arm's base frame; metres, radians.
//!
//! Margins: tree and shortcut edges keep `margin` (1 cm) from everything; the final approach
//! segment, and edges that end within `approach_zone` of the pre-grasp point (where the hand has
//! to be as low as the grasp: the palm's lower edge is ~1 cm above the table for the jar), keep
//! `approach_margin` (4 mm) instead, and only there may the fingers touch the target object.

use super::assemble::{FoundPath, Leg, finish};
use super::attempt::{Attempt, Checks, GoalConfig, IkGoal, TreePath, WorkspaceGoal, Zone, ik_solutions};
use super::cartesian::{SegmentFailure, cartesian_partial, cartesian_segment};
use super::goal_region::{GraspGoal, phi};
use super::outcome::{Failures, Infeasible, PlanOutcome, UnreachableReason};
use super::preamble::{Clock, GoalInputs, check_inputs, valid_start};
use super::{PlanParams, Planner};
use crate::collision::{CheckConfig, CollisionWorld, ObstacleId};
use crate::kinematics::fk;
use crate::math::{JointVector, Pose, Rot};
use rand::Rng;
use std::time::Instant;

/// Plan to a side grasp.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GraspRequest {
    /// Start configuration (the zero pose or the last throw pose), rad.
    pub start: JointVector,
    /// Grasp point, approach direction and feature point.
    pub goal: GraspGoal,
    /// The object being grasped (its fingers-only touch allowance), when it is an obstacle.
    pub target: Option<ObstacleId>,
}

/// A collision-free IK solution of a grasp pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GraspSolution {
    /// Which grasp orientation: the index into [`GraspGoal::orientations`].
    pub orientation: usize,
    /// The joint angles, rad.
    pub q: JointVector,
}

/// Checks of a grasp: the problem's (tree, and the zone around the pre-grasp point), and the
/// final approach's.
struct GraspChecks {
    checks: Checks,
    approach: CheckConfig,
}

/// Tree: margin, open hand; zone and approach: approach margin, and the approach lets the
/// fingers touch the target. The zone lies around the pre-grasp point `standoff` back from the
/// grasp.
fn grasp_checks(p: &PlanParams, goal: &GraspGoal, target: Option<ObstacleId>, standoff: f64) -> GraspChecks {
    let tree = CheckConfig::new(p.open_hand).with_margin(p.margin);
    let zone = tree.with_margin(p.approach_margin);
    let mut approach = zone;
    approach.grasp_target = target;
    let center = goal.pre_grasp_point(standoff);
    GraspChecks { checks: Checks { tree, zone: Some(Zone { center, radius: p.approach_zone, check: zone }) }, approach }
}

/// The separate feasibility check of a grasp: does the grasp pose (either roll) admit an IK
/// solution that is collision free (approach margin, fingers may touch the target)? Returns the
/// solutions per roll, or the reason.
pub fn grasp_feasible<R: Rng>(
    world: &CollisionWorld,
    start: &JointVector,
    goal: &GraspGoal,
    target: Option<ObstacleId>,
    params: &PlanParams,
    random_seeds: usize,
    rng: &mut R,
) -> Result<Vec<GraspSolution>, Infeasible> {
    let req = GraspRequest { start: *start, goal: *goal, target };
    grasp_solutions(world, &req, params, random_seeds, 1, rng)
}

/// The fixed seeds of a grasp pose's IK: the start, then the zero pose (the arm stretched up,
/// from which a solve reaches every part of the table the same way whatever the arm did
/// before), then the random ones.
fn grasp_ik_seeds(req: &GraspRequest) -> Vec<JointVector> {
    let zero = JointVector::zeros();
    if (req.start - zero).amax() < 1e-6 { vec![req.start] } else { vec![req.start, zero] }
}

/// Up to `want` collision-free IK solutions of the grasp pose per orientation, from the start
/// and `random_seeds` random seeds, with the approach's check; or why there is none.
fn grasp_solutions<R: Rng>(
    world: &CollisionWorld,
    req: &GraspRequest,
    params: &PlanParams,
    random_seeds: usize,
    want: usize,
    rng: &mut R,
) -> Result<Vec<GraspSolution>, Infeasible> {
    let goal = &req.goal;
    if !goal.is_valid() || !valid_start(world, &req.start) {
        return Err(Infeasible::new(UnreachableReason::InvalidInput, "non-finite target or start"));
    }
    let approach = grasp_checks(params, goal, req.target, params.approach_distance).approach;
    let deadline = Instant::now() + params.time_budget;
    let mut out = Vec::new();
    let mut why = Infeasible::new(UnreachableReason::Ik, "no IK solution of the grasp pose");
    for (r, rot) in goal.orientations().iter().enumerate() {
        let ik = IkGoal {
            pose: goal.grasp_pose(rot),
            seeds: &grasp_ik_seeds(req),
            random_seeds,
            check: &approach,
            want,
            deadline,
        };
        match ik_solutions(world, params, &ik, rng) {
            Ok(qs) => out.extend(qs.into_iter().map(|q| GraspSolution { orientation: r, q })),
            Err(e) => why.keep_worse(e),
        }
    }
    if out.is_empty() { Err(why) } else { Ok(out) }
}

/// How far the hand backs off from a grasp solution straight along −v.
struct BackOff {
    /// Distance backed off, m (at most `approach_distance`).
    standoff: f64,
    /// Joint path of the way back, grasp side first.
    retreat: Vec<JointVector>,
    /// Why it stopped short, if it did.
    failure: Option<SegmentFailure>,
}

/// The hand's way back from the grasp solution `q` straight along −v, up to
/// `approach_distance`, orientation `rot`, checked with `cfg`.
fn back_off(
    world: &CollisionWorld,
    p: &PlanParams,
    q: &JointVector,
    goal: &GraspGoal,
    rot: &Rot,
    cfg: &CheckConfig,
) -> BackOff {
    let back = Pose::from_parts(nalgebra::Translation3::from(goal.pre_grasp_point(p.approach_distance)), *rot);
    let seg = cartesian_partial(world, p, q, &back, cfg);
    let n = (p.approach_distance / p.cartesian_step.max(1e-4)).ceil().max(1.0);
    BackOff { standoff: p.approach_distance * seg.steps.len() as f64 / n, retreat: seg.steps, failure: seg.failure }
}

/// The refusal of a grasp the hand cannot back off from; `suffix` ends the sentence.
fn cannot_back_off(p: &PlanParams, suffix: &str) -> Infeasible {
    Infeasible::new(
        UnreachableReason::Collision,
        format!("the hand cannot back off {:.3} m from the grasp along -v{suffix}", p.min_approach_distance),
    )
}

/// [`grasp_feasible`] that also asks for the final approach: of up to 4 IK solutions per grasp
/// orientation, one from which the hand backs off at least `min_approach_distance` straight
/// along −v, collision free with the approach's check. No planner reaches a grasp without one
/// (a neighbour right behind the hand, say), whatever its budget.
pub fn grasp_approach_feasible<R: Rng>(
    world: &CollisionWorld,
    start: &JointVector,
    goal: &GraspGoal,
    target: Option<ObstacleId>,
    params: &PlanParams,
    random_seeds: usize,
    rng: &mut R,
) -> Result<(), Infeasible> {
    let req = GraspRequest { start: *start, goal: *goal, target };
    let qs = grasp_solutions(world, &req, params, random_seeds, 4, rng)?;
    let approach = grasp_checks(params, goal, target, params.approach_distance).approach;
    let rots = goal.orientations();
    let backs = |s: &GraspSolution| {
        back_off(world, params, &s.q, goal, &rots[s.orientation], &approach).standoff + 1e-9
            >= params.min_approach_distance
    };
    if qs.iter().any(backs) { Ok(()) } else { Err(cannot_back_off(params, "")) }
}

/// A grasp orientation with a collision-free solution and the approach onto it.
struct Candidate {
    rot: Rot,
    /// Length of the approach, m.
    standoff: f64,
    /// Joint path of the straight approach, pre-grasp first, the grasp solution last.
    approach: Vec<JointVector>,
}

/// A grasp problem past its preamble.
struct Grasp<'a> {
    world: &'a CollisionWorld,
    p: &'a PlanParams,
    req: &'a GraspRequest,
    /// The final approach's check.
    approach: CheckConfig,
}

impl Grasp<'_> {
    /// The goal check: the grasp orientations (the one nearer the start's first) with a
    /// collision-free IK solution and how far the hand can back off from it along −v (the
    /// standoff of the final approach), the longest approach first; or why there is none.
    fn candidates<R: Rng>(&self, deadline: Instant, rng: &mut R) -> Result<Vec<Candidate>, Infeasible> {
        let Grasp { world, p, req, .. } = *self;
        let goal = &req.goal;
        let rots = goal.orientations();
        let start_rot = fk(world.arm(), &req.start).rotation;
        let mut order = [0usize, 1];
        if start_rot.angle_to(&rots[1]) < start_rot.angle_to(&rots[0]) {
            order = [1, 0];
        }
        let mut cands: Vec<Candidate> = Vec::new();
        let mut why = Infeasible::new(UnreachableReason::Ik, "no IK solution of the grasp pose");
        for &r in &order {
            let ik = IkGoal {
                pose: goal.grasp_pose(&rots[r]),
                seeds: &grasp_ik_seeds(req),
                random_seeds: p.ik_seeds,
                check: &self.approach,
                want: 1,
                deadline,
            };
            let qs = match ik_solutions(world, p, &ik, rng) {
                Ok(qs) => qs,
                Err(e) => {
                    why.keep_worse(e);
                    continue;
                }
            };
            let back = back_off(world, p, &qs[0], goal, &rots[r], &self.approach);
            if back.standoff + 1e-9 < p.min_approach_distance {
                let c = back.failure.as_ref().map(SegmentFailure::collision_suffix).unwrap_or_default();
                why.keep_worse(cannot_back_off(p, &c));
                continue;
            }
            let mut approach: Vec<JointVector> = back.retreat.iter().rev().copied().collect();
            approach.push(qs[0]);
            cands.push(Candidate { rot: rots[r], standoff: back.standoff, approach });
        }
        if cands.is_empty() {
            return Err(why);
        }
        cands.sort_by(|a, b| b.standoff.total_cmp(&a.standoff));
        Ok(cands)
    }

    /// One attempt at the candidate `cand` by `planner`; the found path and the checks it was
    /// found with.
    fn attempt<R: Rng>(
        &self,
        planner: Planner,
        cand: &Candidate,
        deadline: Instant,
        rng: &mut R,
        fails: &mut Failures,
    ) -> Option<(TreePath, Checks)> {
        let Grasp { world, p, req, .. } = *self;
        let goal = req.goal;
        let standoff = cand.standoff;
        let checks = grasp_checks(p, &goal, req.target, standoff).checks;
        let grasp_pose = goal.grasp_pose(&cand.rot);
        let attempt = Attempt { world, p, root: &req.start, checks: &checks, deadline };
        let found = match planner {
            Planner::Workspace => {
                let mut goal_test = |q: &JointVector| {
                    let t = fk(world.arm(), q);
                    if phi(&t, &goal, standoff, &p.phi) >= p.phi.epsilon {
                        return Err(None);
                    }
                    cartesian_segment(world, p, q, &grasp_pose, &self.approach).map_err(Some)
                };
                // the tree from the goal grows from the pre-grasp end of the checked approach
                cand.approach.split_first().and_then(|(q_pre, rest)| {
                    let goal = WorkspaceGoal {
                        position: goal.pre_grasp_point(standoff),
                        rotation: cand.rot,
                        test: &mut goal_test,
                        root: GoalConfig { q: *q_pre, then: rest },
                    };
                    attempt.workspace(goal, rng, fails)
                })
            }
            // the goal: the pre-grasp end of the backed-off approach
            Planner::Joint => {
                attempt.joint(&[GoalConfig { q: cand.approach[0], then: &cand.approach[1..] }], rng, fails)
            }
        };
        found.map(|f| (f, checks))
    }
}

/// Plans from `req.start` to the grasp (see the module docs): the preamble, the goal check,
/// then up to `attempts` attempts, each at the next candidate orientation in turn.
pub fn plan_grasp<R: Rng>(
    world: &CollisionWorld,
    req: &GraspRequest,
    planner: Planner,
    p: &PlanParams,
    rng: &mut R,
) -> PlanOutcome {
    let clock = Clock::start(p);
    let goal = req.goal;
    let full = grasp_checks(p, &goal, req.target, p.approach_distance);
    let inputs = GoalInputs {
        valid: goal.is_valid(),
        invalid: "the grasp point, approach or feature point is not finite, or the approach is zero",
        points: &[("grasp point", goal.grasp_point), ("pre-grasp point", goal.pre_grasp_point(p.approach_distance))],
        allowed: req.target,
    };
    if let Err(why) = check_inputs(world, &req.start, &inputs, &full.checks) {
        return clock.refuse(why);
    }
    let grasp = Grasp { world, p, req, approach: full.approach };
    let cands = match grasp.candidates(clock.deadline, rng) {
        Ok(c) => c,
        Err(why) => return clock.refuse(why),
    };
    let mut fails = Failures::default();
    let attempts = p.attempts.max(1);
    for attempt in 0..attempts {
        let Some(deadline) = clock.attempt_deadline(attempt, attempts) else {
            fails.timed_out = true;
            break;
        };
        let cand = &cands[attempt % cands.len()];
        if let Some((path, checks)) = grasp.attempt(planner, cand, deadline, rng, &mut fails) {
            let found = FoundPath {
                planner,
                prefix: Leg::none(checks.tree),
                tree: path.tree,
                suffix: Leg { path: path.suffix, check: grasp.approach },
                goal_pose: goal.grasp_pose(&cand.rot),
                iterations: fails.stats.iterations,
                attempts: attempt + 1,
            };
            return finish(world, p, &checks, found, &clock, rng);
        }
    }
    clock.give_up(&fails, attempts)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::collision::Obstacle;
    use crate::planning::{side_grasp, test_world};
    use rand::SeedableRng;

    /// A neighbour beside the hand's way back (a bench placement): the grasp pose has a
    /// collision-free IK solution, but the hand cannot back off along −v from it, so the
    /// approach check says no, and neither planner finds a plan; without the neighbour it says
    /// yes.
    #[test]
    fn the_approach_check_finds_a_grasp_no_planner_can_approach() {
        let jar = Obstacle::upright_cylinder("target", -0.582, 0.143, 0.530, 0.0425, 0.11);
        let other = Obstacle::upright_cylinder("other", -0.422, 0.054, 0.530, 0.0425, 0.11);
        let goal = side_grasp(&jar).expect("side grasp");
        let p = PlanParams::default();
        let start = JointVector::zeros();
        let w = test_world(&[jar.clone(), other]);
        let target = w.obstacle_id("target");
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        assert!(grasp_feasible(&w, &start, &goal, target, &p, 16, &mut rng).is_ok());
        let no = grasp_approach_feasible(&w, &start, &goal, target, &p, 16, &mut rng);
        assert!(
            matches!(&no, Err(Infeasible { reason: UnreachableReason::Collision, detail }) if detail.contains("back off")),
            "{no:?}"
        );
        for planner in [Planner::Workspace, Planner::Joint] {
            let req = GraspRequest { start, goal, target };
            let out = plan_grasp(&w, &req, planner, &p, &mut rng);
            assert!(matches!(out, PlanOutcome::Unreachable(_)), "{planner:?} found a plan");
        }
        let alone = test_world(&[jar]);
        let target = alone.obstacle_id("target");
        assert!(grasp_approach_feasible(&alone, &start, &goal, target, &p, 16, &mut rng).is_ok());
    }
}
