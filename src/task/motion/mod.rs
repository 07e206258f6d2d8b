//! The planner as the task asks it: the workcell's static obstacles plus the detector's
//! estimates of the objects on the table, rebuilt for every plan; the grasp (over the sides,
//! tilts, faces, top grasps and pre-shapes of [`super::grasps`]), the lift, the throw and the way home. Planning is
//! deterministic: each plan's RNG is seeded from the run's seed and the plan's number, and the
//! budgets are iteration counts.

mod search;

use super::grasps::{
    CARRY_SLIDE_M, GraspChoice, as_obstacle, lift_height, more_candidates, obstacle_name, paper_candidates,
};
use super::perceive::TargetInfo;
use crate::control::JointTrajectory;
use crate::kinematics::{ArmModel, LinkShape};
use crate::math::{JointVector, Pose, Vec3};
use search::{Flow, Found, Search};

/// Why a plan failed.
#[derive(Debug, Clone, PartialEq)]
pub enum PlanFailure {
    /// No collision-free IK solution at the goal.
    Unreachable(String),
    /// No path within the budget.
    NoPath(String),
    /// No grasp plan with the neighbours on the table (the side approach's failure being that
    /// its IK solutions collide or do not exist), while the grasp pose is free with the
    /// neighbours gone: worth trying again once they have been cleared.
    Blocked(String),
}

/// The reason a plan failed, as text.
pub fn failure_text(f: &PlanFailure) -> String {
    match f {
        PlanFailure::Unreachable(r) | PlanFailure::NoPath(r) | PlanFailure::Blocked(r) => r.clone(),
    }
}

/// A planned motion.
pub struct PlannedMotion {
    /// The trajectory to follow.
    pub trajectory: Box<dyn JointTrajectory>,
    /// Wall time spent planning, ms.
    pub planning_ms: f64,
    /// The planner whose tree found it (`None`: a straight segment, no tree): the closed loop
    /// plans with the workspace tree and, when that finds nothing, with the joint-space one.
    pub planner: Option<crate::planning::Planner>,
}

/// A planned reach for a grasp: to the pre-grasp pose, the straight final approach, and the
/// hand's pre-shape for both (`None`: the open hand).
pub struct GraspMotion {
    /// To the pre-grasp pose.
    pub to_pre: PlannedMotion,
    /// The straight final approach onto the grasp point.
    pub approach: PlannedMotion,
    /// Proximal angle the hand is pre-shaped to before the reach, rad.
    pub preshape: Option<f64>,
    /// The grasp point the plan ends at, base frame, m: the detector's, or the same side of an
    /// upright cylinder turned about its axis, or another face's.
    pub grasp_point: Vec3,
    /// The grasp taken.
    pub choice: GraspChoice,
}

/// A planned [`crate::planning::Trajectory`] as the controller's [`JointTrajectory`].
struct Timed(crate::planning::Trajectory);

impl JointTrajectory for Timed {
    fn duration(&self) -> f64 {
        self.0.duration()
    }
    fn sample(&self, t: f64) -> (JointVector, JointVector) {
        let p = self.0.sample(t);
        (p.q, p.qd)
    }
}

/// Trajectories followed one after the other (each starts where the one before ends).
struct Chain(Vec<Timed>);

impl JointTrajectory for Chain {
    fn duration(&self) -> f64 {
        self.0.iter().map(|t| t.duration()).sum()
    }
    fn sample(&self, t: f64) -> (JointVector, JointVector) {
        let mut t = t;
        for (k, part) in self.0.iter().enumerate() {
            let d = part.duration();
            if t <= d || k + 1 == self.0.len() {
                return part.sample(t);
            }
            t -= d;
        }
        (JointVector::zeros(), JointVector::zeros())
    }
}

/// The object in the hand: its detector id and the tcp pose the plan grasped it at.
#[derive(Debug, Clone, Copy)]
struct Held {
    id: usize,
    tcp_at_grasp: crate::math::Pose,
}

