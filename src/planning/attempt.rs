//! One planning attempt from a root to a goal's IK solution, by either planner: the two
//! workspace trees (every extension a gradient-projection step, the orientation carried as a
//! function of tcp position, trees linked by coherent straight joint motions) or the joint-space
//! RRT-Connect; and the goal IK solutions the trees grow toward. Metres, radians.
//!
//! The workspace trees grow from the start and from the goal's collision-free IK solution (for
//! the grasp the pre-grasp end of the checked straight approach; for the throw the solution
//! nearest the lifted start). The null-space drive of every extension also pulls the joints
//! toward the posture at the other end (`posture_gain`): the arm is redundant, and a tree that
//! reaches the goal's tcp pose in another posture family (the base joint on the wrong side of
//! its ±π limit for the carry to the bin) cannot finish. Nodes of the two trees within
//! `goal_link_radius` are linked by a straight joint motion whose tcp lies within
//! `max_tcp_deviation` of the straight line at three points. A start-tree node that passes the
//! goal test still ends the search with its own final segment, as in the paper.

use super::PlanParams;
use super::cartesian::{SegmentFailure, deviation, tcp_of};
use super::outcome::{Failures, Infeasible, UnreachableReason};
use super::rrt::{Bounds, ExtendFailure, Found, GoalCheck, Root, RrtStats, workspace_rrt_connect};
use super::rrt_connect::rrt_connect;
use crate::collision::{CheckConfig, Collision, CollisionWorld};
use crate::kinematics::{IkTarget, StepMode, fk, ik};
use crate::math::{JointVector, Pose, Rot, Vec3};
use rand::Rng;
use std::cell::RefCell;
use std::time::Instant;

/// A ball around a point with its own check: edges with an end within `radius` of `center`
/// are checked with `check`.
#[derive(Debug, Clone, Copy)]
pub(super) struct Zone {
    pub center: Vec3,
    pub radius: f64,
    pub check: CheckConfig,
}

impl Zone {
    /// True when the tcp position `p` lies in the zone.
    fn contains(&self, p: &Vec3) -> bool {
        (p - self.center).norm() <= self.radius
    }
}

/// Margins of a problem: the tree's check, and the zone around a point with its own check.
#[derive(Debug, Clone, Copy)]
pub(super) struct Checks {
    pub tree: CheckConfig,
    pub zone: Option<Zone>,
}

impl Checks {
    /// `tree` everywhere.
    pub(super) fn uniform(tree: CheckConfig) -> Self {
        Self { tree, zone: None }
    }

    /// Check of a configuration with its tcp at `p`: the zone's inside it.
    pub(super) fn for_tcp(&self, p: &Vec3) -> &CheckConfig {
        match &self.zone {
            Some(z) if z.contains(p) => &z.check,
            _ => &self.tree,
        }
    }

    /// Check of an edge: the zone's when either end lies in it. For the record of a joined
    /// path's segments; planning checks motions with [`Self::motion`].
    pub(super) fn for_edge(&self, pa: &Vec3, pb: &Vec3) -> &CheckConfig {
        match &self.zone {
            Some(z) if z.contains(pa) || z.contains(pb) => &z.check,
            _ => &self.tree,
        }
    }

    /// The first collision of the straight joint motion `a` → `b` (`a` already checked): every
    /// configuration along it is checked with the check of where its tcp is ([`Self::for_tcp`]),
    /// so a motion that starts in the zone keeps the tree's margin once it has left it. (Checked
    /// with the zone's check as a whole, a shortcut from the top of the lift to the throw point
    /// kept only the zone's margin all the way: the carried object passed a neighbour 1 cm away
    /// instead of 2.5 cm, and grazed it.)
    pub(super) fn motion(&self, world: &CollisionWorld, a: &JointVector, b: &JointVector) -> Option<Collision> {
        let Some(z) = &self.zone else { return world.check_motion(a, b, &self.tree) };
        let inside = |q: &JointVector| z.contains(&tcp_of(world, q));
        if !inside(a) && !inside(b) {
            return world.check_motion(a, b, &self.tree);
        }
        world.check_motion_by(a, b, &[&self.tree, &z.check], |q| self.for_tcp(&tcp_of(world, q)))
    }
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

/// The goal test of a start-tree node: `Ok(suffix)` to accept the node with a final segment
/// (possibly empty), `Err(None)` outside the goal region, `Err(Some(why))` in the region but
/// unfinishable.
pub(super) type GoalFn<'a> = dyn FnMut(&JointVector) -> Result<Vec<JointVector>, Option<SegmentFailure>> + 'a;

/// A goal configuration of a tree and the joint path after it to the goal pose (the final
/// approach; empty when the configuration is on the goal pose).
#[derive(Debug, Clone, Copy)]
pub(super) struct GoalConfig<'a> {
    pub q: JointVector,
    pub then: &'a [JointVector],
}

