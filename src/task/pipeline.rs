//! The two pipeline stages the task drives, behind the small interface the state machine needs:
//! [`Perception`] (Kinect noise + detector on each frame) and [`Motion`] (planning with the
//! collision world). They read the calibration file and the URDF, never the simulator's truth.

use crate::camera::{CameraCalibration, DepthImage};
use crate::control::JointTrajectory;
use crate::kinematics::ArmModel;
use crate::math::{JointVector, Vec3};
use crate::task::mask::PixelMask;

/// An object the detector reports.
#[derive(Debug, Clone, PartialEq)]
pub struct TargetInfo {
    /// Detector id.
    pub id: usize,
    /// Grasp point, base frame, m.
    pub grasp_point: Vec3,
    /// Outward normal of the grasped face (approach = −normal).
    pub normal: Vec3,
    /// Estimated object footprint and height, for obstacles and the carried shape.
    pub shape: crate::sim::ObjectShape,
    /// Estimated centre of the object's base footprint on the table, m, and yaw (rad).
    pub base_centre: Vec3,
    /// See `base_centre`.
    pub yaw: f64,
}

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

/// A planned motion.
pub struct PlannedMotion {
    /// The trajectory to follow.
    pub trajectory: Box<dyn JointTrajectory>,
    /// Wall time spent planning, ms.
    pub planning_ms: f64,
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
}

/// Kinect noise + detector.
pub struct Perception {
    /// Calibration the detector uses.
    pub calib: CameraCalibration,
    noise: Option<crate::camera::KinectNoise>,
    noise_buffers: crate::camera::NoiseBuffers,
    rng: rand_chacha::ChaCha8Rng,
    background_frames: Vec<DepthImage>,
    detector: Option<crate::perception::Detector>,
    reported: std::collections::BTreeSet<u64>,
    moving: bool,
}

impl Perception {
    /// A detector reading `calib`, with the scenario's noise (seeded).
    pub fn new(
        calib: CameraCalibration,
        noise: crate::task::NoiseKind,
        seed: u64,
        _calib_path: &std::path::Path,
    ) -> Result<Self, crate::task::run::RunError> {
        use rand::SeedableRng;
        let noise = match noise {
            crate::task::NoiseKind::Kinect => Some(crate::camera::KinectNoise::new(
                crate::camera::KinectNoiseParams::default(),
                crate::camera::kinect_depth_intrinsics(),
            )),
            crate::task::NoiseKind::None => None,
        };
        Ok(Self {
            calib,
            noise,
            noise_buffers: Default::default(),
            rng: rand_chacha::ChaCha8Rng::seed_from_u64(seed ^ 0x4b1e_c7a0),
            background_frames: Vec::new(),
            detector: None,
            reported: Default::default(),
            moving: false,
        })
    }

    fn read(&mut self, clean: &DepthImage, prof: &mut crate::task::StageProfile) -> DepthImage {
        let t0 = std::time::Instant::now();
        let out = match &self.noise {
            Some(n) => n.apply_with(clean, &mut self.rng, &mut self.noise_buffers),
            None => clean.clone(),
        };
        prof.noise_s += t0.elapsed().as_secs_f64();
        out
    }

    /// Feeds a frame of the empty table into the background model.
    pub fn add_background(&mut self, frame: &DepthImage, prof: &mut crate::task::StageProfile) {
        let f = self.read(frame, prof);
        self.background_frames.push(f);
    }

    /// Ends background learning (per-pixel median of the frames, table plane).
    pub fn finish_background(&mut self) -> Result<(), crate::task::run::RunError> {
        let bg = crate::perception::Background::from_frames(&self.background_frames)
            .map_err(|e| crate::task::run::RunError::Setup(format!("background model: {e}")))?;
        let det = crate::perception::Detector::new(crate::perception::DetectorParams::default(), self.calib, bg)
            .map_err(|e| crate::task::run::RunError::Setup(format!("detector: {e}")))?;
        self.detector = Some(det);
        self.background_frames.clear();
        Ok(())
    }