/// Planner + collision world: the workcell's static obstacles plus the detector's estimates of
/// the objects on the table, rebuilt for every plan. Planning is deterministic: each plan's
/// RNG is seeded from the run's seed and the plan's number, and the budgets are iteration
/// counts (the wall-clock caps are set far above what the iteration budgets take), so the
/// same scenario and seed give the same motions on any machine load.
pub struct Motion {
    /// The arm.
    pub arm: ArmModel,
    statics: Vec<crate::collision::Obstacle>,
    params: crate::planning::PlanParams,
    seed: u64,
    plans: u64,
    held: Option<Held>,
    rejected: Vec<String>,
}

/// The shortest straight lift a grasp plan must allow to be chosen over another, m (the
/// lift's last fallback, a quarter of its 10 cm).
const LIFT_CHECK_M: f64 = 0.025;

/// Finger angle steps of the closing sweep [`closing_meets`] checks, rad.
const CLOSING_STEP_RAD: f64 = 0.05;

/// How far past the first touch of the target the closing sweep is checked, rad: the other
/// fingers close on until they touch too.
const CLOSING_PAST_TOUCH_RAD: f64 = 0.15;

/// Clearance the closing fingers keep from everything but the target, m (the estimates'
/// errors are a few millimetres).
const CLOSING_MARGIN_M: f64 = 0.003;

/// Where the fingers, closing from `from` with the arm at `q`, meet something other than
/// `target` before they have closed on it: the first pair found, or `None` when the sweep is
/// clear. Each finger's motor closes it until that finger stalls on the target, whatever the
/// others do, so each finger is swept on its own (the others where they start) until it touches
/// the target and [`CLOSING_PAST_TOUCH_RAD`] on, or to the angle of a grasp on air. The hand's
/// closing is not planned (it is the motors'), so a neighbour beside the target would otherwise
/// be swept by the fingertips.
fn closing_meets(
    world: &crate::collision::CollisionWorld,
    q: &JointVector,
    from: crate::kinematics::HandConfig,
    target: crate::collision::ObstacleId,
) -> Option<crate::collision::Collision> {
    // a finger closed past this is a grasp on air (the grasp check's own limit)
    let closed = crate::control::GraspParams::default().closed_on_air_angle;
    for k in 0..3 {
        let link = format!("bh_f{}_", k + 1);
        let mut touched_at: Option<f64> = None;
        let mut a = from.proximal[k];
        while a <= closed + 1e-9 {
            let mut hand = from;
            hand.proximal[k] = a;
            let mut cfg = crate::collision::CheckConfig::new(hand).with_margin(CLOSING_MARGIN_M);
            cfg.grasp_target = Some(target);
            if let Some(c) = world.check(q, &cfg) {
                return Some(c);
            }
            if touched_at.is_none() {
                let touch = crate::collision::CheckConfig::new(hand).with_margin(0.0);
                if world.check(q, &touch).is_some_and(|c| c.a.starts_with(link.as_str())) {
                    touched_at = Some(a);
                }
            }
            if touched_at.is_some_and(|t| a >= t + CLOSING_PAST_TOUCH_RAD) {
                break;
            }
            a += CLOSING_STEP_RAD;
        }
    }
    None
}

/// The final approach of a grasp plan, sampled.
fn approach_path(p: &crate::planning::Plan) -> Vec<JointVector> {
    let (_, approach) = p.split();
    crate::control::sampled(&Timed(approach), 0.02)
}

/// How far outside a joint limit a measured start is still taken at the limit, rad (see
/// `Motion::start`).
const START_LIMIT_SLACK_RAD: f64 = 0.05;

impl Motion {
    /// Planner for `arm` in the workcell file `workcell` (static obstacles), seeded by `seed`.
    pub fn new(arm: ArmModel, workcell: &std::path::Path, seed: u64) -> Result<Self, crate::collision::CollisionError> {
        Ok(Self::with_statics(arm, crate::collision::load_workcell(workcell)?, seed))
    }

    /// Planner for `arm` among the workcell's static obstacles `statics` (read already, e.g. once
    /// for many planners), seeded by `seed`.
    pub fn with_statics(arm: ArmModel, statics: Vec<crate::collision::Obstacle>, seed: u64) -> Self {
        Self {
            arm,
            statics,
            params: crate::planning::PlanParams::deterministic(),
            seed,
            plans: 0,
            held: None,
            rejected: Vec::new(),
        }
    }

