//! The grasp search of [`Motion::plan_grasp`]: candidates planned in order with each hand, the
//! sound plan taken, a fallback kept, and the other candidates ranked by their IK solutions.

use super::{Motion, PlanFailure, approach_path, closing_meets};
use crate::math::JointVector;
use crate::task::grasps::{GRASP_PRESHAPES_RAD, GraspCandidate};
use crate::task::perceive::TargetInfo;

/// How a pass over grasp candidates ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Flow {
    /// A sound plan was found.
    Found,
    /// A search ran out of its budget.
    BudgetSpent,
    /// Every candidate was tried.
    Exhausted,
}

/// A grasp plan found for a candidate.
pub(super) struct Found {
    pub(super) plan: Box<crate::planning::Plan>,
    pub(super) preshape: Option<f64>,
    pub(super) candidate: GraspCandidate,
    pub(super) tried: usize,
}

/// What a grasp search has found so far.
#[derive(Default)]
pub(super) struct Search {
    /// The first sound plan.
    pub(super) found: Option<Found>,
    /// The first plan whose closing or lift check failed, kept in case nothing does better.
    pub(super) fallback: Option<Found>,
    /// The first planner failure (the paper's grasp's, when it failed): the one reported.
    pub(super) side_failure: Option<PlanFailure>,
    /// Candidates planned for, each hand counted.
    pub(super) tried: usize,
}

/// Most of the other grasp candidates planned for, best-ranked first.
const MAX_RANKED: usize = 8;

/// Salt of the generator that seeds the ranking's IK ("rank").
const RANK_SALT: u64 = 0x7261_6e6b;

impl Motion {
    /// Plans `candidates` in order with each hand of [`GRASP_PRESHAPES_RAD`] (the open hand
    /// for all of them first), into `search`: stops at the first sound plan, or when a search
    /// ran out of its budget (another tilt or hand does not help it).
    pub(super) fn try_candidates(
        &mut self,
        world: &crate::collision::CollisionWorld,
        q: &JointVector,
        target: &TargetInfo,
        target_id: Option<crate::collision::ObstacleId>,
        candidates: &[GraspCandidate],
        search: &mut Search,
    ) -> Flow {
        use crate::planning::GraspRequest;
        for (k, &preshape) in GRASP_PRESHAPES_RAD.iter().enumerate() {
            let mut params = self.params;
            let hand = crate::kinematics::HandConfig { spread: 0.0, proximal: [preshape; 3] };
            if k > 0 {
                params.open_hand = hand;
            }
            for c in candidates {
                search.tried += 1;
                let req = GraspRequest { start: *q, goal: c.goal, target: target_id };
                let planned = self.workspace_then_joint(|planner, rng| {
                    crate::planning::plan_grasp(world, &req, planner, &params, rng)
                });
                let budget_spent = match planned {
                    // a pre-shaped hand must not sweep into the target on the final approach:
                    // the fingers keep the approach margin from it up to the grasp pose
                    Ok(p)
                        if k > 0
                            && self
                                .path_meets(&approach_path(&p), hand, target, None, params.approach_margin)
                                .is_some() =>
                    {
                        self.reject(c, k, "the pre-shaped fingers meet the target on the final approach");
                        false
                    }
                    // the fingers closing on the target must not sweep into a neighbour (or the
                    // table) on the way, and the object must come straight up off the table
                    // after: else another candidate or pre-shape is tried, and this plan is
                    // kept in case none does better (the lift check is made among the
                    // neighbours the planner sees, so a fallback it refuses may still lift:
                    // measured, refusing such fallbacks cost 3 of 373 trials and saved none);
                    // fingers that would sweep another object are never a fallback: the robot
                    // touches nothing it did not mean to
                    Ok(p) => {
                        let closing = target_id.and_then(|t| closing_meets(world, &p.end(), hand, t));
                        if let Some(hit) = closing.as_ref().filter(|hit| !self.is_static(&hit.b)) {
                            self.reject(c, k, &format!("the closing fingers meet {hit}"));
                            continue;
                        }
                        let fault = target_id.and_then(|t| match closing {
                            Some(hit) => Some(format!("the closing fingers meet {hit}")),
                            None => (!self.lift_feasible(world, &p, t)).then(|| "no straight lift".to_string()),
                        });
                        let plan = Found {
                            plan: p,
                            preshape: (k > 0).then_some(preshape),
                            candidate: *c,
                            tried: search.tried,
                        };
                        match fault {
                            None => {
                                search.found = Some(plan);
                                return Flow::Found;
                            }
                            Some(why) => {
                                self.reject(c, k, &why);
                                search.fallback.get_or_insert(plan);
                            }
                        }
                        false
                    }
                    Err((e, budget_spent)) => {
                        self.reject(c, k, &super::failure_text(&e));
                        search.side_failure.get_or_insert(e);
                        budget_spent
                    }
                };
                if budget_spent {
                    return Flow::BudgetSpent;
                }
            }
        }
        Flow::Exhausted
    }

    /// `candidates` that have a collision-free IK solution of their grasp pose (open hand,
    /// approach margin), best first, at most [`MAX_RANKED`]; the others are rejected with
    /// their reason. Score: the joint-limit margin of the candidate's best IK solution, the
    /// smallest over the joints of the distance to the nearer limit as a share of the joint's
    /// range (0 at a limit, 0.5 in the middle): a grasp pose away from the limits leaves the
    /// approach, the closing and the lift room to move. Ties keep the candidates' order. The
    /// IK seeds come from a generator of the target's own, so that ranking leaves the
    /// planner's seeds as they are.
    pub(super) fn rank(
        &mut self,
        world: &crate::collision::CollisionWorld,
        q: &JointVector,
        target: &TargetInfo,
        target_id: Option<crate::collision::ObstacleId>,
        candidates: Vec<GraspCandidate>,
    ) -> Vec<GraspCandidate> {
        use rand::SeedableRng;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(
            self.seed ^ RANK_SALT ^ (target.id as u64).wrapping_mul(crate::math::SPLITMIX64_GAMMA),
        );
        let (lo, hi) = (self.arm.lower(), self.arm.upper());
        let margin = |q: &JointVector| {
            (0..q.len()).map(|i| (q[i] - lo[i]).min(hi[i] - q[i]) / (hi[i] - lo[i])).fold(f64::INFINITY, f64::min)
        };
        let params = self.params;
        let mut scored = Vec::new();
        for (i, c) in candidates.into_iter().enumerate() {
            match crate::planning::grasp_feasible(world, q, &c.goal, target_id, &params, params.ik_seeds, &mut rng) {
                Ok(solutions) => {
                    let best = solutions.iter().map(|s| margin(&s.q)).fold(f64::NEG_INFINITY, f64::max);
                    scored.push((best, i, c));
                }
                Err(e) => self.reject(&c, 0, &format!("{}: {}", e.reason.as_str(), e.detail)),
            }
        }
        scored.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
        for (_, _, c) in scored.iter().skip(MAX_RANKED) {
            self.reject(c, 0, "not among the best-ranked");
        }
        scored.into_iter().take(MAX_RANKED).map(|(_, _, c)| c).collect()
    }

    fn reject(&mut self, c: &GraspCandidate, hand: usize, why: &str) {
        let shaped =
            if hand > 0 { format!(", hand pre-shaped to {:.2} rad", GRASP_PRESHAPES_RAD[hand]) } else { String::new() };
        self.rejected.push(format!(
            "{} {} az {:.0} tilt {:.0}{shaped}: {why}",
            c.kind.as_str(),
            c.face.as_str(),
            c.azimuth_deg,
            c.tilt_deg
        ));
    }
}