    /// One frame at time `t` with the robot's pixels ignored: returns the targets that just
    /// became stable (each track once, until [`Self::forget`]).
    pub fn observe(
        &mut self,
        frame: &DepthImage,
        t: f64,
        ignore: &PixelMask,
        prof: &mut crate::task::StageProfile,
    ) -> Vec<TargetInfo> {
        let noisy = self.read(frame, prof);
        let Some(det) = self.detector.as_mut() else { return Vec::new() };
        let mask = crate::perception::Mask { width: ignore.width, height: ignore.height, data: ignore.data.clone() };
        self.moving = false;
        let Ok(d) = det.process(&noisy, t, Some(&mask)) else { return Vec::new() };
        self.moving = d.components.iter().any(|c| c.status == crate::perception::ComponentStatus::Moving);
        let mut out = Vec::new();
        for tg in d.targets {
            if tg.occluded || !self.reported.insert(tg.track_id) {
                continue;
            }
            out.push(target_info(&tg));
        }
        out
    }

    /// True when the last frame held a foreground component of object size that is still
    /// changing (eq. 5): a person's hand reaching in, an object being set down or rolling. The
    /// robot's own pixels are ignored, so its motion alone does not count.
    pub fn scene_moving(&self) -> bool {
        self.moving
    }

    /// Forgets a target, so the object is reported again once it is still.
    pub fn forget(&mut self, id: usize) {
        self.reported.remove(&(id as u64));
    }
}

fn target_info(t: &crate::perception::Target) -> TargetInfo {
    let h = t.size_m[2];
    let shape = match t.kind {
        crate::perception::ObjectKind::Box => crate::sim::ObjectShape::Box { size: t.size_m },
        crate::perception::ObjectKind::Cylinder => {
            crate::sim::ObjectShape::Cylinder { radius: t.size_m[0] / 2.0, height: h }
        }
    };
    TargetInfo {
        id: t.track_id as usize,
        grasp_point: t.grasp_point,
        normal: t.normal,
        shape,
        base_centre: t.centre - Vec3::new(0.0, 0.0, h / 2.0),
        yaw: t.yaw_rad,
    }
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
}

/// Pitch of the grasp approach below the horizontal, degrees, tried in order: the paper's side
/// approach first; a low object whose side approach puts the wrist into the table is taken
/// from slightly above.
const GRASP_TILTS_DEG: [f64; 3] = [0.0, 20.0, 35.0];

/// Proximal angles of the hand for the reach, rad, tried in order: the open hand of the
/// planner's model first; where every grasp with it touches a neighbour, the hand closed part
/// way (pre-shaped), which is narrower. Measured on the planner's model (a side grasp of an
/// upright cylinder from −x, 1 cm margin): the fingers keep clear of a target of radius 45 mm
/// up to 1.10 rad, and of one of 30 mm up to 1.40 rad; a neighbour 140 mm beside a 37.5 mm can
/// is cleared from 1.10 rad, 160 mm beside it from 0.75 rad, while the open hand needs more.
/// A pre-shaped plan is kept only if the fingers keep the planner's approach margin from the
/// target all along the final approach.
const GRASP_PRESHAPES_RAD: [f64; 3] = [crate::kinematics::HandConfig::open().proximal[0], 0.8, 1.1];

/// The final approach of a grasp plan, sampled.
fn approach_path(p: &crate::planning::Plan) -> Vec<JointVector> {
    let (_, approach) = p.split();
    crate::control::sampled(&Timed(approach), 0.02)
}

/// Random restarts per IK solve in the closed loop (see `Motion::deterministic_params`).
const IK_RESTARTS: usize = 20;

/// How far outside a joint limit a measured start is still taken at the limit, rad (see
/// `Motion::start`).
const START_LIMIT_SLACK_RAD: f64 = 0.05;

/// Name of a detected object's obstacle in the planner's world.
fn obstacle_name(id: usize) -> String {
    format!("object_{id}")
}