    /// True when `name` is one of the workcell's own obstacles (the table, the bin, the mount),
    /// not an object or a region the camera saw.
    fn is_static(&self, name: &str) -> bool {
        self.statics.iter().any(|o| o.name == name)
    }

    /// The measured joint vector as a planning start: within [`START_LIMIT_SLACK_RAD`] outside a
    /// joint limit (the servos overshoot, contacts push) it is taken at the limit, so that a
    /// plan from the arm's actual pose is not refused as invalid input; further out it is left
    /// as it is (and refused).
    fn start(&self, q: &JointVector) -> JointVector {
        let (lo, hi) = (self.arm.lower(), self.arm.upper());
        JointVector::from_fn(|i, _| {
            let x = q[i];
            if x < lo[i] && x > lo[i] - START_LIMIT_SLACK_RAD {
                lo[i]
            } else if x > hi[i] && x < hi[i] + START_LIMIT_SLACK_RAD {
                hi[i]
            } else {
                x
            }
        })
    }

    fn next_rng(&mut self) -> rand_chacha::ChaCha8Rng {
        use rand::SeedableRng;
        self.plans += 1;
        rand_chacha::ChaCha8Rng::seed_from_u64(
            self.seed ^ 0x6d6f_7469_6f6e ^ self.plans.wrapping_mul(crate::math::SPLITMIX64_GAMMA),
        )
    }

    fn world(&self, objects: &[&TargetInfo]) -> Result<crate::collision::CollisionWorld, PlanFailure> {
        let mut all = self.statics.clone();
        all.extend(objects.iter().map(|t| as_obstacle(t)));
        crate::collision::CollisionWorld::new(&self.arm, &all)
            .map_err(|e| PlanFailure::Unreachable(format!("the planner's world cannot be built: {e}")))
    }

    fn outcome(out: crate::planning::PlanOutcome) -> Result<Box<crate::planning::Plan>, PlanFailure> {
        use crate::planning::{PlanOutcome, UnreachableReason as R};
        match out {
            PlanOutcome::Found(p) => Ok(p),
            PlanOutcome::Unreachable(u) => {
                let text = format!("{}: {}", u.reason.as_str(), u.detail);
                match u.reason {
                    R::Budget => Err(PlanFailure::NoPath(text)),
                    _ => Err(PlanFailure::Unreachable(text)),
                }
            }
        }
    }

    /// The paper's workspace RRT, then, when it finds nothing, the joint-space RRT-Connect on
    /// the same problem (the paper re-plans once before giving up), each with its own seeded
    /// RNG. On failure: the workspace planner's reason, and whether either ran out of budget.
    fn workspace_then_joint(
        &mut self,
        mut plan: impl FnMut(crate::planning::Planner, &mut rand_chacha::ChaCha8Rng) -> crate::planning::PlanOutcome,
    ) -> Result<Box<crate::planning::Plan>, (PlanFailure, bool)> {
        use crate::planning::Planner;
        let mut first: Option<PlanFailure> = None;
        let mut budget_spent = false;
        for planner in [Planner::Workspace, Planner::Joint] {
            let mut rng = self.next_rng();
            match Self::outcome(plan(planner, &mut rng)) {
                Ok(p) => return Ok(p),
                Err(e) => {
                    budget_spent |= matches!(e, PlanFailure::NoPath(_));
                    first.get_or_insert(e);
                }
            }
        }
        Err((first.unwrap_or(PlanFailure::NoPath("no planner ran".into())), budget_spent))
    }

    fn motion(t: crate::planning::Trajectory, ms: f64, planner: Option<crate::planning::Planner>) -> PlannedMotion {
        PlannedMotion { trajectory: Box::new(Timed(t)), planning_ms: ms, planner }
    }

    /// [`Self::motion`] of `t` after the escape `escape`, when there is one.
    fn motion_after(
        escape: Option<crate::planning::Trajectory>,
        t: crate::planning::Trajectory,
        ms: f64,
        planner: Option<crate::planning::Planner>,
    ) -> PlannedMotion {
        match escape {
            Some(e) => {
                PlannedMotion { trajectory: Box::new(Chain(vec![Timed(e), Timed(t)])), planning_ms: ms, planner }
            }
            None => Self::motion(t, ms, planner),
        }
    }

