//! The two planning problems of the paper's flow (Fig. 9), for either planner:
//! [`plan_grasp`] (start → goal region φ < ε → straight approach along v onto the grasp point)
//! and [`plan_throw`] (grasp → straight lift → throw point, object carried). Each plans, re-plans
//! once on failure, then smooths (joint-space shortcuts, re-checked) and time-parameterises.
//!
//! The workspace planner grows two workspace trees ([`workspace_rrt_connect`]): one from the
//! start and one from the goal's collision-free IK solution (for the grasp the pre-grasp end of
//! the checked straight approach; for the throw the solution nearest the lifted start). Every
//! extension of either tree is the same gradient-projection step, whose null-space drive also
//! pulls the joints toward the posture at the other end (`posture_gain`): the arm is redundant,
//! and a tree that reaches the goal's tcp pose in another posture family (measured: the base
//! joint on the wrong side of its ±π limit for the carry to the bin) cannot finish. Nodes of the
//! two trees within `goal_link_radius` are linked by a straight joint motion whose tcp lies
//! within `max_tcp_deviation` of the straight line at three points. A start-tree node with
//! φ < ε still ends the search with its own final approach, as in the paper.
//!
//! Margins: tree and shortcut edges keep `margin` (1 cm) from everything; the final approach
//! segment, and edges that end within `approach_zone` of the pre-grasp point (where the hand has
//! to be as low as the grasp: the palm's lower edge is ~1 cm above the table for the jar), keep
//! `approach_margin` (4 mm) instead, and only there may the fingers touch the target object. A
//! collision (distance 0) is never accepted anywhere.

use super::goal_region::{GraspGoal, PhiParams, phi};
use super::path::{dedup, joint_path_length, recheck_dense, shortcut, tcp_cost, tcp_path_length};
use super::rrt::{ExtendFailure, Found, GoalCheck, RrtParams, RrtStats, workspace_rrt_connect};
use super::rrt_connect::{ConnectParams, rrt_connect};
use super::timing::{TimingParams, Trajectory, parameterize};
use crate::collision::{Carried, CheckConfig, Collision, CollisionWorld, DEFAULT_MARGIN, ObstacleId};
use crate::kinematics::{HandConfig, IkParams, IkTarget, StepMode, StepParams, fk, ik};
use crate::math::{JointVector, Pose, Rot, Vec3};
use rand::Rng;
use std::time::{Duration, Instant};

/// Which planner.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Planner {
    /// The paper's workspace RRT with a resolved-rate IK step per extension.
    Workspace,
    /// Joint-space RRT-Connect to IK goal configurations (baseline).
    Joint,
}

impl Planner {
    /// "workspace" or "joint".
    pub fn as_str(&self) -> &'static str {
        match self {
            Planner::Workspace => "workspace",
            Planner::Joint => "joint",
        }
    }
}

/// Every parameter of a plan, with documented defaults.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanParams {
    /// Workspace tree: step 5 cm, goal bias 0.2, 2000 iterations, greedy toward the goal.
    pub rrt: RrtParams,
    /// Joint tree: step 0.3 rad, 3000 iterations.
    pub connect: ConnectParams,
    /// Resolved-rate step of every extension and approach step.
    pub step: StepParams,
    /// Full IK solves (goal checks and the joint planner's goal configurations).
    pub ik: IkParams,
    /// Goal region φ < ε.
    pub phi: PhiParams,
    /// Safety margin of the tree, shortcuts and the carried object, m (1 cm).
    pub margin: f64,
    /// Margin of the final approach, the approach zone and the lift, m (4 mm).
    pub approach_margin: f64,
    /// Length of the final straight approach along v, m (5 cm).
    pub approach_distance: f64,
    /// Shortest approach accepted when a neighbour keeps the hand from backing off the full
    /// `approach_distance` from the grasp, m (1.5 cm).
    pub min_approach_distance: f64,
    /// Radius around the pre-grasp point within which `approach_margin` applies, m (10 cm).
    pub approach_zone: f64,
    /// Cartesian step of the approach and lift segments, m (5 mm).
    pub cartesian_step: f64,
    /// Height of the straight lift before the throw, m (10 cm).
    pub lift_height: f64,
    /// The carried orientation reaches the goal's this far (m) before the goal.
    pub orientation_blend: f64,
    /// Padding of the sampling box around start and goal, m (0.5).
    pub sample_pad: f64,
    /// Largest change of any joint in one extension, rad (1.5): a larger one is an IK jump.
    pub max_extension_joint_step: f64,
    /// Coherence of an edge: the tcp at the joint-space midpoint of a tree edge may lie at most
    /// this far from the midpoint of the workspace step, m (2 cm; 5 mm on straight segments).
    pub max_tcp_deviation: f64,
    /// Random shortcut attempts after the greedy pass.
    pub smoothing_iterations: usize,
    /// Wall-clock cap of the smoothing (no shortcut attempt starts later), 10 ms.
    pub smoothing_budget: Duration,
    /// Smoothing cost = tcp path length + this × joint path length, m/rad (0.05).
    pub smoothing_joint_weight: f64,
    /// Plans tried (the first plan and the re-plans): 2, as the paper.
    pub attempts: usize,
    /// Throw plans tried, one per throw orientation (the nearest first): 16. The throw pose has
    /// many orientations, each a different arm posture, and a tree that cannot reach one often
    /// reaches the next. Measured over `bench plan --n 200`'s throws before the partial lift
    /// ([`LIFT_FRACTIONS`]), 2 found 128 of 138 and 4 found 135 (the other 3 were lifts that
    /// failed); with it, 4 found 136. With closed-form collision boxes (a check 2.1 → 1.2 µs),
    /// `bench plan --n 200 --deterministic` workspace throws, 4 / 8 / 16 attempts: 136 / 137 /
    /// 138 of 138 (placement seed 2013), 139 / 142 / 142 of 142 (seed 7), 131 / 135 / 137 of 139
    /// (seed 11; one of the two left is a lift that fails). Only a throw that the earlier
    /// attempts could not plan takes the later ones, so every plan they found stays the same.
    pub throw_attempts: usize,
    /// Wall-clock budget of the whole plan, both attempts.
    pub time_budget: Duration,
    /// Throw goal tolerance: position, m.
    pub throw_tolerance_position: f64,
    /// Throw goal tolerance: rotation, rad.
    pub throw_tolerance_rotation: f64,
    /// Downward tilt of the tilted throw orientations, rad (20°).
    pub throw_tilt: f64,
    /// Roll of the hand about its approach axis at the throw point, rad (±90°: the grasped
    /// object's vertical axis turned horizontal, so it lands lying down and the bin fills
    /// flat; 0: released upright as grasped).
    pub throw_roll: f64,
    /// Hand for the approach.
    pub open_hand: HandConfig,
    /// Hand while carrying (fingers closed).
    pub carry_hand: HandConfig,
    /// Joint acceleration limit, rad/s².
    pub acceleration: f64,
    /// Controller period for the junction velocity jumps, s.
    pub corner_dt: f64,
    /// Random seeds tried per IK goal check (besides the start).
    pub ik_seeds: usize,
    /// Gain of the pull of each workspace tree toward the posture at the other end (the goal's
    /// IK solution, the start) in the null space of every extension (1; 0 disables it).
    pub posture_gain: f64,
    /// Largest null-space step per joint and resolved-rate iteration of that pull, rad (0.05).
    pub posture_max_step: f64,
    /// Nodes of the two workspace trees closer than this are tried with a straight joint motion
    /// (`joint_link`), m (0.3).
    pub goal_link_radius: f64,
}