/// The goal of a workspace attempt: the tcp pose the trees grow toward, the goal test of the
/// start tree's nodes, and the goal tree's root.
pub(super) struct WorkspaceGoal<'a, 'f> {
    pub position: Vec3,
    pub rotation: Rot,
    pub test: &'a mut GoalFn<'f>,
    pub root: GoalConfig<'a>,
}

/// A found path: the tree's part from the root, and the joint path after it to the goal pose.
#[derive(Debug, Clone)]
pub(super) struct TreePath {
    pub tree: Vec<JointVector>,
    pub suffix: Vec<JointVector>,
}

/// One attempt's problem: the root the trees grow from, the checks of their edges and when the
/// attempt must stop.
pub(super) struct Attempt<'a> {
    pub world: &'a CollisionWorld,
    pub p: &'a PlanParams,
    pub root: &'a JointVector,
    pub checks: &'a Checks,
    pub deadline: Instant,
}

impl Attempt<'_> {
    /// The workspace planner: a tree from the root and one from `goal.root`, each pulled in its
    /// null space toward the other's posture; their counts go to `fails`.
    pub(super) fn workspace<R: Rng>(
        &self,
        goal: WorkspaceGoal<'_, '_>,
        rng: &mut R,
        fails: &mut Failures,
    ) -> Option<TreePath> {
        let Attempt { world, p, root, checks, deadline } = *self;
        let arm = world.arm();
        let t_root = fk(arm, root);
        let pull = |q: JointVector| {
            (p.posture_gain > 0.0).then_some(ik::Posture { q, gain: p.posture_gain, max_step: p.posture_max_step })
        };
        // tree 0 (from the start) is pulled toward the goal's posture, tree 1 (from the goal)
        // toward the start's
        let GoalConfig { q: qg, then: suffix } = goal.root;
        let postures = [pull(qg), pull(*root)];
        let field = OrientationField::new(
            t_root.rotation,
            t_root.translation.vector,
            goal.rotation,
            goal.position,
            p.orientation_blend,
        );
        let mut sampler = box_sampler(t_root.translation.vector, goal.position, p.sample_pad);
        let last_collision: RefCell<Option<Collision>> = RefCell::new(None);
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
            if let Some(c) = checks.motion(world, q, &o.q) {
                *last_collision.borrow_mut() = Some(c);
                return Err(ExtendFailure::Collision);
            }
            Ok((reached, o.q))
        };
        let test = goal.test;
        let goal_check = |_: &Vec3, q: &JointVector| match test(q) {
            Ok(suffix) => GoalCheck::Accepted(suffix),
            Err(None) => GoalCheck::Outside,
            Err(Some(why)) => {
                if why.kind == ExtendFailure::Collision {
                    approach_collision += 1;
                } else {
                    approach_ik += 1;
                }
                if why.collision.is_some() {
                    *last_collision.borrow_mut() = why.collision;
                }
                GoalCheck::Rejected
            }
        };
        let r = workspace_rrt_connect(
            [Root { position: t_root.translation.vector, q: *root }, Root { position: tcp_of(world, &qg), q: qg }],
            Bounds { params: &p.rrt, deadline: Some(deadline) },
            |rng: &mut R| sampler(rng),
            extend,
            goal_check,
            |qa, pa, qb, pb| {
                (pa - pb).norm() <= p.goal_link_radius && joint_link(world, p, qa, qb, pa, pb, checks.for_edge(pa, pb))
            },
            rng,
        );
        let found = r.found.map(|f| match f {
            Found::Goal(nodes, s) => TreePath { tree: nodes.into_iter().map(|n| n.q).collect(), suffix: s },
            Found::Linked(nodes) => {
                TreePath { tree: nodes.into_iter().map(|n| n.q).collect(), suffix: suffix.to_vec() }
            }
        });
        fails.merge(Failures {
            stats: r.stats,
            timed_out: r.timed_out,
            last_collision: last_collision.into_inner(),
            approach_ik,
            approach_collision,
        });
        found
    }

    /// The joint planner: RRT-Connect from the root to any of `goals`; its counts go to
    /// `fails`.
    pub(super) fn joint<R: Rng>(
        &self,
        goals: &[GoalConfig<'_>],
        rng: &mut R,
        fails: &mut Failures,
    ) -> Option<TreePath> {
        let Attempt { world, p, root, checks, deadline } = *self;
        let arm = world.arm();
        let (lo, hi) = (arm.lower(), arm.upper());
        let gq: Vec<JointVector> = goals.iter().map(|g| g.q).collect();
        let mut last_collision = None;
        let r = rrt_connect(
            root,
            &gq,
            &p.connect,
            Some(deadline),
            |rng: &mut R| JointVector::from_fn(|i, _| rng.random_range(lo[i]..hi[i])),
            |a, b| match checks.motion(world, a, b) {
                None => true,
                Some(c) => {
                    last_collision = Some(c);
                    false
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
        fails.merge(Failures { stats, timed_out: r.timed_out, last_collision, ..Default::default() });
        let path = r.path?;
        let end = path[path.len() - 1];
        let suffix = goals.iter().find(|g| g.q == end).map(|g| g.then.to_vec()).unwrap_or_default();
        Some(TreePath { tree: path, suffix })
    }
}

/// The tree's link to the goal's IK solution: a straight joint motion from a node `qa` (tcp at
/// `pa`) to `qb` (tcp at `pb`) whose joints move at most `max_extension_joint_step`, whose tcp
/// lies within `max_tcp_deviation` of the straight line at a quarter, half and three quarters
/// of the way (only there), and which is collision free with `cfg`.
pub(super) fn joint_link(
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

/// An IK goal: the pose, the seeds tried first, how many random seeds follow them, the check
/// its solutions must pass, how many distinct solutions are wanted, and the deadline.
pub(super) struct IkGoal<'a> {
    pub pose: Pose,
    pub seeds: &'a [JointVector],
    pub random_seeds: usize,
    pub check: &'a CheckConfig,
    pub want: usize,
    pub deadline: Instant,
}

/// Collision-free IK solutions of `goal.pose`, from its seeds and then from random seeds (all
/// drawn first), up to `goal.want`; or why there is none.
pub(super) fn ik_solutions<R: Rng>(
    world: &CollisionWorld,
    p: &PlanParams,
    goal: &IkGoal<'_>,
    rng: &mut R,
) -> Result<Vec<JointVector>, Infeasible> {
    let arm = world.arm();
    let (lo, hi) = (arm.lower(), arm.upper());
    let mut out: Vec<JointVector> = Vec::new();
    let mut converged = 0;
    let mut last: Option<Collision> = None;
    let mut all: Vec<JointVector> = goal.seeds.to_vec();
    for _ in 0..goal.random_seeds {
        all.push(JointVector::from_fn(|i, _| rng.random_range(lo[i]..hi[i])));
    }
    for seed in &all {
        if Instant::now() >= goal.deadline || out.len() >= goal.want {
            break;
        }
        let o = ik::solve(arm, &IkTarget::Pose(goal.pose), seed, &p.ik, rng);
        if !o.converged || !arm.within_limits(&o.q) {
            continue;
        }
        converged += 1;
        match world.check(&o.q, goal.check) {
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
        Err(Infeasible::new(UnreachableReason::Ik, "no IK solution of the goal pose within the joint limits"))
    } else {
        let d = last.map(|c| format!("every IK solution collides, e.g. {c}")).unwrap_or_default();
        Err(Infeasible::new(UnreachableReason::Collision, d))
    }
}

/// `qs` and their collision-free twins (`ik::twins`: every joint axis and the tcp where the
/// solution has them), checked with `cfg`.
pub(super) fn with_twins(world: &CollisionWorld, qs: &[JointVector], cfg: &CheckConfig) -> Vec<JointVector> {
    let mut out = qs.to_vec();
    for q in qs {
        out.extend(ik::twins(world.arm(), q).into_iter().filter(|t| world.check(t, cfg).is_none()));
    }
    out
}

/// `qs` nearest to `q` first (largest joint difference; equally near ones keep their order).
pub(super) fn nearest_first(q: &JointVector, mut qs: Vec<JointVector>) -> Vec<JointVector> {
    qs.sort_by(|a, b| (a - q).amax().total_cmp(&(b - q).amax()));
    qs
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planning::test_world;

    /// A motion that starts in the zone (the top of the lift) keeps the tree's margin once its
    /// tcp has left the zone: a box 9-14 mm from the arm halfway along a swing of the first
    /// joint passes the zone's 4 mm check of the whole edge but not [`Checks::motion`], which
    /// holds the swing to the tree's 14 mm once out of the zone.
    #[test]
    fn a_motion_out_of_the_zone_keeps_the_trees_margin_once_outside_it() {
        let p = PlanParams::default();
        let qa = JointVector::from_column_slice(&[0.3, -0.4, 0.0, -0.8, 0.0, -0.4, 0.0]);
        let mut qb = qa;
        qb[0] += 0.8;
        let qm = (qa + qb) * 0.5;
        let bare = test_world(&[]);
        let (ta, tm) = (tcp_of(&bare, &qa), tcp_of(&bare, &qm));
        let u = Vec3::new(tm.x, tm.y, 0.0).normalize();
        // (the arm's own links keep 1.5 cm between them, so margins below that)
        let zone_cfg = CheckConfig::new(p.open_hand).with_margin(0.004);
        let tree = CheckConfig::new(p.open_hand).with_margin(0.014);
        let place = |c: Vec3| crate::collision::Obstacle::upright_box("probe", c.x, c.y, c.z - 0.01, [0.02; 3], 0.0);
        assert!(bare.check_motion(&qa, &qb, &tree).is_none(), "{:?}", bare.check_motion(&qa, &qb, &tree));
        // bring the box in along u until the swing comes within the tree's margin of it, then
        // back out until it keeps 9 mm: the swing passes it between 9 and 14 mm away
        let hits = |c: Vec3, m: f64| test_world(&[place(c)]).check_motion(&qa, &qb, &tree.with_margin(m));
        let mut centre = tm + u * 0.2;
        for _ in 0..60 {
            if hits(centre, tree.margin).is_some() {
                break;
            }
            centre -= u * 0.005;
        }
        assert_eq!(hits(centre, tree.margin).map(|c| c.b.to_string()).as_deref(), Some("probe"));
        for _ in 0..10 {
            if hits(centre, 0.009).is_none() {
                break;
            }
            centre += u * 0.001;
        }
        assert!(hits(centre, 0.009).is_none());
        let w = test_world(&[place(centre)]);
        assert!((ta - centre).norm() > 0.1);
        let checks = Checks { tree, zone: Some(Zone { center: ta, radius: 0.05, check: zone_cfg }) };
        // the edge checked as a whole with the zone's check (what shortcuts from the root did)
        assert!(w.check_motion(&qa, &qb, checks.for_edge(&ta, &tcp_of(&w, &qb))).is_none());
        let hit = checks.motion(&w, &qa, &qb).expect("the tree's margin refuses the swing");
        assert_eq!(&*hit.b, "probe");
        // far from the zone, both agree
        let far =
            Checks { zone: Some(Zone { center: ta + Vec3::new(0.0, 0.0, 2.0), ..checks.zone.unwrap() }), ..checks };
        assert!(far.motion(&w, &qa, &qb).is_some());
    }

    /// The two-tree link keeps the tcp near the straight line: a joint motion that swings the
    /// tcp away from it is refused, a short one along it is taken.
    #[test]
    fn the_joint_link_refuses_an_incoherent_tcp_path() {
        let w = test_world(&[]);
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
