//! Plans of one straight Cartesian segment, no tree: the lift after a grasp (the tcp raised by
//! `dz`, orientation kept) and the escape out of a margin (short moves up or back along the tool
//! axis). Metres; the tcp's z axis is the tool axis.

use super::assemble::{FoundPath, Leg, finish};
use super::attempt::Checks;
use super::cartesian::{cartesian_segment, translated};
use super::outcome::{Infeasible, PlanOutcome, UnreachableReason};
use super::preamble::{Clock, clear_start, valid_start};
use super::{PlanParams, Planner};
use crate::collision::{Carried, CheckConfig, Collision, CollisionWorld, ObstacleId};
use crate::kinematics::{HandConfig, fk};
use crate::math::{JointVector, Pose, Vec3};

/// The heights a straight lift after a grasp is tried at, as fractions of the height wanted,
/// in turn: a lift the arm cannot make in full (stretched out at the table's far side, the
/// elbow straightens before the top) is made to half or a quarter of it. Used by
/// [`super::plan_throw`]'s own lift and by the closed loop's lift.
pub const LIFT_FRACTIONS: [f64; 3] = [1.0, 0.5, 0.25];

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
    let clock = Clock::start(p);
    if !valid_start(world, start) || !dz.is_finite() {
        let why = Infeasible::new(UnreachableReason::InvalidInput, "the start or the lift height is not finite");
        return clock.refuse(why);
    }
    let mut cfg = CheckConfig::new(p.carry_hand).with_margin(p.approach_margin);
    cfg.carried = carried;
    cfg.carried_support = support;
    if carried.is_none() {
        cfg.hand = p.open_hand;
    }
    if let Err(why) = clear_start(world, start, &cfg) {
        return clock.refuse(why);
    }
    let goal = translated(&fk(world.arm(), start), Vec3::z() * dz);
    match cartesian_segment(world, p, start, &goal, &cfg) {
        Ok(seg) => finish_straight(world, p, Leg { path: with_start(start, seg), check: cfg }, goal, &clock),
        Err(f) => {
            let c = f.collision_suffix();
            Infeasible::new(f.reason(), format!("the straight lift fails{c}")).outcome(clock.start, 0, 1)
        }
    }
}

/// `start`, then `seg`.
fn with_start(start: &JointVector, seg: Vec<JointVector>) -> Vec<JointVector> {
    let mut q = vec![*start];
    q.extend(seg);
    q
}

/// The plan of one straight leg (no tree) to `goal`: the lift and the escape.
fn finish_straight(world: &CollisionWorld, p: &PlanParams, leg: Leg, goal: Pose, clock: &Clock) -> PlanOutcome {
    let checks = Checks::uniform(leg.check);
    // nothing to smooth: the generator is never drawn from
    let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(0);
    let found = FoundPath {
        planner: Planner::Workspace,
        suffix: Leg::none(leg.check),
        prefix: leg,
        tree: Vec::new(),
        goal_pose: goal,
        iterations: 0,
        attempts: 1,
    };
    finish(world, p, &checks, found, clock, &mut rng)
}

/// Lengths of the straight escapes [`plan_escape`] tries, m, with their directions: up, back
/// out along the tool axis, both at once, and further up.
const ESCAPES: [(f64, f64, f64); 4] = [(0.05, 1.0, 0.0), (0.05, 0.0, 1.0), (0.07, 1.0, 1.0), (0.10, 1.0, 0.0)];

/// Lengths of the escapes away from the obstacle within the margin that [`plan_escape`] tries
/// after [`ESCAPES`], m, with how much up each has (1: as much up as away).
const AWAY_ESCAPES: [(f64, f64); 3] = [(0.05, 0.0), (0.07, 1.0), (0.10, 0.0)];