impl Default for PlanParams {
    fn default() -> Self {
        Self {
            rrt: RrtParams::default(),
            connect: ConnectParams::default(),
            step: StepParams::default(),
            ik: IkParams::default(),
            phi: PhiParams::default(),
            margin: DEFAULT_MARGIN,
            approach_margin: 0.004,
            approach_distance: 0.05,
            min_approach_distance: 0.015,
            approach_zone: 0.10,
            cartesian_step: 0.005,
            lift_height: 0.10,
            orientation_blend: 0.15,
            sample_pad: 0.5,
            max_extension_joint_step: 1.5,
            max_tcp_deviation: 0.02,
            smoothing_iterations: 40,
            smoothing_budget: Duration::from_millis(10),
            smoothing_joint_weight: 0.05,
            attempts: 2,
            throw_attempts: 16,
            time_budget: Duration::from_millis(500),
            throw_tolerance_position: 0.01,
            throw_tolerance_rotation: 0.05,
            throw_tilt: 20f64.to_radians(),
            throw_roll: 90f64.to_radians(),
            open_hand: HandConfig::open(),
            carry_hand: HandConfig { spread: 0.0, proximal: [1.3; 3] },
            acceleration: super::timing::ARM_ACCELERATION,
            corner_dt: 0.01,
            ik_seeds: 12,
            posture_gain: 1.0,
            posture_max_step: 0.05,
            goal_link_radius: 0.3,
        }
    }
}

/// Random restarts per IK solve under [`PlanParams::deterministic`].
pub const DETERMINISTIC_IK_RESTARTS: usize = 20;

impl PlanParams {
    /// The defaults with no wall-clock budget (60 s caps that a plan never reaches): every
    /// search ends on its iteration, restart or attempt count, so the same problem and seed give
    /// the same plan on any machine and under any load. The closed loop plans with these.
    /// With the wall-clock cap out of the way, an IK goal with no solution would run its random
    /// restarts to the default cap of 100 000 (seconds per solve, minutes per plan: seen as
    /// 158 s of planning in one trial). The planner already tries 12 random seeds per grasp
    /// orientation; [`DETERMINISTIC_IK_RESTARTS`] restarts behind each is plenty.
    pub fn deterministic() -> Self {
        let mut p = Self::default();
        let far = Duration::from_secs(60);
        p.time_budget = far;
        p.smoothing_budget = far;
        p.ik.budget = far;
        p.ik.max_restarts = DETERMINISTIC_IK_RESTARTS;
        p
    }
}

/// The heights a straight lift after a grasp is tried at, as fractions of the height wanted,
/// in turn: a lift the arm cannot make in full (stretched out at the table's far side, the
/// elbow straightens before the top) is made to half or a quarter of it. Used by
/// [`plan_throw`]'s own lift and by the closed loop's lift.
pub const LIFT_FRACTIONS: [f64; 3] = [1.0, 0.5, 0.25];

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

/// Figures of one plan.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PlanStats {
    /// Wall time, ms.
    pub time_ms: f64,
    /// Tree iterations over all attempts.
    pub iterations: usize,
    /// Attempts made (1 or 2; a throw up to `PlanParams::throw_attempts`).
    pub attempts: usize,
    /// Joint-space length of the final path, rad.
    pub joint_path_length_rad: f64,
    /// tcp path length of the final path, m.
    pub tcp_path_length_m: f64,
    /// tcp path length before smoothing, m.
    pub raw_tcp_path_length_m: f64,
    /// Straight-line distance from the start tcp to the end tcp, m.
    pub straight_line_m: f64,
}

/// A found plan.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// Which planner made it.
    pub planner: Planner,
    /// Waypoints, start to end; the executed path is the straight joint segments between them.
    pub path: Vec<JointVector>,
    /// The check applied to each segment `path[k] → path[k+1]` (margins and allowances).
    pub segment_checks: Vec<CheckConfig>,
    /// Index of the waypoint where the straight approach starts (grasp) or the lift ends
    /// (throw).
    pub phase_index: usize,
    /// The time-parameterised trajectory.
    pub trajectory: Trajectory,
    /// The target tcp pose at the end.
    pub goal_pose: Pose,
    /// Figures.
    pub stats: PlanStats,
    /// Limits the trajectory was timed with.
    pub timing: TimingParams,
}

impl Plan {
    /// Joint angles at the end of the plan, rad.
    pub fn end(&self) -> JointVector {
        self.path[self.path.len() - 1]
    }

    /// The trajectory cut at [`Plan::phase_index`] into two rest-to-rest trajectories: (path to
    /// the pre-grasp node, straight approach) for a grasp, (lift, path to the throw point) for a
    /// throw. Same limits as [`Plan::trajectory`].
    pub fn split(&self) -> (Trajectory, Trajectory) {
        let k = self.phase_index.min(self.path.len() - 1);
        let a = parameterize(&self.path[..=k], &self.timing).unwrap_or_else(|_| self.trajectory.clone());
        let b = parameterize(&self.path[k..], &self.timing).unwrap_or_else(|_| self.trajectory.clone());
        (a, b)
    }

    /// Re-checks every segment with zero margin at the given resolutions (the segment's
    /// allowances kept); the first collision, if any, with its segment index.
    pub fn recheck(&self, world: &CollisionWorld, tcp_res: f64, joint_res: f64) -> Option<(usize, Collision)> {
        for (k, cfg) in self.segment_checks.iter().enumerate() {
            let seg = [self.path[k], self.path[k + 1]];
            if let Some((_, c)) = recheck_dense(world, &seg, &cfg.with_margin(0.0), tcp_res, joint_res) {
                return Some((k, c));
            }
        }
        None
    }
}

/// Why no plan.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum UnreachableReason {
    /// The target or start holds NaN/inf, a zero approach vector or a start outside the limits.
    InvalidInput,
    /// The target is farther from the shoulder than the arm reaches.
    OutsideWorkspace,
    /// The target lies inside an obstacle.
    InsideObstacle,
    /// The start configuration collides.
    StartInCollision,
    /// No IK solution of the goal pose (or the steps toward it never converged).
    Ik,
    /// Every IK solution of the goal collides, or the final approach/lift collides.
    Collision,
    /// Iteration or time budget spent without reaching the goal region.
    Budget,
}

impl UnreachableReason {
    /// Short machine-readable name.
    pub fn as_str(&self) -> &'static str {
        match self {
            Self::InvalidInput => "invalid_input",
            Self::OutsideWorkspace => "outside_workspace",
            Self::InsideObstacle => "inside_obstacle",
            Self::StartInCollision => "start_in_collision",
            Self::Ik => "ik",
            Self::Collision => "collision",
            Self::Budget => "budget",
        }
    }
}

/// No plan, with the reason and a sentence for people.
#[derive(Debug, Clone, PartialEq)]
pub struct Unreachable {
    /// Category.
    pub reason: UnreachableReason,
    /// Details (the colliding pair, the distance, the counts).
    pub detail: String,
    /// Figures (time, iterations).
    pub stats: PlanStats,
}

/// Outcome of a plan.
#[derive(Debug, Clone, PartialEq)]
pub enum PlanOutcome {
    /// A collision-free, time-parameterised path.
    Found(Box<Plan>),
    /// The target is unreachable.
    Unreachable(Unreachable),
}

// ---------------------------------------------------------------------------------------------

/// What a failed attempt learnt.
#[derive(Debug, Default, Clone)]
struct Failures {
    stats: RrtStats,
    timed_out: bool,
    last_collision: Option<Collision>,
    approach_ik: usize,
    approach_collision: usize,
    detail: String,
}

/// Margins of a problem: the tree's check, and the zone around a point with its own check.
#[derive(Debug, Clone, Copy)]
struct Checks {
    tree: CheckConfig,
    zone: Option<(Vec3, f64, CheckConfig)>,
}

impl Checks {
    fn for_tcp(&self, p: &Vec3) -> &CheckConfig {
        match &self.zone {
            Some((c, r, cfg)) if (p - c).norm() <= *r => cfg,
            _ => &self.tree,
        }
    }

    /// Check of an edge: the zone's when either end lies in it.
    fn for_edge(&self, pa: &Vec3, pb: &Vec3) -> &CheckConfig {
        match &self.zone {
            Some((c, r, cfg)) if (pa - c).norm() <= *r || (pb - c).norm() <= *r => cfg,
            _ => &self.tree,
        }
    }
}