/// The detector's estimate of an object as an obstacle.
fn as_obstacle(t: &TargetInfo) -> crate::collision::Obstacle {
    use crate::collision::Obstacle;
    let (c, z) = (t.base_centre, t.base_centre.z);
    match t.shape {
        crate::sim::ObjectShape::Box { size } => Obstacle::upright_box(&obstacle_name(t.id), c.x, c.y, z, size, t.yaw),
        crate::sim::ObjectShape::Cylinder { radius, height } => {
            Obstacle::upright_cylinder(&obstacle_name(t.id), c.x, c.y, z, radius, height)
        }
    }
}

/// The side grasp of `t` with its approach −n pitched down by `tilt_deg` (same grasp point,
/// fingers still closing horizontally): a tilt lifts the wrist off the table for low objects.
fn grasp_goal(t: &TargetInfo, tilt_deg: f64) -> crate::planning::GraspGoal {
    let centre = t.base_centre + Vec3::new(0.0, 0.0, object_height(t) / 2.0);
    let b = tilt_deg.to_radians();
    let approach = -t.normal * b.cos() - Vec3::z() * b.sin();
    let depth = (centre - t.grasp_point).dot(&approach).max(0.0);
    crate::planning::GraspGoal::new(t.grasp_point, approach, depth)
}

fn object_height(t: &TargetInfo) -> f64 {
    match t.shape {
        crate::sim::ObjectShape::Box { size } => size[2],
        crate::sim::ObjectShape::Cylinder { height, .. } => height,
    }
}

impl Motion {
    /// Planner for `arm` in the workcell file `workcell` (static obstacles), seeded by `seed`.
    pub fn new(arm: ArmModel, workcell: &std::path::Path, seed: u64) -> Result<Self, crate::task::run::RunError> {
        let statics = crate::collision::load_workcell(workcell)
            .map_err(|e| crate::task::run::RunError::Setup(format!("workcell: {e}")))?;
        Ok(Self { arm, statics, params: Self::deterministic_params(), seed, plans: 0, held: None })
    }