    /// A start `q` within the planner's margin of something it does not touch (a reach stopped
    /// short of an object seen late, a hand beside a neighbour after a failed grasp): the
    /// straight escape out of the margin ([`crate::planning::plan_escape`]) and its end, which
    /// the plan then starts from. A start that keeps the margin, or that no escape frees, is
    /// returned as it is (and the plan reports it).
    fn escape(
        &self,
        world: &crate::collision::CollisionWorld,
        q: &JointVector,
        hand: crate::kinematics::HandConfig,
        carried: Option<crate::collision::Carried>,
    ) -> (JointVector, Option<crate::planning::Trajectory>) {
        let mut cfg = crate::collision::CheckConfig::new(hand).with_margin(self.params.margin);
        cfg.carried = carried;
        if world.check(q, &cfg).is_none() {
            return (*q, None);
        }
        match crate::planning::plan_escape(world, q, hand, carried, self.params.margin, &self.params) {
            crate::planning::PlanOutcome::Found(p) => {
                let end = p.trajectory.sample(p.trajectory.duration()).q;
                (end, Some(p.trajectory))
            }
            crate::planning::PlanOutcome::Unreachable(_) => (*q, None),
        }
    }

    /// Path from `q` to the pre-grasp pose of `target`, and the straight final approach. The
    /// paper's grasps first ([`paper_candidates`], each with the open hand, then pre-shaped);
    /// when none gives a sound plan, the other grasps of the object's shape
    /// ([`more_candidates`]) that have a collision-free IK solution, ranked by
    /// [`Motion::rank`]. Each candidate is planned with the workspace RRT (the paper's planner)
    /// and, when it finds nothing, the joint-space RRT-Connect, as the paper re-plans once.
    pub fn plan_grasp(
        &mut self,
        q: &JointVector,
        target: &TargetInfo,
        others: &[TargetInfo],
    ) -> Result<GraspMotion, PlanFailure> {
        let t0 = std::time::Instant::now();
        self.rejected.clear();
        let mut objs: Vec<&TargetInfo> = vec![target];
        objs.extend(others.iter());
        let world = self.world(&objs)?;
        let (q, escape) = self.escape(&world, &self.start(q), self.params.open_hand, None);
        let q = &q;
        let target_id = world.obstacle_id(&obstacle_name(target.id));
        let mut search = Search::default();
        let flow = self.try_candidates(&world, q, target, target_id, &paper_candidates(target), &mut search);
        if flow == Flow::Exhausted && search.found.is_none() {
            let ranked = self.rank(&world, q, target, target_id, more_candidates(target));
            self.try_candidates(&world, q, target, target_id, &ranked, &mut search);
        }
        let found = search.found.or(search.fallback);
        if found.is_none()
            && !others.is_empty()
            && let Some(PlanFailure::Unreachable(why)) = &search.side_failure
            && self.feasible_alone(q, target)
        {
            return Err(PlanFailure::Blocked(why.clone()));
        }
        let result =
            found.ok_or_else(|| search.side_failure.unwrap_or(PlanFailure::Unreachable("no approach tried".into())));
        let Found { plan, preshape, candidate, tried } = result?;
        self.held = Some(Held { id: target.id, tcp_at_grasp: plan.goal_pose });
        let (to_pre, approach) = plan.split();
        let ms = t0.elapsed().as_secs_f64() * 1e3;
        let choice = GraspChoice {
            kind: candidate.kind,
            face: candidate.face,
            azimuth_deg: candidate.azimuth_deg,
            tilt_deg: candidate.tilt_deg,
            candidates_tried: tried,
        };
        Ok(GraspMotion {
            to_pre: Self::motion_after(escape, to_pre, ms, Some(plan.planner)),
            approach: Self::motion(approach, 0.0, None),
            preshape,
            grasp_point: candidate.goal.grasp_point,
            choice,
        })
    }

    /// Why the candidates of the last [`Motion::plan_grasp`] were not taken, one line each
    /// (`face azimuth tilt: reason`), in the order they were rejected.
    pub fn rejected(&self) -> &[String] {
        &self.rejected
    }