/// Distance of the tcp at the joint-space midpoint of `qa → qb` from the midpoint of the
/// workspace step `pa → pb`, m.
fn deviation(world: &CollisionWorld, qa: &JointVector, qb: &JointVector, pa: &Vec3, pb: &Vec3) -> f64 {
    (tcp_of(world, &((qa + qb) * 0.5)) - (pa + pb) * 0.5).norm()
}

fn tcp_of(world: &CollisionWorld, q: &JointVector) -> Vec3 {
    fk(world.arm(), q).translation.vector
}

/// Straight Cartesian motion of the tcp from `q0` to `target` (position linear, orientation
/// slerped) in steps of at most `cartesian_step` m / 0.05 rad, each a resolved-rate step from the
/// previous joint vector; every joint motion checked with `cfg`. Returns the joint vectors after
/// `q0`.
fn cartesian_segment(
    world: &CollisionWorld,
    p: &PlanParams,
    q0: &JointVector,
    target: &Pose,
    cfg: &CheckConfig,
) -> Result<Vec<JointVector>, (ExtendFailure, Option<Collision>)> {
    match cartesian_partial(world, p, q0, target, cfg) {
        (path, None) => Ok(path),
        (_, Some(e)) => Err(e),
    }
}

/// [`cartesian_segment`] that keeps the steps made before a failure (and the failure).
#[allow(clippy::type_complexity)]
fn cartesian_partial(
    world: &CollisionWorld,
    p: &PlanParams,
    q0: &JointVector,
    target: &Pose,
    cfg: &CheckConfig,
) -> (Vec<JointVector>, Option<(ExtendFailure, Option<Collision>)>) {
    let arm = world.arm();
    let t0 = fk(arm, q0);
    let dp = target.translation.vector - t0.translation.vector;
    let ang = t0.rotation.angle_to(&target.rotation);
    let n = ((dp.norm() / p.cartesian_step.max(1e-4)).ceil() as usize).max((ang / 0.05).ceil() as usize).max(1);
    let mut out = Vec::with_capacity(n);
    let mut q = *q0;
    for k in 1..=n {
        let s = k as f64 / n as f64;
        let pose = Pose::from_parts(
            nalgebra::Translation3::from(t0.translation.vector + dp * s),
            t0.rotation.slerp(&target.rotation, s),
        );
        let o = ik::step_towards(arm, &q, &pose, StepMode::Pose, &p.step);
        if !o.within_limits || (!o.converged && o.hit_limit) {
            return (out, Some((ExtendFailure::Limits, None)));
        }
        let prev = t0.translation.vector + dp * ((k - 1) as f64 / n as f64);
        if !o.converged
            || (o.q - q).amax() > p.max_extension_joint_step
            || deviation(world, &q, &o.q, &prev, &pose.translation.vector) > p.max_tcp_deviation.min(0.005)
        {
            return (out, Some((ExtendFailure::Ik, None)));
        }
        if let Some(c) = world.check_motion(&q, &o.q, cfg) {
            return (out, Some((ExtendFailure::Collision, Some(c))));
        }
        q = o.q;
        out.push(q);
    }
    (out, None)
}

/// Carried orientation as a function of tcp position: `slerp(R_start, R_goal, λ(p))` with
/// `λ = clamp((D0 − |p − p_goal|) / (D0 − r), 0, 1)`, D0 the root's distance to the goal and r
/// the blend radius: the root has its own orientation, and within r of the goal the goal's.
struct OrientationField {
    r_start: Rot,
    r_goal: Rot,
    goal: Vec3,
    d0: f64,
    r: f64,
}

impl OrientationField {
    fn new(r_start: Rot, p_start: Vec3, r_goal: Rot, goal: Vec3, blend: f64) -> Self {
        let d0 = (p_start - goal).norm();
        Self { r_start, r_goal, goal, d0, r: blend.min(0.5 * d0) }
    }

    fn at(&self, p: &Vec3) -> Rot {
        let span = self.d0 - self.r;
        let lambda = if span <= 1e-9 { 1.0 } else { ((self.d0 - (p - self.goal).norm()) / span).clamp(0.0, 1.0) };
        self.r_start.slerp(&self.r_goal, lambda)
    }
}

/// Uniform samples in the box around `a` and `b`, padded.
fn box_sampler(a: Vec3, b: Vec3, pad: f64) -> impl FnMut(&mut dyn rand::RngCore) -> Vec3 {
    let lo = a.inf(&b) - Vec3::from_element(pad);
    let hi = a.sup(&b) + Vec3::from_element(pad);
    move |rng: &mut dyn rand::RngCore| {
        Vec3::new(rng.random_range(lo.x..hi.x), rng.random_range(lo.y..hi.y), rng.random_range(lo.z..hi.z))
    }
}

/// The goal test of a tree: `Ok(suffix)` to accept the node with a final segment (possibly
/// empty), `Err(None)` outside the region, `Err(Some(..))` in the region but unfinishable.
type GoalFn<'a> = dyn FnMut(&JointVector) -> Result<Vec<JointVector>, Option<(ExtendFailure, Option<Collision>)>> + 'a;

#[allow(clippy::too_many_arguments)]
fn workspace_attempt<R: Rng>(
    world: &CollisionWorld,
    p: &PlanParams,
    root: &JointVector,
    goal_pos: Vec3,
    goal_rot: Rot,
    checks: &Checks,
    goal_test: &mut GoalFn<'_>,
    goal_q: (JointVector, &[JointVector]),
    deadline: Instant,
    rng: &mut R,
    fails: &mut Failures,
) -> Option<(Vec<JointVector>, Vec<JointVector>)> {
    let arm = world.arm();
    let t_root = fk(arm, root);
    let pull = |q: JointVector| {
        (p.posture_gain > 0.0).then_some(ik::Posture { q, gain: p.posture_gain, max_step: p.posture_max_step })
    };
    // tree 0 (from the start) is pulled toward the goal's posture, tree 1 (from the goal) toward
    // the start's
    let (qg, suffix) = goal_q;
    let postures = [pull(qg), pull(*root)];
    let field =
        OrientationField::new(t_root.rotation, t_root.translation.vector, goal_rot, goal_pos, p.orientation_blend);
    let mut sampler = box_sampler(t_root.translation.vector, goal_pos, p.sample_pad);
    let last_collision: std::cell::RefCell<Option<Collision>> = std::cell::RefCell::new(None);
    let mut approach_ik = 0;
    let mut approach_collision = 0;
    let extend = |tree: usize, q: &JointVector, from: &Vec3, to: &Vec3| {
        let target = Pose::from_parts(nalgebra::Translation3::from(*to), field.at(to));
        let o = ik::step_towards_posture(arm, q, &target, StepMode::Pose, &p.step, postures[tree].as_ref());
        if !o.within_limits || (!o.converged && o.hit_limit) {
            return Err(ExtendFailure::Limits);
        }
        if !o.converged
            || (o.q - q).amax() > p.max_extension_joint_step
            || deviation(world, q, &o.q, from, to) > p.max_tcp_deviation
        {
            return Err(ExtendFailure::Ik);
        }
        let reached = tcp_of(world, &o.q);
        if let Some(c) = world.check_motion(q, &o.q, checks.for_edge(from, &reached)) {
            *last_collision.borrow_mut() = Some(c);
            return Err(ExtendFailure::Collision);
        }
        Ok((reached, o.q))
    };
    let goal = |_: &Vec3, q: &JointVector| match goal_test(q) {
        Ok(suffix) => GoalCheck::Accepted(suffix),
        Err(None) => GoalCheck::Outside,
        Err(Some((kind, c))) => {
            if kind == ExtendFailure::Collision {
                approach_collision += 1;
            } else {
                approach_ik += 1;
            }
            if c.is_some() {
                *last_collision.borrow_mut() = c;
            }
            GoalCheck::Rejected
        }
    };
    let r = workspace_rrt_connect(
        (t_root.translation.vector, *root),
        (tcp_of(world, &qg), qg),
        &p.rrt,
        Some(deadline),
        |rng: &mut R| sampler(rng),
        extend,
        goal,
        |qa, pa, qb, pb| {
            (pa - pb).norm() <= p.goal_link_radius && joint_link(world, p, qa, qb, pa, pb, checks.for_edge(pa, pb))
        },
        rng,
    );
    let found = r.found.map(|f| match f {
        Found::Goal(nodes, s) => (nodes.into_iter().map(|n| n.q).collect(), s),
        Found::Linked(nodes) => (nodes.into_iter().map(|n| n.q).collect(), suffix.to_vec()),
    });
    accumulate(fails, &r.stats, r.timed_out, last_collision.into_inner(), approach_ik, approach_collision);
    found
}

