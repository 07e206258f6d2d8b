//! The throw (the paper's Fig. 9, second problem): grasp → straight lift (the object may touch
//! its support) → tree with the object carried → tcp at the throw point, one throw orientation
//! per attempt. Poses in the arm's base frame; metres, radians.

use super::assemble::{FoundPath, Leg, finish};
use super::attempt::{
    Attempt, Checks, GoalConfig, IkGoal, TreePath, WorkspaceGoal, Zone, ik_solutions, nearest_first, with_twins,
};
use super::cartesian::{cartesian_segment, translated};
use super::goal_region::GraspGoal;
use super::outcome::{Failures, Infeasible, PlanOutcome, UnreachableReason};
use super::preamble::{Clock, GoalInputs, check_inputs};
use super::straight::LIFT_FRACTIONS;
use super::{PlanParams, Planner};
use crate::collision::{Carried, CheckConfig, CollisionWorld, ObstacleId};
use crate::kinematics::fk;
use crate::math::{JointVector, Pose, Rot, Vec3};
use rand::Rng;
use std::time::Instant;

/// Where to throw.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ThrowGoal {
    /// tcp position above the bin, m.
    pub point: Vec3,
    /// tcp z axis there; `None`: horizontal, pointing away from the base, tilted down by
    /// `throw_tilt`.
    pub approach: Option<Vec3>,
}

/// Plan from the grasp to the throw point, carrying the object.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ThrowRequest {
    /// Start configuration (at the grasp), rad.
    pub start: JointVector,
    /// The carried object, when it is modelled.
    pub carried: Option<Carried>,
    /// The obstacle it is lifted off (the table), which it may touch during the lift.
    pub support: Option<ObstacleId>,
    /// The throw point.
    pub goal: ThrowGoal,
}

/// Random seeds of the IK solutions of a throw orientation (besides the lifted start).
const THROW_IK_RANDOM_SEEDS: usize = 4;

/// IK solutions wanted per throw orientation.
const THROW_IK_SOLUTIONS: usize = 6;

/// Goal configurations the joint planner gets per throw orientation.
const JOINT_GOALS: usize = 3;

/// Candidate throw orientations, nearest to `start` first: tcp z along `goal.approach` when
/// given, else horizontal directions every 15° within ±90° of the base-to-point direction, level
/// or tilted down by `tilt`; y_tcp horizontal, both rolls. Only those whose wrist (joint 6,
/// `wrist_offset` behind the tcp on its axis) lies within `wrist_reach` of the shoulder are kept.
fn throw_orientations(world: &CollisionWorld, goal: &ThrowGoal, start: &Rot, tilt: f64, roll: f64) -> Vec<Rot> {
    let f = crate::kinematics::fk_frames(world.arm(), &JointVector::zeros());
    let shoulder = f.origins[1];
    let wrist_offset = (f.tcp.translation.vector - f.origins[5]).norm();
    let wrist_reach = (f.origins[5] - shoulder).norm();
    let mut dirs: Vec<Vec3> = Vec::new();
    match goal.approach {
        Some(a) => dirs.push(a.normalize()),
        None => {
            let out = Vec3::new(goal.point.x - shoulder.x, goal.point.y - shoulder.y, 0.0);
            let psi0 = out.y.atan2(out.x);
            for k in -6..=6 {
                let psi = psi0 + (k as f64) * 15f64.to_radians();
                for t in [0.0, tilt] {
                    dirs.push(Vec3::new(psi.cos() * t.cos(), psi.sin() * t.cos(), -t.sin()));
                }
            }
        }
    }
    let mut out: Vec<Rot> = dirs
        .iter()
        .filter(|z| {
            (goal.point - wrist_offset * **z - shoulder).norm() <= wrist_reach - 0.01 || goal.approach.is_some()
        })
        .flat_map(|z| GraspGoal::new(goal.point, *z, 0.0).orientations())
        .flat_map(|r| {
            let rolls: &[f64] = if roll == 0.0 { &[0.0] } else { &[1.0, -1.0] };
            rolls.iter().map(move |s| r * Rot::from_axis_angle(&Vec3::z_axis(), s * roll)).collect::<Vec<_>>()
        })
        .collect();
    out.sort_by(|a, b| start.angle_to(a).total_cmp(&start.angle_to(b)));
    out
}

/// The straight lift off the support from `start`, checked with `cfg`, at each of
/// [`LIFT_FRACTIONS`] of `lift_height` in turn: the joint vectors after the start of the first
/// that succeeds (none when `lift_height` is not positive), or why even the lowest fails.
fn lift_off(
    world: &CollisionWorld,
    p: &PlanParams,
    start: &JointVector,
    cfg: &CheckConfig,
) -> Result<Vec<JointVector>, Infeasible> {
    let t_start = fk(world.arm(), start);
    let mut lift = Ok(Vec::new());
    if p.lift_height > 0.0 {
        for h in LIFT_FRACTIONS.map(|f| f * p.lift_height) {
            lift = cartesian_segment(world, p, start, &translated(&t_start, Vec3::z() * h), cfg);
            if lift.is_ok() {
                break;
            }
        }
    }
    lift.map_err(|f| {
        let c = f.collision_suffix();
        Infeasible::new(f.reason(), format!("the lift off the support fails, even at a quarter of its height{c}"))
    })
}