    /// True when the grasp of `plan` (the target obstacle `target`, in `world`) can lift the
    /// target straight up by [`LIFT_CHECK_M`] at least (the lift after the grasp is made as
    /// high as it can go from there; see [`Self::plan_lift`]).
    fn lift_feasible(
        &self,
        world: &crate::collision::CollisionWorld,
        plan: &crate::planning::Plan,
        target: crate::collision::ObstacleId,
    ) -> bool {
        let carried = world.carry(target, &plan.goal_pose);
        let support = world.obstacle_id("table_top");
        let out = crate::planning::plan_lift(world, &plan.end(), LIFT_CHECK_M, Some(carried), support, &self.params);
        Self::outcome(out).is_ok()
    }

    /// The shape of `carried` (as the detector estimated it) and its pose in the base frame with
    /// the arm at `q`, held as planned at its grasp: the grasp's tcp pose carries it along.
    /// `None` when no grasp of it was planned.
    pub fn carried_shape(&self, q: &JointVector, carried: &TargetInfo) -> Option<(LinkShape, Pose)> {
        let h = self.held.filter(|h| h.id == carried.id)?;
        let o = as_obstacle(carried);
        let pose = crate::kinematics::fk(&self.arm, q) * h.tcp_at_grasp.inverse() * o.pose;
        Some((LinkShape { origin: Pose::identity(), kind: o.kind }, pose))
    }

    /// The [`crate::collision::Carried`] of `carried` in `world`, held as planned at the grasp,
    /// and also checked [`CARRY_SLIDE_M`] lower, where it may have slid in the hand, against
    /// the objects on the table: the obstacles from `objects_from` on (`self.statics.len()` in a
    /// world of [`Self::world`], 0 in one without the workcell).
    fn carried_in(
        &self,
        world: &crate::collision::CollisionWorld,
        carried: Option<&TargetInfo>,
        objects_from: usize,
    ) -> Option<crate::collision::Carried> {
        let c = carried?;
        let h = self.held.filter(|h| h.id == c.id)?;
        let id = world.obstacle_id(&obstacle_name(c.id))?;
        Some(world.carry(id, &h.tcp_at_grasp).with_slide(&h.tcp_at_grasp, CARRY_SLIDE_M, objects_from))
    }

    /// Straight lift from the grasp, carrying `carried` (which may touch the table it is lifted
    /// off), by `dz` metres or more: high enough that the carried object's base clears the top
    /// of every neighbour in `others` beside it (see [`lift_height`]), so that the throw starts
    /// clear of them.
    pub fn plan_lift(
        &mut self,
        q: &JointVector,
        dz: f64,
        carried: Option<&TargetInfo>,
        others: &[TargetInfo],
    ) -> Result<PlannedMotion, PlanFailure> {
        let t0 = std::time::Instant::now();
        let want = carried.map_or(dz, |c| lift_height(c, others, dz));
        let objs: Vec<&TargetInfo> = carried.into_iter().collect();
        let world = self.world(&objs)?;
        let q = &self.start(q);
        let c = self.carried_in(&world, carried, self.statics.len());
        let support = world.obstacle_id("table_top");
        // a straight lift the wrist cannot make in full is made in part (the lift over the
        // neighbours, then `dz` at each of LIFT_FRACTIONS of it): the throw plan starts from
        // wherever it ends
        let mut plan = Self::outcome(crate::planning::plan_lift(&world, q, want, c, support, &self.params));
        for h in crate::planning::LIFT_FRACTIONS.map(|f| f * dz) {
            if plan.is_ok() || h >= want {
                continue;
            }
            if let Ok(p) = Self::outcome(crate::planning::plan_lift(&world, q, h, c, support, &self.params)) {
                plan = Ok(p);
            }
        }
        let plan = plan?;
        Ok(Self::motion(plan.trajectory, t0.elapsed().as_secs_f64() * 1e3, None))
    }