/// The tree's link to the goal's IK solution: a straight joint motion from a node `qa` (tcp at
/// `pa`) to `qb` (tcp at `pb`) whose joints move at most `max_extension_joint_step`, whose tcp
/// lies within `max_tcp_deviation` of the straight line at a quarter, half and three quarters
/// of the way (only there), and which is collision free with `cfg`.
fn joint_link(
    world: &CollisionWorld,
    p: &PlanParams,
    qa: &JointVector,
    qb: &JointVector,
    pa: &Vec3,
    pb: &Vec3,
    cfg: &CheckConfig,
) -> bool {
    if (qb - qa).amax() > p.max_extension_joint_step {
        return false;
    }
    let coherent = [0.25, 0.5, 0.75].iter().all(|&s| {
        let q = qa + (qb - qa) * s;
        (tcp_of(world, &q) - (pa + (pb - pa) * s)).norm() <= p.max_tcp_deviation
    });
    coherent && world.check_motion(qa, qb, cfg).is_none()
}

fn accumulate(f: &mut Failures, s: &RrtStats, timed_out: bool, c: Option<Collision>, ai: usize, ac: usize) {
    f.stats.iterations += s.iterations;
    f.stats.nodes += s.nodes;
    f.stats.ik_failures += s.ik_failures;
    f.stats.limit_failures += s.limit_failures;
    f.stats.collision_failures += s.collision_failures;
    f.stats.goal_rejections += s.goal_rejections;
    f.timed_out |= timed_out;
    if c.is_some() {
        f.last_collision = c;
    }
    f.approach_ik += ai;
    f.approach_collision += ac;
}

#[allow(clippy::too_many_arguments)]
fn joint_attempt<R: Rng>(
    world: &CollisionWorld,
    p: &PlanParams,
    root: &JointVector,
    goals: &[(JointVector, Vec<JointVector>)],
    checks: &Checks,
    deadline: Instant,
    rng: &mut R,
    fails: &mut Failures,
) -> Option<(Vec<JointVector>, Vec<JointVector>)> {
    let arm = world.arm();
    let (lo, hi) = (arm.lower(), arm.upper());
    let gq: Vec<JointVector> = goals.iter().map(|g| g.0).collect();
    let mut last_collision = None;
    let r = rrt_connect(
        root,
        &gq,
        &p.connect,
        Some(deadline),
        |rng: &mut R| JointVector::from_fn(|i, _| rng.random_range(lo[i]..hi[i])),
        |a, b| {
            let cfg = checks.for_edge(&tcp_of(world, a), &tcp_of(world, b));
            match world.check_motion(a, b, cfg) {
                None => true,
                Some(c) => {
                    last_collision = Some(c);
                    false
                }
            }
        },
        rng,
    );
    let stats = RrtStats {
        iterations: r.iterations,
        nodes: r.nodes,
        collision_failures: r.collision_failures,
        ..Default::default()
    };
    accumulate(fails, &stats, r.timed_out, last_collision, 0, 0);
    let path = r.path?;
    let end = path[path.len() - 1];
    let suffix = goals.iter().find(|g| g.0 == end).map(|g| g.1.clone()).unwrap_or_default();
    Some((path, suffix))
}

/// IK solutions of `pose`, checked with `cfg`: from the `seed`, then from random seeds.
/// Returns the collision-free solutions, or why there is none.
#[allow(clippy::too_many_arguments)]
fn ik_solutions<R: Rng>(
    world: &CollisionWorld,
    p: &PlanParams,
    pose: &Pose,
    seeds: &[JointVector],
    extra_random: usize,
    cfg: &CheckConfig,
    want: usize,
    deadline: Instant,
    rng: &mut R,
) -> Result<Vec<JointVector>, (UnreachableReason, String)> {
    let arm = world.arm();
    let (lo, hi) = (arm.lower(), arm.upper());
    let mut out: Vec<JointVector> = Vec::new();
    let mut converged = 0;
    let mut last: Option<Collision> = None;
    let mut all: Vec<JointVector> = seeds.to_vec();
    for _ in 0..extra_random {
        all.push(JointVector::from_fn(|i, _| rng.random_range(lo[i]..hi[i])));
    }
    for seed in &all {
        if Instant::now() >= deadline || out.len() >= want {
            break;
        }
        let o = ik::solve(arm, &IkTarget::Pose(*pose), seed, &p.ik, rng);
        if !o.converged || !arm.within_limits(&o.q) {
            continue;
        }
        converged += 1;
        match world.check(&o.q, cfg) {
            None => {
                if !out.iter().any(|q| (q - o.q).amax() < 1e-3) {
                    out.push(o.q);
                }
            }
            Some(c) => last = Some(c),
        }
    }
    if !out.is_empty() {
        return Ok(out);
    }
    if converged == 0 {
        Err((UnreachableReason::Ik, "no IK solution of the goal pose within the joint limits".into()))
    } else {
        let d = last.map(|c| format!("every IK solution collides, e.g. {c}")).unwrap_or_default();
        Err((UnreachableReason::Collision, d))
    }
}

/// `qs` and their collision-free twins (`ik::twins`: every joint axis and the tcp where the
/// solution has them), checked with `cfg`.
fn with_twins(world: &CollisionWorld, qs: &[JointVector], cfg: &CheckConfig) -> Vec<JointVector> {
    let mut out = qs.to_vec();
    for q in qs {
        out.extend(ik::twins(world.arm(), q).into_iter().filter(|t| world.check(t, cfg).is_none()));
    }
    out
}

/// `qs` nearest to `q` first (largest joint difference; equally near ones keep their order).
fn nearest_first(q: &JointVector, mut qs: Vec<JointVector>) -> Vec<JointVector> {
    qs.sort_by(|a, b| (a - q).amax().total_cmp(&(b - q).amax()));
    qs
}

fn elapsed_ms(t0: Instant) -> f64 {
    t0.elapsed().as_secs_f64() * 1e3
}

fn no_plan(
    reason: UnreachableReason,
    detail: impl Into<String>,
    t0: Instant,
    f: &Failures,
    attempts: usize,
) -> PlanOutcome {
    PlanOutcome::Unreachable(Unreachable {
        reason,
        detail: detail.into(),
        stats: PlanStats { time_ms: elapsed_ms(t0), iterations: f.stats.iterations, attempts, ..Default::default() },
    })
}

/// Reason after failed attempts.
fn classify(f: &Failures) -> (UnreachableReason, String) {
    let s = &f.stats;
    let counts = format!(
        "{} iterations, {} nodes; rejected extensions: {} IK, {} joint limits, {} collision; {} goal-region nodes could not finish ({} IK, {} collision){}",
        s.iterations,
        s.nodes,
        s.ik_failures,
        s.limit_failures,
        s.collision_failures,
        s.goal_rejections,
        f.approach_ik,
        f.approach_collision,
        if f.timed_out { "; time budget spent" } else { "" }
    );
    let counts = if f.detail.is_empty() { counts } else { format!("{counts}; {}", f.detail) };
    if s.goal_rejections > 0 && f.approach_collision >= f.approach_ik {
        let c = f.last_collision.as_ref().map(|c| format!(": {c}")).unwrap_or_default();
        return (UnreachableReason::Collision, format!("the final segment collides{c} ({counts})"));
    }
    if s.goal_rejections > 0 {
        return (UnreachableReason::Ik, format!("the final segment's IK steps fail ({counts})"));
    }
    (UnreachableReason::Budget, counts)
}

