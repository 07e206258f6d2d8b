//! A found path made into a plan: the leg before the tree (a lift), the tree's path smoothed by
//! shortcuts (cost: tcp length + `smoothing_joint_weight` × joint length, each re-checked), the
//! leg after it (an approach), each segment with its check; then timed ([`super::timing`]).

use super::attempt::Checks;
use super::cartesian::tcp_of;
use super::outcome::{Infeasible, Plan, PlanOutcome, PlanStats, UnreachableReason, elapsed_ms};
use super::path::{dedup, joint_path_length, shortcut, tcp_cost, tcp_path_length};
use super::preamble::Clock;
use super::timing::{TimingParams, parameterize};
use super::{PlanParams, Planner};
use crate::collision::{CheckConfig, CollisionWorld};
use crate::math::{JointVector, Pose};
use rand::Rng;
use std::time::Instant;

/// Resolution of the tcp path lengths, m.
const TCP_LENGTH_RESOLUTION: f64 = 0.005;

/// A straight leg of a plan (not smoothed) and the check of its segments.
#[derive(Debug, Clone)]
pub(super) struct Leg {
    pub path: Vec<JointVector>,
    pub check: CheckConfig,
}

impl Leg {
    /// No leg (its check is never used).
    pub(super) fn none(check: CheckConfig) -> Self {
        Self { path: Vec::new(), check }
    }
}

/// A found path before smoothing and timing: who found it, its pieces, the goal pose and the
/// counts of the search.
#[derive(Debug, Clone)]
pub(super) struct FoundPath {
    pub planner: Planner,
    /// Waypoints before the tree's path (the throw's lift, from its start).
    pub prefix: Leg,
    /// The tree's path, root first; smoothed with the checks of the problem.
    pub tree: Vec<JointVector>,
    /// Waypoints after the tree's path (the grasp's approach).
    pub suffix: Leg,
    pub goal_pose: Pose,
    /// Tree iterations over all attempts.
    pub iterations: usize,
    /// Attempts made, the successful one included.
    pub attempts: usize,
}

/// Waypoints with the check of each segment, and the index where the phase changes.
struct Joined {
    path: Vec<JointVector>,
    checks: Vec<CheckConfig>,
    phase_index: usize,
}

/// The prefix, the smoothed tree path and the suffix as one path, repeated waypoints dropped;
/// the phase changes at the end of the prefix, or without one at the start of the suffix.
fn join(world: &CollisionWorld, found: &FoundPath, smoothed: &[JointVector], checks: &Checks) -> Joined {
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
    for q in &found.prefix.path {
        push(&mut path, &mut cfgs, *q, found.prefix.check);
    }
    let phase_index_after_prefix = path.len().saturating_sub(1);
    for q in smoothed {
        let cfg = match path.last() {
            Some(last) => *checks.for_edge(&tcp_of(world, last), &tcp_of(world, q)),
            None => checks.tree,
        };
        push(&mut path, &mut cfgs, *q, cfg);
    }
    let approach_index = path.len().saturating_sub(1);
    for q in &found.suffix.path {
        push(&mut path, &mut cfgs, *q, found.suffix.check);
    }
    if path.len() == 1 {
        path.push(path[0]);
        cfgs.push(checks.tree);
    }
    let phase_index = if found.prefix.path.is_empty() { approach_index } else { phase_index_after_prefix };
    Joined { path, checks: cfgs, phase_index }
}

/// The plan of `found`: its tree path smoothed (with `checks`), joined to its legs and timed.
pub(super) fn finish<R: Rng>(
    world: &CollisionWorld,
    p: &PlanParams,
    checks: &Checks,
    found: FoundPath,
    clock: &Clock,
    rng: &mut R,
) -> PlanOutcome {
    let arm = world.arm();
    let raw: Vec<JointVector> =
        found.prefix.path.iter().chain(found.tree.iter()).chain(found.suffix.path.iter()).copied().collect();
    let raw_tcp = tcp_path_length(arm, &raw, TCP_LENGTH_RESOLUTION);
    let smoothed = shortcut(
        &dedup(&found.tree, 1e-9),
        p.smoothing_iterations,
        Some(Instant::now() + p.smoothing_budget),
        |a, b| checks.motion(world, a, b).is_none(),
        |a, b| tcp_cost(arm, a, b, p.smoothing_joint_weight),
        rng,
    );
    let Joined { path, checks: segment_checks, phase_index } = join(world, &found, &smoothed, checks);
    let mut timing = TimingParams::for_arm(arm);
    timing.max_acceleration = JointVector::from_element(p.acceleration);
    timing.corner_dt = p.corner_dt;
    let trajectory = match parameterize(&path, &timing) {
        Ok(t) => t,
        Err(e) => {
            return Infeasible::new(UnreachableReason::InvalidInput, e.to_string()).outcome(
                clock.start,
                0,
                found.attempts,
            );
        }
    };
    let start_tcp = tcp_of(world, &path[0]);
    let end_tcp = tcp_of(world, &path[path.len() - 1]);
    let stats = PlanStats {
        time_ms: elapsed_ms(clock.start),
        iterations: found.iterations,
        attempts: found.attempts,
        joint_path_length_rad: joint_path_length(&path),
        tcp_path_length_m: tcp_path_length(arm, &path, TCP_LENGTH_RESOLUTION),
        raw_tcp_path_length_m: raw_tcp,
        straight_line_m: (end_tcp - start_tcp).norm(),
    };
    PlanOutcome::Found(Box::new(Plan {
        planner: found.planner,
        path,
        segment_checks,
        phase_index,
        trajectory,
        goal_pose: found.goal_pose,
        stats,
        timing,
    }))
}