    /// Path to the throw point carrying `carried`, avoiding the objects still on the table.
    pub fn plan_throw(
        &mut self,
        q: &JointVector,
        carried: &TargetInfo,
        others: &[TargetInfo],
        throw: &Vec3,
    ) -> Result<PlannedMotion, PlanFailure> {
        use crate::planning::{ThrowGoal, ThrowRequest};
        let t0 = std::time::Instant::now();
        let mut objs: Vec<&TargetInfo> = vec![carried];
        objs.extend(others.iter());
        let world = self.world(&objs)?;
        let c = self.carried_in(&world, Some(carried), self.statics.len());
        let (q, escape) = self.escape(&world, &self.start(q), self.params.carry_hand, c);
        let q = &q;
        // already lifted off the table by plan_lift
        let mut p = self.params;
        p.lift_height = 0.0;
        let req =
            ThrowRequest { start: *q, carried: c, support: None, goal: ThrowGoal { point: *throw, approach: None } };
        let plan = self
            .workspace_then_joint(|planner, rng| crate::planning::plan_throw(&world, &req, planner, &p, rng))
            .map_err(|(e, _)| e)?;
        Ok(Self::motion_after(escape, plan.trajectory, t0.elapsed().as_secs_f64() * 1e3, Some(plan.planner)))
    }

    /// True when some grasp of `target` (any candidate, the open hand) has a collision free IK
    /// solution in the workcell with no other object on the table.
    fn feasible_alone(&mut self, q: &JointVector, target: &TargetInfo) -> bool {
        let Ok(world) = self.world(&[target]) else { return false };
        let target_id = world.obstacle_id(&obstacle_name(target.id));
        let params = self.params;
        let mut rng = self.next_rng();
        paper_candidates(target).iter().chain(more_candidates(target).iter()).any(|c| {
            crate::planning::grasp_feasible(&world, q, &c.goal, target_id, &params, params.ik_seeds, &mut rng).is_ok()
        })
    }

    /// Where the fingers closing on `target` from `hand` with the arm at `q` meet `object`
    /// (one seen after the grasp was planned), as [`closing_meets`] sweeps them; `None` when
    /// they keep clear of it.
    pub fn closing_meets_object(
        &self,
        q: &JointVector,
        hand: crate::kinematics::HandConfig,
        target: &TargetInfo,
        object: &TargetInfo,
    ) -> Option<String> {
        let name = obstacle_name(object.id);
        let world = match crate::collision::CollisionWorld::new(&self.arm, &[as_obstacle(target), as_obstacle(object)])
        {
            Ok(w) => w,
            Err(e) => return Some(format!("cannot check against {name}: {e}")),
        };
        let t = world.obstacle_id(&obstacle_name(target.id))?;
        closing_meets(&world, q, hand, t).filter(|c| *c.b == *name).map(|c| format!("the closing fingers meet {c}"))
    }

    /// Where a joint path (`path`, in order, the hand posed by `hand`, carrying `carried` when
    /// given) comes within `margin` (m) of `object`, checked against that object alone: the
    /// first such pair, or `None` when the path keeps clear of it. Used for an object seen after
    /// the path was planned, and for the target along the final approach of a pre-shaped hand.
    pub fn path_meets(
        &self,
        path: &[JointVector],
        hand: crate::kinematics::HandConfig,
        object: &TargetInfo,
        carried: Option<&TargetInfo>,
        margin: f64,
    ) -> Option<String> {
        let name = obstacle_name(object.id);
        let mut obstacles = vec![as_obstacle(object)];
        obstacles.extend(carried.map(as_obstacle));
        // what cannot be checked counts as met
        let world = match crate::collision::CollisionWorld::new(&self.arm, &obstacles) {
            Ok(w) => w,
            Err(e) => return Some(format!("cannot check against {name}: {e}")),
        };
        let mut cfg = crate::collision::CheckConfig::new(hand).with_margin(margin);
        cfg.carried = self.carried_in(&world, carried, 0);
        // the world holds the object (and the carried one) alone: a pair with anything else is
        // a self pair
        let hit = |c: crate::collision::Collision| {
            (*c.b == *name || !c.distance.is_finite() || &*c.b == "non-finite motion").then(|| c.to_string())
        };
        if let Some(q) = path.first()
            && let Some(c) = world.check(q, &cfg).and_then(hit)
        {
            return Some(c);
        }
        path.windows(2).find_map(|w| world.check_motion(&w[0], &w[1], &cfg).and_then(hit))
    }