/// Joint vector finite and within the limits.
fn valid_start(world: &CollisionWorld, q: &JointVector) -> bool {
    q.iter().all(|x| x.is_finite()) && world.arm().within_limits(q)
}

/// Distance from the shoulder (joint 2's axis point) the tcp can reach, m, and that point.
fn reach(world: &CollisionWorld) -> (Vec3, f64) {
    let arm = world.arm();
    let f = crate::kinematics::fk_frames(arm, &JointVector::zeros());
    let shoulder = f.origins[1];
    // straight arm: the tcp's distance from the shoulder at the zero pose is the reach
    (shoulder, (f.tcp.translation.vector - shoulder).norm())
}

#[allow(clippy::too_many_arguments)]
fn finish<R: Rng>(
    world: &CollisionWorld,
    p: &PlanParams,
    planner: Planner,
    prefix: (Vec<JointVector>, CheckConfig),
    tree_path: Vec<JointVector>,
    checks: &Checks,
    suffix: (Vec<JointVector>, CheckConfig),
    goal_pose: Pose,
    t0: Instant,
    iterations: usize,
    attempts: usize,
    rng: &mut R,
) -> PlanOutcome {
    let arm = world.arm();
    let raw: Vec<JointVector> = prefix.0.iter().chain(tree_path.iter()).chain(suffix.0.iter()).copied().collect();
    let raw_tcp = tcp_path_length(arm, &raw, 0.005);
    let smoothed = shortcut(
        &dedup(&tree_path, 1e-9),
        p.smoothing_iterations,
        Some(Instant::now() + p.smoothing_budget),
        |a, b| world.check_motion(a, b, checks.for_edge(&tcp_of(world, a), &tcp_of(world, b))).is_none(),
        |a, b| tcp_cost(arm, a, b, p.smoothing_joint_weight),
        rng,
    );
    let mut path: Vec<JointVector> = Vec::new();
    let mut cfgs: Vec<CheckConfig> = Vec::new();
    let push = |path: &mut Vec<JointVector>, cfgs: &mut Vec<CheckConfig>, q: JointVector, cfg: CheckConfig| {
        if let Some(last) = path.last() {
            if (q - last).norm() <= 1e-12 {
                return;
            }
            cfgs.push(cfg);
        }
        path.push(q);
    };
    for q in &prefix.0 {
        push(&mut path, &mut cfgs, *q, prefix.1);
    }
    let phase_index_after_prefix = path.len().saturating_sub(1);
    for q in &smoothed {
        let cfg = match path.last() {
            Some(last) => *checks.for_edge(&tcp_of(world, last), &tcp_of(world, q)),
            None => checks.tree,
        };
        push(&mut path, &mut cfgs, *q, cfg);
    }
    let approach_index = path.len().saturating_sub(1);
    for q in &suffix.0 {
        push(&mut path, &mut cfgs, *q, suffix.1);
    }
    if path.len() == 1 {
        path.push(path[0]);
        cfgs.push(checks.tree);
    }
    let mut timing = TimingParams::for_arm(arm);
    timing.max_acceleration = JointVector::from_element(p.acceleration);
    timing.corner_dt = p.corner_dt;
    let trajectory = match parameterize(&path, &timing) {
        Ok(t) => t,
        Err(e) => {
            return no_plan(UnreachableReason::InvalidInput, e.to_string(), t0, &Failures::default(), attempts);
        }
    };
    let start_tcp = tcp_of(world, &path[0]);
    let end_tcp = tcp_of(world, &path[path.len() - 1]);
    let stats = PlanStats {
        time_ms: elapsed_ms(t0),
        iterations,
        attempts,
        joint_path_length_rad: joint_path_length(&path),
        tcp_path_length_m: tcp_path_length(arm, &path, 0.005),
        raw_tcp_path_length_m: raw_tcp,
        straight_line_m: (end_tcp - start_tcp).norm(),
    };
    let phase_index = if prefix.0.is_empty() { approach_index } else { phase_index_after_prefix };
    PlanOutcome::Found(Box::new(Plan {
        planner,
        path,
        segment_checks: cfgs,
        phase_index,
        trajectory,
        goal_pose,
        stats,
        timing,
    }))
}

/// Checks of a grasp: tree (margin, open hand), zone and approach (approach margin; the
/// approach lets the fingers touch the target).
fn grasp_checks(p: &PlanParams, goal: &GraspGoal, target: Option<ObstacleId>, standoff: f64) -> (Checks, CheckConfig) {
    let tree = CheckConfig::new(p.open_hand).with_margin(p.margin);
    let zone = tree.with_margin(p.approach_margin);
    let mut approach = zone;
    approach.grasp_target = target;
    let pre = goal.pre_grasp_point(standoff);
    (Checks { tree, zone: Some((pre, p.approach_zone, zone)) }, approach)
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
) -> Result<Vec<(usize, JointVector)>, (UnreachableReason, String)> {
    grasp_solutions(world, start, goal, target, params, random_seeds, 1, rng)
}

/// Up to `want` collision-free IK solutions of the grasp pose per roll (index into
/// `goal.orientations()`), with the approach's check; or why there is none.
#[allow(clippy::too_many_arguments)]
fn grasp_solutions<R: Rng>(
    world: &CollisionWorld,
    start: &JointVector,
    goal: &GraspGoal,
    target: Option<ObstacleId>,
    params: &PlanParams,
    random_seeds: usize,
    want: usize,
    rng: &mut R,
) -> Result<Vec<(usize, JointVector)>, (UnreachableReason, String)> {
    if !goal.is_valid() || !valid_start(world, start) {
        return Err((UnreachableReason::InvalidInput, "non-finite target or start".into()));
    }
    let (_, approach) = grasp_checks(params, goal, target, params.approach_distance);
    let deadline = Instant::now() + params.time_budget;
    let mut out = Vec::new();
    let mut last = (UnreachableReason::Ik, String::new());
    for (r, rot) in goal.orientations().iter().enumerate() {
        match ik_solutions(
            world,
            params,
            &goal.grasp_pose(rot),
            &[*start],
            random_seeds,
            &approach,
            want,
            deadline,
            rng,
        ) {
            Ok(qs) => out.extend(qs.into_iter().map(|q| (r, q))),
            Err(e) => {
                if e.0 == UnreachableReason::Collision || last.1.is_empty() {
                    last = e;
                }
            }
        }
    }
    if out.is_empty() { Err(last) } else { Ok(out) }
}

/// How far (m) the hand backs off from the grasp solution `q` straight along −v (up to
/// `approach_distance`, orientation `rot`, checked with `cfg`), the joint path of the way back
/// (grasp side first), and why it stopped short, if it did.
#[allow(clippy::type_complexity)]
fn back_off(
    world: &CollisionWorld,
    p: &PlanParams,
    q: &JointVector,
    goal: &GraspGoal,
    rot: &Rot,
    cfg: &CheckConfig,
) -> (f64, Vec<JointVector>, Option<(ExtendFailure, Option<Collision>)>) {
    let back = Pose::from_parts(nalgebra::Translation3::from(goal.pre_grasp_point(p.approach_distance)), *rot);
    let (retreat, fail) = cartesian_partial(world, p, q, &back, cfg);
    let n = (p.approach_distance / p.cartesian_step.max(1e-4)).ceil().max(1.0);
    (p.approach_distance * retreat.len() as f64 / n, retreat, fail)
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
) -> Result<(), (UnreachableReason, String)> {
    let qs = grasp_solutions(world, start, goal, target, params, random_seeds, 4, rng)?;
    let (_, approach) = grasp_checks(params, goal, target, params.approach_distance);
    let rots = goal.orientations();
    if qs
        .iter()
        .any(|(r, q)| back_off(world, params, q, goal, &rots[*r], &approach).0 + 1e-9 >= params.min_approach_distance)
    {
        return Ok(());
    }
    Err((
        UnreachableReason::Collision,
        format!("the hand cannot back off {:.3} m from the grasp along -v", params.min_approach_distance),
    ))
}