    /// The planner's parameters with iteration budgets only: the wall-clock caps (whole plan,
    /// smoothing, each IK solve) are far above what the iteration budgets take.
    fn deterministic_params() -> crate::planning::PlanParams {
        let mut p = crate::planning::PlanParams::default();
        let far = std::time::Duration::from_secs(60);
        p.time_budget = far;
        p.smoothing_budget = far;
        p.ik.budget = far;
        // With the wall-clock cap out of the way, an IK goal with no solution would run its
        // random restarts to the default cap of 100 000 (seconds per solve, minutes per plan:
        // seen as 158 s of planning in one trial). The planner already tries 12 random seeds per
        // grasp orientation; 20 restarts behind each is plenty.
        p.ik.max_restarts = IK_RESTARTS;
        p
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
            self.seed ^ 0x6d6f_7469_6f6e ^ self.plans.wrapping_mul(0x9e37_79b9_7f4a_7c15),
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

    fn motion(t: crate::planning::Trajectory, ms: f64) -> PlannedMotion {
        PlannedMotion { trajectory: Box::new(Timed(t)), planning_ms: ms }
    }

    /// Path from `q` to the pre-grasp pose of `target`, and the straight final approach. The
    /// workspace RRT (the paper's planner) first; when it finds nothing, the joint-space
    /// RRT-Connect with the same goal, as the paper re-plans once before giving up.
    pub fn plan_grasp(
        &mut self,
        q: &JointVector,
        target: &TargetInfo,
        others: &[TargetInfo],
    ) -> Result<GraspMotion, PlanFailure> {
        use crate::planning::GraspRequest;
        let t0 = std::time::Instant::now();
        let mut objs: Vec<&TargetInfo> = vec![target];
        objs.extend(others.iter());
        let world = self.world(&objs)?;
        let q = &self.start(q);
        let target_id = world.obstacle_id(&obstacle_name(target.id));
        let mut found: Option<(Box<crate::planning::Plan>, Option<f64>)> = None;
        // the side approach's failure is the one reported: it is what people expect
        let mut side_failure: Option<PlanFailure> = None;
        'hands: for (k, &preshape) in GRASP_PRESHAPES_RAD.iter().enumerate() {
            let mut params = self.params;
            let hand = crate::kinematics::HandConfig { spread: 0.0, proximal: [preshape; 3] };
            if k > 0 {
                params.open_hand = hand;
            }
            for tilt in GRASP_TILTS_DEG {
                let goal = grasp_goal(target, tilt);
                let req = GraspRequest { start: *q, goal, target: target_id };
                let budget_spent = match self.workspace_then_joint(|planner, rng| {
                    crate::planning::plan_grasp(&world, &req, planner, &params, rng)
                }) {
                    // a pre-shaped hand must not sweep into the target on the final approach:
                    // the fingers keep the approach margin from it up to the grasp pose
                    Ok(p)
                        if k > 0
                            && self.path_meets(&approach_path(&p), hand, target, params.approach_margin).is_some() =>
                    {
                        false
                    }
                    Ok(p) => {
                        found = Some((p, (k > 0).then_some(preshape)));
                        break 'hands;
                    }
                    Err((e, budget_spent)) => {
                        side_failure.get_or_insert(e);
                        budget_spent
                    }
                };
                // a search that ran out of budget is not helped by another tilt or hand
                if budget_spent {
                    break 'hands;
                }
            }
        }
        if found.is_none()
            && !others.is_empty()
            && let Some(PlanFailure::Unreachable(why)) = &side_failure
            && self.feasible_alone(q, target)
        {
            return Err(PlanFailure::Blocked(why.clone()));
        }
        let result = found.ok_or_else(|| side_failure.unwrap_or(PlanFailure::Unreachable("no approach tried".into())));
        let (plan, preshape) = result?;
        self.held = Some(Held { id: target.id, tcp_at_grasp: plan.goal_pose });
        let (to_pre, approach) = plan.split();
        let ms = t0.elapsed().as_secs_f64() * 1e3;
        Ok(GraspMotion { to_pre: Self::motion(to_pre, ms), approach: Self::motion(approach, 0.0), preshape })
    }

    /// The [`crate::collision::Carried`] of `carried` in `world`, held as planned at the grasp.
    fn carried_in(
        &self,
        world: &crate::collision::CollisionWorld,
        carried: Option<&TargetInfo>,
    ) -> Option<crate::collision::Carried> {
        let c = carried?;
        let h = self.held.filter(|h| h.id == c.id)?;
        let id = world.obstacle_id(&obstacle_name(c.id))?;
        Some(world.carry(id, &h.tcp_at_grasp))
    }

    /// Straight lift by `dz` metres from the grasp, carrying `carried` (which may touch the
    /// table it is lifted off).
    pub fn plan_lift(
        &mut self,
        q: &JointVector,
        dz: f64,
        carried: Option<&TargetInfo>,
    ) -> Result<PlannedMotion, PlanFailure> {
        let t0 = std::time::Instant::now();
        let objs: Vec<&TargetInfo> = carried.into_iter().collect();
        let world = self.world(&objs)?;
        let q = &self.start(q);
        let c = self.carried_in(&world, carried);
        let support = world.obstacle_id("table_top");
        // a straight lift the wrist cannot make in full is made in part: the throw plan starts
        // from wherever it ends
        let mut plan = Self::outcome(crate::planning::plan_lift(&world, q, dz, c, support, &self.params));
        for part in [0.5, 0.25] {
            if plan.is_ok() {
                break;
            }
            if let Ok(p) = Self::outcome(crate::planning::plan_lift(&world, q, dz * part, c, support, &self.params)) {
                plan = Ok(p);
            }
        }
        let plan = plan?;
        Ok(Self::motion(plan.trajectory, t0.elapsed().as_secs_f64() * 1e3))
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
        let q = &self.start(q);
        let c = self.carried_in(&world, Some(carried));
        // already lifted off the table by plan_lift
        let mut p = self.params;
        p.lift_height = 0.0;
        let req =
            ThrowRequest { start: *q, carried: c, support: None, goal: ThrowGoal { point: *throw, approach: None } };
        let plan = self
            .workspace_then_joint(|planner, rng| crate::planning::plan_throw(&world, &req, planner, &p, rng))
            .map_err(|(e, _)| e)?;
        Ok(Self::motion(plan.trajectory, t0.elapsed().as_secs_f64() * 1e3))
    }