/// A short straight move of the tcp (orientation kept) out of a start that touches nothing but
/// lies within `margin` of something: a reach stopped short of an object seen late, a hand
/// beside a neighbour after a failed grasp. The moves of `ESCAPES` (5 cm up, 5 cm back along
/// the tool axis, 7 cm up and back, 10 cm up), then of `AWAY_ESCAPES` (5 cm away from the
/// obstacle within the margin, 7 cm away and up, 10 cm away) are tried in order, each checked
/// with no margin (hand `hand`, carrying `carried`); the first whose end is clear with `margin`
/// is the plan.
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
    let clock = Clock::start(p);
    if !valid_start(world, start) || !margin.is_finite() {
        let why = Infeasible::new(UnreachableReason::InvalidInput, "the start or the margin is not finite");
        return clock.refuse(why);
    }
    let mut tight = CheckConfig::new(hand).with_margin(0.0);
    tight.carried = carried;
    let full = tight.with_margin(margin);
    if let Some(c) = world.check(start, &tight) {
        let why = Infeasible::new(UnreachableReason::StartInCollision, format!("the start touches: {c}"));
        return clock.refuse(why);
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
    // then straight away from the obstacle the start is within the margin of (its centre to
    // the tcp, level), and away and up: the way out when it stands behind or above the hand
    let away = last
        .as_ref()
        .and_then(|c| world.obstacle_id(&c.b))
        .map(|id| t.translation.vector - world.obstacle_pose(id).translation.vector)
        .and_then(|d| Vec3::new(d.x, d.y, 0.0).try_normalize(1e-9));
    if let Some(a) = away {
        for (len, up) in AWAY_ESCAPES {
            if let Some(d) = (a + Vec3::z() * up).try_normalize(1e-9) {
                moves.push(d * len);
            }
        }
    }
    for d in &moves {
        let goal = translated(&t, *d);
        match cartesian_segment(world, p, start, &goal, &tight) {
            Ok(seg) => {
                let end = seg.last().copied().unwrap_or(*start);
                if let Some(c) = world.check(&end, &full) {
                    last = Some(c);
                    continue;
                }
                return finish_straight(world, p, Leg { path: with_start(start, seg), check: tight }, goal, &clock);
            }
            Err(f) => last = f.collision.or(last),
        }
    }
    let c = last.map(|c| format!(" (e.g. {c})")).unwrap_or_default();
    let why = Infeasible::new(
        UnreachableReason::Collision,
        format!("no straight move of 5-10 cm up, back or away takes the start out of the margin{c}"),
    );
    why.outcome(clock.start, 0, moves.len())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::collision::Obstacle;
    use crate::planning::{PlanOutcome, test_world};

    /// A wall beside the hand, within the margin: every move up or back keeps the hand beside
    /// it, and the way out is sideways, away from it.
    #[test]
    fn a_start_beside_an_obstacle_escapes_away_from_it() {
        let p = PlanParams::default();
        let q = JointVector::from_column_slice(&[0.0, -0.3, 0.0, -0.6, 0.0, -0.3, 0.0]);
        let tcp = fk(test_world(&[]).arm(), &q).translation.vector;
        let wall = |y: f64| Obstacle::upright_box("wall", tcp.x, y, tcp.z - 0.25, [0.24, 0.02, 0.50], 0.0);
        let open = CheckConfig::new(p.open_hand);
        // bring the wall in from +y until it comes within the margin of the hand
        let mut y = tcp.y + 0.3;
        for _ in 0..300 {
            if test_world(&[wall(y)]).check(&q, &open.with_margin(p.margin)).is_some() {
                break;
            }
            y -= 0.001;
        }
        let w = test_world(&[wall(y)]);
        assert_eq!(w.check(&q, &open.with_margin(p.margin)).map(|c| c.b.to_string()).as_deref(), Some("wall"));
        assert!(w.check(&q, &open.with_margin(0.0)).is_none(), "the start touches nothing");
        let plan = match plan_escape(&w, &q, p.open_hand, None, p.margin, &p) {
            PlanOutcome::Found(plan) => plan,
            PlanOutcome::Unreachable(u) => panic!("no escape from beside the wall: {u:?}"),
        };
        let end = plan.trajectory.sample(plan.trajectory.duration()).q;
        let moved = fk(w.arm(), &end).translation.vector - tcp;
        assert!(w.check(&end, &open.with_margin(p.margin)).is_none(), "the end keeps the margin");
        assert!(
            moved.y < -0.04 && moved.x.abs() < 0.01 && moved.z.abs() < 0.01,
            "moved {moved:?}: not away from the wall"
        );
    }
}