/// Plans from `req.start` to the grasp (see the module docs).
pub fn plan_grasp<R: Rng>(
    world: &CollisionWorld,
    req: &GraspRequest,
    planner: Planner,
    p: &PlanParams,
    rng: &mut R,
) -> PlanOutcome {
    let t0 = Instant::now();
    let deadline = t0 + p.time_budget;
    let arm = world.arm();
    let none = Failures::default();
    let goal = req.goal;
    if !goal.is_valid() {
        return no_plan(
            UnreachableReason::InvalidInput,
            "the grasp point, approach or feature point is not finite, or the approach is zero",
            t0,
            &none,
            0,
        );
    }
    if !valid_start(world, &req.start) {
        return no_plan(
            UnreachableReason::InvalidInput,
            "the start holds NaN or lies outside the joint limits",
            t0,
            &none,
            0,
        );
    }
    let (shoulder, r) = reach(world);
    let pre = goal.pre_grasp_point(p.approach_distance);
    for (what, x) in [("grasp point", goal.grasp_point), ("pre-grasp point", pre)] {
        let d = (x - shoulder).norm();
        if d > r {
            return no_plan(
                UnreachableReason::OutsideWorkspace,
                format!("the {what} is {d:.3} m from the shoulder; the arm reaches {r:.3} m"),
                t0,
                &none,
                0,
            );
        }
    }
    let target_name = req.target.map(|t| world.obstacle_name(t).to_string());
    if let Some(name) = world.point_in_obstacle(&goal.grasp_point, 1e-6).filter(|n| Some(n.to_string()) != target_name)
    {
        return no_plan(
            UnreachableReason::InsideObstacle,
            format!("the grasp point lies inside '{name}'"),
            t0,
            &none,
            0,
        );
    }
    let (checks0, approach_cfg) = grasp_checks(p, &goal, req.target, p.approach_distance);
    let start_tcp = tcp_of(world, &req.start);
    if let Some(c) = world.check(&req.start, checks0.for_tcp(&start_tcp)) {
        return no_plan(UnreachableReason::StartInCollision, format!("the start collides: {c}"), t0, &none, 0);
    }
    // goal check: which grasp orientations admit a collision-free IK solution, and how far the
    // hand can back off from there along -v (the standoff of the final approach)
    let rots = goal.orientations();
    let start_rot = fk(arm, &req.start).rotation;
    let mut order = [0usize, 1];
    if start_rot.angle_to(&rots[1]) < start_rot.angle_to(&rots[0]) {
        order = [1, 0];
    }
    struct Candidate {
        rot: Rot,
        standoff: f64,
        /// Joint path of the straight approach, pre-grasp first, the grasp solution last.
        approach: Vec<JointVector>,
    }
    let mut cands: Vec<Candidate> = Vec::new();
    let mut why = (UnreachableReason::Ik, String::from("no IK solution of the grasp pose"));
    for &r in &order {
        let grasp_pose = goal.grasp_pose(&rots[r]);
        match ik_solutions(world, p, &grasp_pose, &[req.start], p.ik_seeds, &approach_cfg, 1, deadline, rng) {
            Ok(qs) => {
                let (standoff, retreat, fail) = back_off(world, p, &qs[0], &goal, &rots[r], &approach_cfg);
                if standoff + 1e-9 < p.min_approach_distance {
                    let c = fail.and_then(|f| f.1).map(|c| format!(": {c}")).unwrap_or_default();
                    why = (
                        UnreachableReason::Collision,
                        format!("the hand cannot back off {:.3} m from the grasp along -v{c}", p.min_approach_distance),
                    );
                    continue;
                }
                let mut approach: Vec<JointVector> = retreat.iter().rev().copied().collect();
                approach.push(qs[0]);
                cands.push(Candidate { rot: rots[r], standoff, approach });
            }
            Err(e) => {
                if e.0 == UnreachableReason::Collision || why.0 != UnreachableReason::Collision {
                    why = e;
                }
            }
        }
    }
    if cands.is_empty() {
        return no_plan(why.0, why.1, t0, &none, 0);
    }
    // the longest approach first
    cands.sort_by(|a, b| b.standoff.total_cmp(&a.standoff));
    let mut fails = Failures::default();
    let attempts = p.attempts.max(1);
    for attempt in 0..attempts {
        let now = Instant::now();
        if now >= deadline {
            fails.timed_out = true;
            break;
        }
        let left = deadline - now;
        let attempt_deadline = now + left / (attempts - attempt) as u32;
        let cand = &cands[attempt % cands.len()];
        let rot = cand.rot;
        let standoff = cand.standoff;
        let pre = goal.pre_grasp_point(standoff);
        let (checks, _) = grasp_checks(p, &goal, req.target, standoff);
        let grasp_pose = goal.grasp_pose(&rot);
        let found = match planner {
            Planner::Workspace => {
                let mut goal_test = |q: &JointVector| {
                    let t = fk(arm, q);
                    if phi(&t, &goal, standoff, &p.phi) >= p.phi.epsilon {
                        return Err(None);
                    }
                    cartesian_segment(world, p, q, &grasp_pose, &approach_cfg).map_err(Some)
                };
                // the tree from the goal grows from the pre-grasp end of the checked approach
                cand.approach.split_first().and_then(|(q_pre, rest)| {
                    workspace_attempt(
                        world,
                        p,
                        &req.start,
                        pre,
                        rot,
                        &checks,
                        &mut goal_test,
                        (*q_pre, rest),
                        attempt_deadline,
                        rng,
                        &mut fails,
                    )
                })
            }
            Planner::Joint => {
                // the goal: the pre-grasp end of the backed-off approach
                let q_pre = cand.approach[0];
                let suffix: Vec<JointVector> = cand.approach[1..].to_vec();
                joint_attempt(world, p, &req.start, &[(q_pre, suffix)], &checks, attempt_deadline, rng, &mut fails)
            }
        };
        if let Some((tree_path, suffix)) = found {
            return finish(
                world,
                p,
                planner,
                (Vec::new(), checks.tree),
                tree_path,
                &checks,
                (suffix, approach_cfg),
                grasp_pose,
                t0,
                fails.stats.iterations,
                attempt + 1,
                rng,
            );
        }
    }
    let (reason, detail) = classify(&fails);
    no_plan(reason, detail, t0, &fails, attempts)
}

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