    /// Path back to the zero pose (hand open, nothing carried), avoiding the known objects.
    pub fn plan_zero(&mut self, q: &JointVector, known: &[TargetInfo]) -> Result<PlannedMotion, PlanFailure> {
        let t0 = std::time::Instant::now();
        self.held = None;
        let objs: Vec<&TargetInfo> = known.iter().collect();
        let world = self.world(&objs)?;
        let (q, escape) = self.escape(&world, &self.start(q), self.params.open_hand, None);
        let mut rng = self.next_rng();
        let zero = JointVector::zeros();
        let plan = Self::outcome(crate::planning::plan_to_joints(&world, &q, &zero, None, &self.params, &mut rng))?;
        Ok(Self::motion_after(escape, plan.trajectory, t0.elapsed().as_secs_f64() * 1e3, Some(plan.planner)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::{HandConfig, fk};
    use crate::task::grasps::tests::can_at;

    fn motion() -> Motion {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let arm = ArmModel::from_urdf_file(root.join("models/powercube_lwa3_bh8.urdf")).expect("urdf");
        Motion::new(arm, &root.join("scenes/table_clearing_workcell.toml"), 1).expect("workcell")
    }

    #[test]
    fn a_start_within_the_margin_of_an_object_escapes_straight_out_of_it() {
        let m = motion();
        let q = JointVector::from_column_slice(&[0.0, -0.3, 0.0, -0.9, 0.0, -0.6, 0.0]);
        let hand = m.params.open_hand;
        let tcp = fk(&m.arm, &q).translation.vector;
        let cfg = |margin: f64| crate::collision::CheckConfig::new(hand).with_margin(margin);
        // lower a can toward the hand until it is within the margin but not touching
        let placed = (0..150).map(|k| 0.30 - 0.002 * k as f64).find_map(|h| {
            let can = can_at(9, tcp - Vec3::new(0.0, 0.0, h));
            let world = m.world(&[&can]).expect("world");
            (world.check(&q, &cfg(m.params.margin)).is_some() && world.check(&q, &cfg(0.0)).is_none()).then_some(world)
        });
        let world = placed.expect("a placement within the margin");
        let (end, escape) = m.escape(&world, &q, hand, None);
        let escape = escape.expect("an escape");
        assert!((escape.sample(0.0).q - q).norm() < 1e-9);
        assert!((escape.sample(escape.duration()).q - end).norm() < 1e-9);
        assert_eq!(world.check(&end, &cfg(m.params.margin)), None, "the end keeps the margin");
        let path = crate::control::sampled(&Timed(escape), 0.01);
        assert!(path.iter().all(|q| world.check(q, &cfg(0.0)).is_none()), "touches nothing on the way");
        // a start that keeps the margin is left as it is
        let clear = m.world(&[]).expect("world");
        let (same, none) = m.escape(&clear, &q, hand, None);
        assert!(none.is_none() && same == q);
    }

    #[test]
    fn a_chain_plays_its_parts_one_after_the_other() {
        let m = motion();
        let world = m.world(&[]).expect("world");
        let q = JointVector::from_column_slice(&[0.0, -0.3, 0.0, -0.9, 0.0, -0.6, 0.0]);
        let step = JointVector::from_column_slice(&[0.1, 0.05, 0.0, 0.05, 0.0, 0.05, 0.1]);
        let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(3);
        let mut go = |from: &JointVector, to: &JointVector| match crate::planning::plan_to_joints(
            &world, from, to, None, &m.params, &mut rng,
        ) {
            crate::planning::PlanOutcome::Found(p) => p.trajectory,
            crate::planning::PlanOutcome::Unreachable(u) => panic!("plan: {u:?}"),
        };
        let a = go(&q, &(q + step));
        let mid = a.sample(a.duration()).q;
        let b = go(&mid, &(q + step * 2.0));
        let (da, db) = (a.duration(), b.duration());
        let (end, half_b) = (b.sample(db).q, b.sample(db / 2.0).q);
        let chain = Chain(vec![Timed(a), Timed(b)]);
        assert!((chain.duration() - (da + db)).abs() < 1e-12);
        assert!((chain.sample(0.0).0 - q).norm() < 1e-9);
        assert!((chain.sample(da).0 - mid).norm() < 1e-9);
        assert!((chain.sample(da + db / 2.0).0 - half_b).norm() < 1e-9);
        assert!((chain.sample(da + db + 1.0).0 - end).norm() < 1e-9);
    }

    #[test]
    fn closing_fingers_that_would_sweep_a_neighbour_are_caught() {
        let mut m = motion();
        let can = can_at(1, Vec3::new(-0.65, 0.0, 0.59));
        let g = m.plan_grasp(&JointVector::zeros(), &can, &[]).expect("a grasp of the can alone");
        let q = *crate::control::sampled(g.approach.trajectory.as_ref(), 0.01).last().expect("approach");
        let open = HandConfig::open();
        let alone = m.world(&[&can]).expect("world");
        let id = |w: &crate::collision::CollisionWorld| w.obstacle_id(&obstacle_name(1)).expect("target");
        assert_eq!(closing_meets(&alone, &q, open, id(&alone)), None, "alone, the fingers close on the can");
        // a smaller can on a ring around the target: the open hand at the grasp keeps clear of
        // it, the closing fingers may not
        let at = |d: f64, deg: f64| {
            let (s, c) = deg.to_radians().sin_cos();
            let mut nb = can_at(2, Vec3::new(-0.65 + d * c, d * s, 0.59));
            nb.shape = crate::math::ObjectShape::Cylinder { radius: 0.03, height: 0.12 };
            nb
        };
        let mut swept = 0;
        for k in 0..24 {
            let nb = at(0.10, 15.0 * k as f64);
            let w = m.world(&[&can, &nb]).expect("world");
            let mut still = crate::collision::CheckConfig::new(open).with_margin(0.0);
            still.grasp_target = Some(id(&w));
            if w.check(&q, &still).is_none()
                && let Some(hit) = closing_meets(&w, &q, open, id(&w))
            {
                assert_eq!(&*hit.b, "object_2", "{hit}");
                swept += 1;
            }
            // far from the hand (where the arm at the grasp keeps clear of it): never in the sweep
            let far = at(0.30, 15.0 * k as f64);
            let w = m.world(&[&can, &far]).expect("world");
            let mut still = crate::collision::CheckConfig::new(open).with_margin(CLOSING_MARGIN_M);
            still.grasp_target = Some(id(&w));
            if w.check(&q, &still).is_none() {
                assert_eq!(closing_meets(&w, &q, open, id(&w)), None);
            }
        }
        assert!(swept > 0, "some neighbour 10 cm away is in the fingers' sweep only");
    }

    #[test]
    fn a_path_through_a_new_object_is_caught_and_one_clear_of_it_is_not() {
        let m = motion();
        let a = JointVector::from_column_slice(&[0.0, -0.6, 0.0, -1.2, 0.0, -0.8, 0.0]);
        let b = JointVector::from_column_slice(&[0.9, -0.6, 0.0, -1.2, 0.0, -0.8, 0.0]);
        let path: Vec<JointVector> = (0..=20).map(|i| a + (b - a) * (i as f64 / 20.0)).collect();
        let hand = HandConfig { spread: 0.0, proximal: [0.3; 3] };
        // an object where the tcp passes half way
        let mid = fk(&m.arm, &path[10]).translation.vector;
        let hit = m.path_meets(&path, hand, &can_at(7, mid), None, 0.01).expect("the path runs through it");
        assert!(hit.contains("object_7"), "{hit}");
        // the same object 0.25 m above every tcp position of the path
        let above =
            Vec3::new(mid.x, mid.y, path.iter().map(|q| fk(&m.arm, q).translation.z).fold(0.0, f64::max) + 0.25);
        assert_eq!(m.path_meets(&path, hand, &can_at(8, above), None, 0.01), None);
        // and a path that stops short of it, in the same world
        assert_eq!(m.path_meets(&path[..3], hand, &can_at(7, mid), None, 0.01), None);
    }
}
