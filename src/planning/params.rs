//! Every parameter of a plan with its documented default, and which planner makes it.
//! Units: metres, radians, seconds; the margins are distances kept from every obstacle (a
//! collision, distance 0, is never accepted).

use super::goal_region::PhiParams;
use super::rrt::RrtParams;
use super::rrt_connect::ConnectParams;
use crate::collision::DEFAULT_MARGIN;
use crate::kinematics::{HandConfig, IkParams, StepParams};
use std::time::Duration;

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
    /// The carried object's margin from the obstacles on the carry beyond `carried_zone` of the
    /// lift's top, m (2.5 cm): the object is modelled as it was held at the grasp, but lifting
    /// turns it in the fingers (a chips can 5°, its bottom 1 cm, in
    /// tests/scenes/object_in_the_path.toml, where the 1 cm margin let it strike the box beside it).
    pub carried_margin: f64,
    /// Radius around the top of the lift within which the carried object keeps only `margin`,
    /// m (5 cm): a neighbour standing close beside it must not forbid every way out.
    pub carried_zone: f64,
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
    /// Throw plans tried, one per throw orientation (the nearest first): 16. Each orientation is
    /// a different arm posture, and a tree that cannot reach one often reaches the next; only a
    /// throw the earlier attempts could not plan takes the later ones, so every plan they find
    /// stays the same.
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
            carried_margin: 0.025,
            carried_zone: 0.05,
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
    /// the same plan on any machine and under any load. The closed loop plans with these. Each IK
    /// solve stops after [`DETERMINISTIC_IK_RESTARTS`] random restarts (every goal orientation is
    /// already tried from several seeds), so a goal with no IK solution costs a bounded time.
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