/// Plans from the grasp to the throw point with the object carried (see the module docs).
pub fn plan_throw<R: Rng>(
    world: &CollisionWorld,
    req: &ThrowRequest,
    planner: Planner,
    p: &PlanParams,
    rng: &mut R,
) -> PlanOutcome {
    let t0 = Instant::now();
    let deadline = t0 + p.time_budget;
    let arm = world.arm();
    let none = Failures::default();
    let g = req.goal;
    let finite = crate::math::all_finite(&[g.point.x, g.point.y, g.point.z])
        && g.approach.is_none_or(|a| crate::math::all_finite(&[a.x, a.y, a.z]) && a.norm() > 1e-9);
    if !finite {
        return no_plan(UnreachableReason::InvalidInput, "the throw point or approach is not finite", t0, &none, 0);
    }
    if !valid_start(world, &req.start) {
        return no_plan(
            UnreachableReason::InvalidInput,
            "the start holds NaN or lies outside the joint limits",
            t0,
            &none,
            0,
        );
    }
    let (shoulder, r) = reach(world);
    let d = (g.point - shoulder).norm();
    if d > r {
        return no_plan(
            UnreachableReason::OutsideWorkspace,
            format!("the throw point is {d:.3} m from the shoulder; the arm reaches {r:.3} m"),
            t0,
            &none,
            0,
        );
    }
    if let Some(name) = world.point_in_obstacle(&g.point, 1e-6) {
        return no_plan(
            UnreachableReason::InsideObstacle,
            format!("the throw point lies inside '{name}'"),
            t0,
            &none,
            0,
        );
    }
    let mut carry = CheckConfig::new(p.carry_hand).with_margin(p.margin);
    carry.carried = req.carried;
    let mut lift_cfg = carry.with_margin(p.approach_margin);
    lift_cfg.carried_support = req.support;
    if let Some(c) = world.check(&req.start, &lift_cfg) {
        return no_plan(UnreachableReason::StartInCollision, format!("the start collides: {c}"), t0, &none, 0);
    }
    let t_start = fk(arm, &req.start);
    // the lift at each of LIFT_FRACTIONS of its height in turn; the tree starts wherever it ends
    // and keeps its margin from the table
    let mut lift = Ok(Vec::new());
    if p.lift_height > 0.0 {
        for h in LIFT_FRACTIONS.map(|f| f * p.lift_height) {
            let lifted = Pose::from_parts(
                nalgebra::Translation3::from(t_start.translation.vector + Vec3::z() * h),
                t_start.rotation,
            );
            lift = cartesian_segment(world, p, &req.start, &lifted, &lift_cfg);
            if lift.is_ok() {
                break;
            }
        }
    }
    let lift = match lift {
        Ok(s) => s,
        Err((k, c)) => {
            let reason =
                if k == ExtendFailure::Collision { UnreachableReason::Collision } else { UnreachableReason::Ik };
            let c = c.map(|c| format!(": {c}")).unwrap_or_default();
            return no_plan(
                reason,
                format!("the lift off the support fails, even at a quarter of its height{c}"),
                t0,
                &none,
                0,
            );
        }
    };
    let root = lift.last().copied().unwrap_or(req.start);
    let mut prefix = vec![req.start];
    prefix.extend(lift.iter().copied());
    let checks = Checks { tree: carry, zone: None };
    let root_rot = fk(arm, &root).rotation;
    let rots = throw_orientations(world, &g, &root_rot, p.throw_tilt, p.throw_roll);
    let mut why = (UnreachableReason::Ik, String::from("no throw orientation within the arm's reach"));
    // each attempt takes the next orientation with IK solutions: from the lifted start and from 4
    // random seeds, up to 6 (the trees' goal is the one nearest the start, twins included), found
    // when its attempt comes; when fewer orientations have solutions than there are attempts,
    // those are tried again in turn
    let (random_seeds, want) = (4, 6);
    let attempts = p.throw_attempts.max(1);
    let mut feasible: Vec<(usize, Vec<JointVector>)> = Vec::new();
    let mut next_rot = 0;
    let mut fails = Failures::default();
    for attempt in 0..attempts {
        let now = Instant::now();
        if now >= deadline {
            fails.timed_out = true;
            break;
        }
        let attempt_deadline = now + (deadline - now) / (attempts - attempt) as u32;
        let mut fresh = None;
        while fresh.is_none() && next_rot < rots.len() && Instant::now() < deadline {
            let pose = Pose::from_parts(nalgebra::Translation3::from(g.point), rots[next_rot]);
            match ik_solutions(world, p, &pose, &[root], random_seeds, &carry, want, deadline, rng) {
                Ok(qs) => {
                    feasible.push((next_rot, qs));
                    fresh = Some(feasible.len() - 1);
                }
                Err(e) => {
                    if e.0 == UnreachableReason::Collision || why.0 != UnreachableReason::Collision {
                        why = e;
                    }
                }
            }
            next_rot += 1;
        }
        if feasible.is_empty() {
            return no_plan(why.0, why.1, t0, &none, 0);
        }
        let (ri, qs) = &feasible[fresh.unwrap_or(attempt % feasible.len())];
        let rot = rots[*ri];
        let goal_pose = Pose::from_parts(nalgebra::Translation3::from(g.point), rot);
        let found = match planner {
            Planner::Workspace => {
                let mut goal_test = |q: &JointVector| {
                    let t = fk(arm, q);
                    if (t.translation.vector - g.point).norm() <= p.throw_tolerance_position
                        && t.rotation.angle_to(&rot) <= p.throw_tolerance_rotation
                    {
                        // the goal region's node, then straight onto the throw pose itself
                        cartesian_segment(world, p, q, &goal_pose, &carry).map_err(Some)
                    } else {
                        Err(None)
                    }
                };
                // the tree from the goal grows from the throw solution nearest the lifted start,
                // among the solutions and their twins (the same arm, some roll turned by π)
                nearest_first(&root, with_twins(world, qs, &carry)).first().copied().and_then(|q_goal| {
                    workspace_attempt(
                        world,
                        p,
                        &root,
                        g.point,
                        rot,
                        &checks,
                        &mut goal_test,
                        (q_goal, &[]),
                        attempt_deadline,
                        rng,
                        &mut fails,
                    )
                })
            }
            Planner::Joint => {
                // the 3 solutions nearest the lifted start, twins included
                let goals: Vec<(JointVector, Vec<JointVector>)> = nearest_first(&root, with_twins(world, qs, &carry))
                    .into_iter()
                    .take(3)
                    .map(|q| (q, Vec::new()))
                    .collect();
                joint_attempt(world, p, &root, &goals, &checks, attempt_deadline, rng, &mut fails)
            }
        };
        if let Some((tree_path, suffix)) = found {
            return finish(
                world,
                p,
                planner,
                (prefix, lift_cfg),
                tree_path,
                &checks,
                (suffix, carry),
                goal_pose,
                t0,
                fails.stats.iterations,
                attempt + 1,
                rng,
            );
        }
    }
    let (reason, detail) = classify(&fails);
    no_plan(reason, detail, t0, &fails, attempts)
}

/// Straight Cartesian lift of the tcp by `dz` metres (orientation kept), carrying `carried`
/// (which may touch `support`), checked with the approach margin: the first motion after a
/// grasp. Its own plan (no tree); `phase_index` = the end.
pub fn plan_lift(
    world: &CollisionWorld,
    start: &JointVector,
    dz: f64,
    carried: Option<Carried>,
    support: Option<ObstacleId>,
    p: &PlanParams,
) -> PlanOutcome {
    let t0 = Instant::now();
    let none = Failures::default();
    if !valid_start(world, start) || !dz.is_finite() {
        return no_plan(UnreachableReason::InvalidInput, "the start or the lift height is not finite", t0, &none, 0);
    }
    let mut cfg = CheckConfig::new(p.carry_hand).with_margin(p.approach_margin);
    cfg.carried = carried;
    cfg.carried_support = support;
    if carried.is_none() {
        cfg.hand = p.open_hand;
    }
    if let Some(c) = world.check(start, &cfg) {
        return no_plan(UnreachableReason::StartInCollision, format!("the start collides: {c}"), t0, &none, 0);
    }
    let t = fk(world.arm(), start);
    let goal = Pose::from_parts(nalgebra::Translation3::from(t.translation.vector + Vec3::z() * dz), t.rotation);
    match cartesian_segment(world, p, start, &goal, &cfg) {
        Ok(seg) => finish_straight(world, p, start, seg, cfg, goal, t0),
        Err((k, c)) => {
            let reason =
                if k == ExtendFailure::Collision { UnreachableReason::Collision } else { UnreachableReason::Ik };
            let c = c.map(|c| format!(": {c}")).unwrap_or_default();
            no_plan(reason, format!("the straight lift fails{c}"), t0, &none, 1)
        }
    }
}

/// The plan of one straight Cartesian segment `seg` from `start` (no tree), checked with `cfg`:
/// the lift and the escape.
fn finish_straight(
    world: &CollisionWorld,
    p: &PlanParams,
    start: &JointVector,
    seg: Vec<JointVector>,
    cfg: CheckConfig,
    goal: Pose,
    t0: Instant,
) -> PlanOutcome {
    let checks = Checks { tree: cfg, zone: None };
    let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(0);
    let mut q = vec![*start];
    q.extend(seg);
    finish(world, p, Planner::Workspace, (q, cfg), Vec::new(), &checks, (Vec::new(), cfg), goal, t0, 0, 1, &mut rng)
}

/// Lengths of the straight escapes [`plan_escape`] tries, m, with their directions: up, back
/// out along the tool axis, both at once, and further up.
const ESCAPES: [(f64, f64, f64); 4] = [(0.05, 1.0, 0.0), (0.05, 0.0, 1.0), (0.07, 1.0, 1.0), (0.10, 1.0, 0.0)];