/// A throw orientation with collision-free IK solutions.
struct Feasible {
    rot: Rot,
    solutions: Vec<JointVector>,
}

/// The throw orientations in turn, their IK solutions found as the attempts need them.
struct Orientations {
    rots: Vec<Rot>,
    next: usize,
    feasible: Vec<Feasible>,
    /// Why the orientations tried so far have no solution.
    why: Infeasible,
}

/// A throw problem past its lift: the tree's root (the lift's end) and its check (the object
/// carried).
struct Throw<'a> {
    world: &'a CollisionWorld,
    p: &'a PlanParams,
    goal: ThrowGoal,
    root: JointVector,
    checks: Checks,
}

impl Orientations {
    /// The orientation of attempt `attempt`: the next one with IK solutions (looked for while
    /// the plan's `deadline` lasts); when none is left, those found before in turn. `None` when
    /// no orientation has any.
    fn for_attempt<R: Rng>(
        &mut self,
        throw: &Throw<'_>,
        attempt: usize,
        deadline: Instant,
        rng: &mut R,
    ) -> Option<&Feasible> {
        let mut fresh = None;
        while fresh.is_none() && self.next < self.rots.len() && Instant::now() < deadline {
            let rot = self.rots[self.next];
            let ik = IkGoal {
                pose: Pose::from_parts(nalgebra::Translation3::from(throw.goal.point), rot),
                seeds: &[throw.root],
                random_seeds: THROW_IK_RANDOM_SEEDS,
                check: &throw.checks.tree,
                want: THROW_IK_SOLUTIONS,
                deadline,
            };
            match ik_solutions(throw.world, throw.p, &ik, rng) {
                Ok(solutions) => {
                    self.feasible.push(Feasible { rot, solutions });
                    fresh = Some(self.feasible.len() - 1);
                }
                Err(e) => self.why.keep_worse(e),
            }
            self.next += 1;
        }
        if self.feasible.is_empty() {
            return None;
        }
        Some(&self.feasible[fresh.unwrap_or(attempt % self.feasible.len())])
    }
}

impl Throw<'_> {
    /// One attempt at the orientation `f` by `planner`: the trees' goal is the IK solution
    /// nearest the lifted start, among the solutions and their twins (the same arm, some roll
    /// turned by π); the joint planner gets the nearest [`JOINT_GOALS`].
    fn attempt<R: Rng>(
        &self,
        planner: Planner,
        f: &Feasible,
        deadline: Instant,
        rng: &mut R,
        fails: &mut Failures,
    ) -> Option<TreePath> {
        let Throw { world, p, goal: g, root, .. } = *self;
        let carry = self.checks.tree;
        let rot = f.rot;
        let goals = nearest_first(&root, with_twins(world, &f.solutions, &carry));
        let attempt = Attempt { world, p, root: &root, checks: &self.checks, deadline };
        match planner {
            Planner::Workspace => {
                let goal_pose = Pose::from_parts(nalgebra::Translation3::from(g.point), rot);
                let mut goal_test = |q: &JointVector| {
                    let t = fk(world.arm(), q);
                    if (t.translation.vector - g.point).norm() <= p.throw_tolerance_position
                        && t.rotation.angle_to(&rot) <= p.throw_tolerance_rotation
                    {
                        // the goal region's node, then straight onto the throw pose itself
                        cartesian_segment(world, p, q, &goal_pose, &carry).map_err(Some)
                    } else {
                        Err(None)
                    }
                };
                goals.first().copied().and_then(|q_goal| {
                    let goal = WorkspaceGoal {
                        position: g.point,
                        rotation: rot,
                        test: &mut goal_test,
                        root: GoalConfig { q: q_goal, then: &[] },
                    };
                    attempt.workspace(goal, rng, fails)
                })
            }
            Planner::Joint => {
                let goals: Vec<GoalConfig<'_>> =
                    goals.into_iter().take(JOINT_GOALS).map(|q| GoalConfig { q, then: &[] }).collect();
                attempt.joint(&goals, rng, fails)
            }
        }
    }
}