    /// True when the side grasp of `target` (any of the tilts, the open hand) has a collision
    /// free IK solution in the workcell with no other object on the table.
    fn feasible_alone(&mut self, q: &JointVector, target: &TargetInfo) -> bool {
        let Ok(world) = self.world(&[target]) else { return false };
        let target_id = world.obstacle_id(&obstacle_name(target.id));
        let params = self.params;
        let mut rng = self.next_rng();
        GRASP_TILTS_DEG.iter().any(|&tilt| {
            let goal = grasp_goal(target, tilt);
            crate::planning::grasp_feasible(&world, q, &goal, target_id, &params, params.ik_seeds, &mut rng).is_ok()
        })
    }

    /// Where a joint path (`path`, in order, the hand posed by `hand`) comes within `margin`
    /// (m) of `object`, checked against that object alone: the first such pair, or `None` when
    /// the path keeps clear of it. Used for an object seen after the path was planned, and for
    /// the target along the final approach of a pre-shaped hand.
    pub fn path_meets(
        &self,
        path: &[JointVector],
        hand: crate::kinematics::HandConfig,
        object: &TargetInfo,
        margin: f64,
    ) -> Option<String> {
        let name = obstacle_name(object.id);
        // what cannot be checked counts as met
        let world = match crate::collision::CollisionWorld::new(&self.arm, &[as_obstacle(object)]) {
            Ok(w) => w,
            Err(e) => return Some(format!("cannot check against {name}: {e}")),
        };
        let cfg = crate::collision::CheckConfig::new(hand).with_margin(margin);
        // the world holds the object alone: a pair with anything else is a self pair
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
        let q = &self.start(q);
        let mut rng = self.next_rng();
        let zero = JointVector::zeros();
        let plan = Self::outcome(crate::planning::plan_to_joints(&world, q, &zero, None, &self.params, &mut rng))?;
        Ok(Self::motion(plan.trajectory, t0.elapsed().as_secs_f64() * 1e3))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::{HandConfig, fk};

    fn motion() -> Motion {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let arm = ArmModel::from_urdf_file(root.join("models/powercube_lwa3_bh8.urdf")).expect("urdf");
        Motion::new(arm, &root.join("scenes/table_clearing_workcell.toml"), 1).expect("workcell")
    }

    fn can_at(id: usize, p: Vec3) -> TargetInfo {
        TargetInfo {
            id,
            grasp_point: p + Vec3::new(0.04, 0.0, 0.0),
            normal: Vec3::x(),
            shape: crate::sim::ObjectShape::Cylinder { radius: 0.04, height: 0.12 },
            base_centre: p - Vec3::new(0.0, 0.0, 0.06),
            yaw: 0.0,
        }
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
        let hit = m.path_meets(&path, hand, &can_at(7, mid), 0.01).expect("the path runs through it");
        assert!(hit.contains("object_7"), "{hit}");
        // the same object 0.25 m above every tcp position of the path
        let above =
            Vec3::new(mid.x, mid.y, path.iter().map(|q| fk(&m.arm, q).translation.z).fold(0.0, f64::max) + 0.25);
        assert_eq!(m.path_meets(&path, hand, &can_at(8, above), 0.01), None);
        // and a path that stops short of it, in the same world
        assert_eq!(m.path_meets(&path[..3], hand, &can_at(7, mid), 0.01), None);
    }
}