/// A short straight move of the tcp (orientation kept) out of a start that touches nothing but
/// lies within `margin` of something: a reach stopped short of an object seen late, a hand
/// beside a neighbour after a failed grasp. The moves of `ESCAPES` (5 cm up, 5 cm back along
/// the tool axis, 7 cm up and back, 10 cm up) are tried in order, each checked with no margin
/// (hand `hand`, carrying `carried`); the first whose end is clear with `margin` is the plan.
/// A start that touches something with no margin is refused (StartInCollision), one no move
/// frees too (Collision). The caller calls it for a start within the margin only.
pub fn plan_escape(
    world: &CollisionWorld,
    start: &JointVector,
    hand: HandConfig,
    carried: Option<Carried>,
    margin: f64,
    p: &PlanParams,
) -> PlanOutcome {
    let t0 = Instant::now();
    let none = Failures::default();
    if !valid_start(world, start) || !margin.is_finite() {
        return no_plan(UnreachableReason::InvalidInput, "the start or the margin is not finite", t0, &none, 0);
    }
    let mut tight = CheckConfig::new(hand).with_margin(0.0);
    tight.carried = carried;
    let full = tight.with_margin(margin);
    if let Some(c) = world.check(start, &tight) {
        return no_plan(UnreachableReason::StartInCollision, format!("the start touches: {c}"), t0, &none, 0);
    }
    let t = fk(world.arm(), start);
    let back = -(t.rotation * Vec3::z());
    let mut last: Option<Collision> = world.check(start, &full);
    let mut moves: Vec<Vec3> = Vec::new();
    for (len, up, bk) in ESCAPES {
        let d = Vec3::z() * up + back * bk;
        if let Some(d) = d.try_normalize(1e-9) {
            moves.push(d * len);
        }
    }
    for d in &moves {
        let goal = Pose::from_parts(nalgebra::Translation3::from(t.translation.vector + d), t.rotation);
        match cartesian_segment(world, p, start, &goal, &tight) {
            Ok(seg) => {
                let end = seg.last().copied().unwrap_or(*start);
                if let Some(c) = world.check(&end, &full) {
                    last = Some(c);
                    continue;
                }
                return finish_straight(world, p, start, seg, tight, goal, t0);
            }
            Err((_, c)) => last = c.or(last),
        }
    }
    let c = last.map(|c| format!(" (e.g. {c})")).unwrap_or_default();
    no_plan(
        UnreachableReason::Collision,
        format!("no straight move of 5-10 cm up or back takes the start out of the margin{c}"),
        t0,
        &none,
        moves.len(),
    )
}

/// Plans to a joint configuration `goal` (e.g. back to the zero pose), with joint-space
/// RRT-Connect whatever the planner (the goal is a configuration, not a tcp pose; a workspace
/// tree would reach the pose in another arm configuration). `carried` as in [`plan_throw`].
pub fn plan_to_joints<R: Rng>(
    world: &CollisionWorld,
    start: &JointVector,
    goal: &JointVector,
    carried: Option<Carried>,
    p: &PlanParams,
    rng: &mut R,
) -> PlanOutcome {
    let t0 = Instant::now();
    let deadline = t0 + p.time_budget;
    let none = Failures::default();
    if !valid_start(world, start) || !valid_start(world, goal) {
        return no_plan(
            UnreachableReason::InvalidInput,
            "the start or goal holds NaN or lies outside the joint limits",
            t0,
            &none,
            0,
        );
    }
    let mut cfg = CheckConfig::new(if carried.is_some() { p.carry_hand } else { p.open_hand }).with_margin(p.margin);
    cfg.carried = carried;
    if let Some(c) = world.check(start, &cfg) {
        return no_plan(UnreachableReason::StartInCollision, format!("the start collides: {c}"), t0, &none, 0);
    }
    if let Some(c) = world.check(goal, &cfg) {
        return no_plan(UnreachableReason::Collision, format!("the goal collides: {c}"), t0, &none, 0);
    }
    let checks = Checks { tree: cfg, zone: None };
    let mut fails = Failures::default();
    let attempts = p.attempts.max(1);
    for attempt in 0..attempts {
        let now = Instant::now();
        if now >= deadline {
            fails.timed_out = true;
            break;
        }
        let attempt_deadline = now + (deadline - now) / (attempts - attempt) as u32;
        if let Some((path, _)) =
            joint_attempt(world, p, start, &[(*goal, Vec::new())], &checks, attempt_deadline, rng, &mut fails)
        {
            let pose = fk(world.arm(), goal);
            return finish(
                world,
                p,
                Planner::Joint,
                (Vec::new(), cfg),
                path,
                &checks,
                (Vec::new(), cfg),
                pose,
                t0,
                fails.stats.iterations,
                attempt + 1,
                rng,
            );
        }
    }
    let (reason, detail) = classify(&fails);
    no_plan(reason, detail, t0, &fails, attempts)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::collision::{Obstacle, load_workcell};
    use crate::kinematics::ArmModel;
    use crate::planning::side_grasp;
    use rand::SeedableRng;

    fn world(objects: &[Obstacle]) -> CollisionWorld {
        let root = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"));
        let arm = ArmModel::from_urdf_file(root.join("models/powercube_lwa3_bh8.urdf")).expect("urdf");
        let mut all = load_workcell(root.join(crate::collision::DEFAULT_WORKCELL)).expect("workcell");
        all.extend(objects.iter().cloned());
        CollisionWorld::new(&arm, &all).expect("world")
    }

    /// The paper's problem (a chips can at its grasp point, a jar beside it; then the throw with
    /// the can carried), both planners, iteration budgets only: each finds a path that a dense
    /// re-check (2 mm of tcp, 1 mrad of joint) finds free, ending on the goal pose.
    #[test]
    fn both_planners_solve_the_papers_grasp_and_throw_with_rechecked_paths() {
        let can = Obstacle::upright_cylinder("target", -0.587, -0.260, 0.530, 0.0375, 0.23);
        let jar = Obstacle::upright_cylinder("other", -0.75, -0.05, 0.530, 0.0425, 0.11);
        let w = world(&[can.clone(), jar]);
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
        let w = world(&[jar.clone(), other]);
        let target = w.obstacle_id("target");
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        assert!(grasp_feasible(&w, &start, &goal, target, &p, 16, &mut rng).is_ok());
        let no = grasp_approach_feasible(&w, &start, &goal, target, &p, 16, &mut rng);
        assert!(matches!(&no, Err((UnreachableReason::Collision, d)) if d.contains("back off")), "{no:?}");
        for planner in [Planner::Workspace, Planner::Joint] {
            let req = GraspRequest { start, goal, target };
            let out = plan_grasp(&w, &req, planner, &p, &mut rng);
            assert!(matches!(out, PlanOutcome::Unreachable(_)), "{planner:?} found a plan");
        }
        let alone = world(&[jar]);
        let target = alone.obstacle_id("target");
        assert!(grasp_approach_feasible(&alone, &start, &goal, target, &p, 16, &mut rng).is_ok());
    }

    /// The two-tree link keeps the tcp near the straight line: a joint motion that swings the
    /// tcp away from it is refused, a short one along it is taken.
    #[test]
    fn the_joint_link_refuses_an_incoherent_tcp_path() {
        let w = world(&[]);
        let p = PlanParams::default();
        let cfg = CheckConfig::new(p.open_hand).with_margin(p.margin);
        let qa = JointVector::from_column_slice(&[0.3, -0.4, 0.0, -0.8, 0.0, -0.4, 0.0]);
        let near = qa + JointVector::from_element(0.02);
        let (pa, pn) = (tcp_of(&w, &qa), tcp_of(&w, &near));
        assert!(joint_link(&w, &p, &qa, &near, &pa, &pn, &cfg));
        // the base joint swung 1.2 rad and back: same ends in the tcp's terms, a long arc between
        let swung = qa + JointVector::from_column_slice(&[1.2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        let ps = tcp_of(&w, &swung);
        assert!(!joint_link(&w, &p, &qa, &swung, &pa, &ps, &cfg), "arc of {:.3} m", (ps - pa).norm());
    }
}