/// Plans from the grasp to the throw point with the object carried (see the module docs): the
/// preamble, the lift (the tree starts wherever it ends and keeps its margin from the table),
/// then up to `throw_attempts` attempts, each at the next throw orientation with IK solutions;
/// when fewer have solutions than there are attempts, those are tried again in turn.
pub fn plan_throw<R: Rng>(
    world: &CollisionWorld,
    req: &ThrowRequest,
    planner: Planner,
    p: &PlanParams,
    rng: &mut R,
) -> PlanOutcome {
    let clock = Clock::start(p);
    let g = req.goal;
    let mut carry = CheckConfig::new(p.carry_hand).with_margin(p.margin);
    carry.carried = req.carried;
    let mut lift_cfg = carry.with_margin(p.approach_margin);
    lift_cfg.carried_support = req.support;
    let inputs = GoalInputs {
        valid: crate::math::all_finite(&[g.point.x, g.point.y, g.point.z])
            && g.approach.is_none_or(|a| crate::math::all_finite(&[a.x, a.y, a.z]) && a.norm() > 1e-9),
        invalid: "the throw point or approach is not finite",
        points: &[("throw point", g.point)],
        allowed: None,
    };
    if let Err(why) = check_inputs(world, &req.start, &inputs, &Checks::uniform(lift_cfg)) {
        return clock.refuse(why);
    }
    let lift = match lift_off(world, p, &req.start, &lift_cfg) {
        Ok(lift) => lift,
        Err(why) => return clock.refuse(why),
    };
    let root = lift.last().copied().unwrap_or(req.start);
    let mut prefix = vec![req.start];
    prefix.extend(lift.iter().copied());
    let mut away = carry;
    away.carried_margin = req.carried.map(|_| p.carried_margin);
    let near_root = Zone { center: fk(world.arm(), &root).translation.vector, radius: p.carried_zone, check: carry };
    let checks = Checks { tree: away, zone: Some(near_root) };
    let throw = Throw { world, p, goal: g, root, checks };
    let root_rot = fk(world.arm(), &root).rotation;
    let mut orientations = Orientations {
        rots: throw_orientations(world, &g, &root_rot, p.throw_tilt, p.throw_roll),
        next: 0,
        feasible: Vec::new(),
        why: Infeasible::new(UnreachableReason::Ik, "no throw orientation within the arm's reach"),
    };
    let attempts = p.throw_attempts.max(1);
    let mut fails = Failures::default();
    for attempt in 0..attempts {
        let Some(deadline) = clock.attempt_deadline(attempt, attempts) else {
            fails.timed_out = true;
            break;
        };
        let Some(f) = orientations.for_attempt(&throw, attempt, clock.deadline, rng) else {
            return clock.refuse(orientations.why);
        };
        if let Some(path) = throw.attempt(planner, f, deadline, rng, &mut fails) {
            let found = FoundPath {
                planner,
                prefix: Leg { path: prefix, check: lift_cfg },
                tree: path.tree,
                suffix: Leg { path: path.suffix, check: away },
                goal_pose: Pose::from_parts(nalgebra::Translation3::from(g.point), f.rot),
                iterations: fails.stats.iterations,
                attempts: attempt + 1,
            };
            return finish(world, p, &throw.checks, found, &clock, rng);
        }
    }
    clock.give_up(&fails, attempts)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::collision::Obstacle;
    use crate::planning::{GraspRequest, plan_grasp, side_grasp, test_world};
    use rand::SeedableRng;
    use std::time::Duration;

    /// The paper's problem (a chips can at its grasp point, a jar beside it; then the throw with
    /// the can carried), both planners, iteration budgets only: each finds a path that a dense
    /// re-check (2 mm of tcp, 1 mrad of joint) finds free, ending on the goal pose.
    #[test]
    fn both_planners_solve_the_papers_grasp_and_throw_with_rechecked_paths() {
        let can = Obstacle::upright_cylinder("target", -0.587, -0.260, 0.530, 0.0375, 0.23);
        let jar = Obstacle::upright_cylinder("other", -0.75, -0.05, 0.530, 0.0425, 0.11);
        let w = test_world(&[can.clone(), jar]);
        let target = w.obstacle_id("target");
        let goal = side_grasp(&can).expect("side grasp");
        let p = PlanParams {
            time_budget: Duration::from_secs(60),
            smoothing_budget: Duration::from_secs(60),
            ..Default::default()
        };
        for planner in [Planner::Workspace, Planner::Joint] {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
            let req = GraspRequest { start: JointVector::zeros(), goal, target };
            let PlanOutcome::Found(g) = plan_grasp(&w, &req, planner, &p, &mut rng) else {
                panic!("{planner:?}: no grasp plan")
            };
            assert!(g.recheck(&w, 0.002, 0.001).is_none(), "{planner:?} grasp path collides");
            let end = fk(w.arm(), &g.end());
            assert!((end.translation.vector - goal.grasp_point).norm() < 1e-3, "{planner:?}: {end:?}");
            assert!(g.stats.tcp_path_length_m < 1.5 * g.stats.straight_line_m, "{planner:?}: {:?}", g.stats);
            let req = ThrowRequest {
                start: g.end(),
                carried: target.map(|t| w.carry(t, &end)),
                support: w.obstacle_id("table_top"),
                goal: ThrowGoal { point: Vec3::new(-0.700, 0.550, 0.250), approach: None },
            };
            let PlanOutcome::Found(t) = plan_throw(&w, &req, planner, &p, &mut rng) else {
                panic!("{planner:?}: no throw plan")
            };
            assert!(t.recheck(&w, 0.002, 0.001).is_none(), "{planner:?} throw path collides");
            let at = fk(w.arm(), &t.end()).translation.vector;
            assert!((at - req.goal.point).norm() < 1e-3, "{planner:?}: throw ends at {at:?}");
        }
    }
}
