//! Gradient-projection inverse kinematics, paper eq. 5: `Δq = J⁺e + (I − J⁺J)·g`, `g = −k∇H(q)`, k ≥ 0
//! (the paper writes `+k∇H` with k < 0: the null-space step DEcreases H, i.e. moves away from the
//! limits). Task error `e`: position `p* − p` (m) and rotation `log(R*·Rᵀ)` (rad), base frame.
//!
//! J⁺ is damped least squares, `J⁺ = Jᵀ(JJᵀ + λ²I)⁻¹`, solved as one 6×6 Cholesky per iteration.
//! Damping rule: `λ² = c·½|e|² + λ₀²` with c = 0.3: the error-dependent Levenberg–Marquardt term
//! of Sugihara (2011), which vanishes at the solution (Newton's quadratic convergence) and bounds
//! the task step near singularities (the zero pose, straight up, is one: rank 3) by
//! `|e|/(2λ) ≤ 1/√(2c) ≈ 1.3 rad` whatever the conditioning of J; `λ₀² = 1e-9·tr(JJᵀ)/m` (m task
//! rows) only keeps the system positive definite. Joint steps are then capped, and the joints
//! wrapped (roll joints, by whole turns, only in [`solve`]) or clamped into the limits.

use super::fk::{ChainState, chain_state, fk_matrix};
use super::jacobian::{Jacobian, jacobian_of_state};
use super::joint_limits::{clamp_to_limits, limit_gradient, limit_objective_floored, wrap_into_limits};
use super::model::ArmModel;
use crate::math::{JointVector, Pose, Vec3};
use nalgebra::{Matrix3, Rotation3, SMatrix, SVector, UnitQuaternion};
use std::time::{Duration, Instant};

/// What the tcp must reach.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum IkTarget {
    /// Full pose (position and orientation).
    Pose(Pose),
    /// Position, and the tcp's z axis (the approach axis) along `approach`; rotation about the
    /// approach axis is free.
    PositionApproach {
        /// Target position, m.
        position: Vec3,
        /// Unit approach direction (the tcp z axis), base frame.
        approach: Vec3,
    },
    /// Position only (m); the orientation is free.
    Position(Vec3),
}

/// Parameters of a full IK solve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IkParams {
    /// Position tolerance, m.
    pub tol_position: f64,
    /// Rotation tolerance, rad (of the full rotation, or of the approach axis).
    pub tol_rotation: f64,
    /// Wall-clock budget for the whole solve, restarts included. The attempt from the seed
    /// always runs to its end (at most `max_iterations` iterations, tens of µs); the budget is
    /// checked between restarts and every few iterations within one.
    pub budget: Duration,
    /// Gain k of the null-space joint-limit term, rad² (0 disables it): the null-space step is
    /// `−k·∇H`, capped at [`IkParams::max_null_step`] per joint.
    pub nullspace_gain: f64,
    /// Iterations per attempt (from the seed, then from each random restart).
    pub max_iterations: usize,
    /// Null-space iterations after convergence that push the solution away from the limits
    /// while keeping it within tolerance (0 = none; ignored when `nullspace_gain` is 0).
    pub polish_iterations: usize,
    /// Largest null-space step per joint and iteration, rad.
    pub max_null_step: f64,
    /// Largest joint step per iteration, rad.
    pub max_joint_step: f64,
    /// Most random restarts (the budget usually ends the solve first).
    pub max_restarts: usize,
}

impl Default for IkParams {
    fn default() -> Self {
        Self {
            tol_position: 1e-5,
            tol_rotation: 1e-5,
            budget: Duration::from_millis(5),
            nullspace_gain: 0.1,
            max_iterations: 80,
            polish_iterations: 10,
            max_null_step: 0.1,
            max_joint_step: 1.0,
            max_restarts: 100_000,
        }
    }
}

/// The result of a full IK solve: always a configuration, with its residual.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IkOutcome {
    /// True when within both tolerances and the joint limits.
    pub converged: bool,
    /// The best configuration found (the closest pose when not converged); always within the
    /// joint limits.
    pub q: JointVector,
    /// Remaining position error, m.
    pub position_error: f64,
    /// Remaining rotation error, rad.
    pub rotation_error: f64,
    /// Iterations over all restarts.
    pub iterations: usize,
    /// Random restarts used.
    pub restarts: usize,
    /// Wall time spent.
    pub elapsed: Duration,
}

/// Which components a resolved-rate step must reach.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StepMode {
    /// Position and full orientation.
    Pose,
    /// Position and the approach (z) axis.
    PositionApproach,
    /// Position only.
    Position,
}

/// Parameters of a resolved-rate step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepParams {
    /// Position tolerance, m.
    pub tol_position: f64,
    /// Rotation tolerance, rad.
    pub tol_rotation: f64,
    /// Newton-like iterations allowed.
    pub max_iterations: usize,
    /// Gain k of the null-space joint-limit term, rad² (0 disables it).
    pub nullspace_gain: f64,
    /// Largest null-space step per joint and iteration, rad.
    pub max_null_step: f64,
    /// Largest joint step per iteration, rad (keeps the motion continuous).
    pub max_joint_step: f64,
}

impl Default for StepParams {
    fn default() -> Self {
        Self {
            tol_position: 1e-4,
            tol_rotation: 1e-3,
            max_iterations: 20,
            nullspace_gain: 0.1,
            max_null_step: 0.02,
            max_joint_step: 0.2,
        }
    }
}

/// The result of a resolved-rate step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepOutcome {
    /// The new configuration (always clamped into the joint limits, never wrapped).
    pub q: JointVector,
    /// True when the target was reached within tolerance.
    pub converged: bool,
    /// True when `q` is within the joint limits (it is clamped there, so this fails only for
    /// non-finite input).
    pub within_limits: bool,
    /// Remaining position error, m.
    pub position_error: f64,
    /// Remaining rotation error, rad.
    pub rotation_error: f64,
    /// Iterations used.
    pub iterations: usize,
    /// True when some joint had to be clamped at a limit on the way.
    pub hit_limit: bool,
}

type TaskMatrix = Jacobian;
type TaskVector = SVector<f64, 6>;
type Sym6 = SMatrix<f64, 6, 6>;

/// A target in the form the iterations use.
#[derive(Debug, Clone, Copy)]
enum Goal {
    Pose { p: Vec3, r: Matrix3<f64> },
    Approach { p: Vec3, z: Vec3 },
    Position { p: Vec3 },
}

impl Goal {
    fn from_target(t: &IkTarget) -> Option<Self> {
        let g = match *t {
            IkTarget::Pose(pose) => {
                Goal::Pose { p: pose.translation.vector, r: pose.rotation.to_rotation_matrix().into_inner() }
            }
            IkTarget::PositionApproach { position, approach } => {
                let n = approach.norm();
                if !(n > 1e-9) {
                    return None;
                }
                Goal::Approach { p: position, z: approach / n }
            }
            IkTarget::Position(p) => Goal::Position { p },
        };
        let finite = match g {
            Goal::Pose { p, r } => p.iter().chain(r.iter()).all(|x| x.is_finite()),
            Goal::Approach { p, z } => p.iter().chain(z.iter()).all(|x| x.is_finite()),
            Goal::Position { p } => p.iter().all(|x| x.is_finite()),
        };
        finite.then_some(g)
    }

    fn from_pose(t: &Pose, mode: StepMode) -> Self {
        let p = t.translation.vector;
        match mode {
            StepMode::Pose => Goal::Pose { p, r: t.rotation.to_rotation_matrix().into_inner() },
            StepMode::PositionApproach => Goal::Approach { p, z: t.rotation * Vec3::z() },
            StepMode::Position => Goal::Position { p },
        }
    }
}

/// Task error and task Jacobian at one configuration. Rows beyond `rows` are zero.
struct Residual {
    e: TaskVector,
    a: TaskMatrix,
    rows: usize,
    position_error: f64,
    rotation_error: f64,
}

impl Residual {
    #[inline]
    fn within(&self, tol_p: f64, tol_r: f64) -> bool {
        self.position_error <= tol_p && self.rotation_error <= tol_r
    }

    /// ½|e|², the Levenberg–Marquardt damping (m² and rad² alike).
    #[inline]
    fn energy(&self) -> f64 {
        0.5 * self.e.norm_squared()
    }
}

/// Axis-angle vector of a rotation matrix (rad), robust up to π.
#[inline]
fn rotation_log(m: &Matrix3<f64>) -> Vec3 {
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*m));
    let (w, v) = if q.w < 0.0 { (-q.w, -q.imag()) } else { (q.w, q.imag()) };
    let s = v.norm();
    if s < 1e-12 { v * 2.0 } else { v * (2.0 * s.atan2(w) / s) }
}

#[inline]
fn residual(s: &ChainState, goal: &Goal) -> Residual {
    let j = jacobian_of_state(s);
    let (p_goal, rows) = match goal {
        Goal::Pose { p, .. } => (p, 6),
        Goal::Approach { p, .. } => (p, 5),
        Goal::Position { p } => (p, 3),
    };
    let ep = p_goal - s.tcp_position;
    let mut e = TaskVector::zeros();
    e.fixed_rows_mut::<3>(0).copy_from(&ep);
    let mut a = TaskMatrix::zeros();
    a.fixed_rows_mut::<3>(0).copy_from(&j.fixed_rows::<3>(0));
    let rotation_error = match goal {
        Goal::Pose { r, .. } => {
            let w = rotation_log(&(r * s.tcp_rotation.transpose()));
            e.fixed_rows_mut::<3>(3).copy_from(&w);
            a.fixed_rows_mut::<3>(3).copy_from(&j.fixed_rows::<3>(3));
            w.norm()
        }
        Goal::Approach { z, .. } => {
            // Rotation taking the current approach axis onto the target one, perpendicular to
            // it; only its components along the current x and y axes are tasks, so spinning
            // about the approach axis is free (a 5-row task).
            let x_c = s.tcp_rotation.column(0).into_owned();
            let y_c = s.tcp_rotation.column(1).into_owned();
            let z_c = s.tcp_rotation.column(2).into_owned();
            let c = z_c.cross(z);
            let (sn, cs) = (c.norm(), z_c.dot(z));
            let angle = sn.atan2(cs);
            let w = if sn > 1e-12 {
                c * (angle / sn)
            } else if cs > 0.0 {
                Vec3::zeros()
            } else {
                x_c * angle
            };
            e[3] = x_c.dot(&w);
            e[4] = y_c.dot(&w);
            let jw = j.fixed_rows::<3>(3);
            a.row_mut(3).copy_from(&(x_c.transpose() * jw));
            a.row_mut(4).copy_from(&(y_c.transpose() * jw));
            angle
        }
        Goal::Position { .. } => 0.0,
    };
    Residual { e, a, rows, position_error: ep.norm(), rotation_error }
}

/// In-place Cholesky of a symmetric positive definite 6×6 matrix (lower triangle); returns the
/// product of the squared pivots (= det) or `None` when not positive definite.
#[inline]
fn cholesky6(m: &mut Sym6) -> Option<f64> {
    let mut det = 1.0;
    for j in 0..6 {
        let mut d = m[(j, j)];
        for k in 0..j {
            d -= m[(j, k)] * m[(j, k)];
        }
        if !(d > 0.0) {
            return None;
        }
        det *= d;
        let l = d.sqrt();
        m[(j, j)] = l;
        for i in (j + 1)..6 {
            let mut s = m[(i, j)];
            for k in 0..j {
                s -= m[(i, k)] * m[(j, k)];
            }
            m[(i, j)] = s / l;
        }
    }
    Some(det)
}

#[inline]
fn cholesky6_solve(l: &Sym6, b: &TaskVector) -> TaskVector {
    let mut y = *b;
    for i in 0..6 {
        let mut s = y[i];
        for k in 0..i {
            s -= l[(i, k)] * y[k];
        }
        y[i] = s / l[(i, i)];
    }
    for i in (0..6).rev() {
        let mut s = y[i];
        for k in (i + 1)..6 {
            s -= l[(k, i)] * y[k];
        }
        y[i] = s / l[(i, i)];
    }
    y
}

/// Levenberg–Marquardt weight c of the damping rule `λ² = c·½|e|² + λ₀²` (Sugihara's c = 1;
/// 0.3 measured best on `bench ik`: fewer iterations, same success).
const LM_WEIGHT: f64 = 0.3;
/// An attempt is abandoned as stalled when ½|e|² has not dropped by [`STALL_FACTOR`] (i.e. the
/// error has not halved) over [`STALL_PERIOD`] iterations.
const STALL_PERIOD: usize = 5;
/// See [`STALL_PERIOD`].
const STALL_FACTOR: f64 = 0.25;
/// Damping floor, as a fraction of the mean diagonal of JJᵀ (keeps M positive definite).
const FLOOR: f64 = 1e-9;

/// `Δq = J⁺(e − J g) + g` with the documented damping rule (see the file header); `None` when
/// the system cannot be factored (non-finite input).
#[inline]
fn dls_step(r: &Residual, g: &JointVector, lm_damping: f64) -> Option<JointVector> {
    let a = &r.a;
    let mut m: Sym6 = a * a.transpose();
    let mut trace = 0.0;
    for i in 0..r.rows {
        trace += m[(i, i)];
    }
    let floor = FLOOR * (trace / r.rows as f64).max(1e-12);
    for i in 0..6 {
        if i < r.rows {
            m[(i, i)] += lm_damping + floor;
        } else {
            m[(i, i)] = 1.0;
        }
    }
    let mut l = m;
    cholesky6(&mut l)?;
    let rhs = r.e - a * g;
    let y = cholesky6_solve(&l, &rhs);
    let dq = a.transpose() * y + g;
    dq.iter().all(|x| x.is_finite()).then_some(dq)
}

/// The null-space drive `g = −k∇H`, capped at `cap` per joint (rad).
#[inline]
fn null_drive(arm: &ArmModel, q: &JointVector, gain: f64, cap: f64) -> JointVector {
    if gain <= 0.0 {
        return JointVector::zeros();
    }
    let mut g = limit_gradient(arm, q) * (-gain);
    let m = g.amax();
    if m > cap {
        g *= cap / m;
    }
    g
}

#[inline]
fn cap_step(dq: &mut JointVector, cap: f64) {
    let m = dq.amax();
    if m > cap {
        *dq *= cap / m;
    }
}

/// The null-space part `(I − J⁺J)·g` of the gradient-projection step at `q` for the task `mode`
/// (J⁺ by the damping rule above with no error term): moves the joints without moving the tcp
/// (to first order). With `g = −k∇H` it lowers H.
pub fn nullspace_projection(arm: &ArmModel, q: &JointVector, mode: StepMode, g: &JointVector) -> JointVector {
    let s = chain_state(arm, q);
    let goal = Goal::from_pose(&s.tcp_pose(), mode);
    let mut r = residual(&s, &goal);
    r.e = TaskVector::zeros();
    dls_step(&r, g, 0.0).unwrap_or_else(JointVector::zeros)
}

/// Resolved-rate motion from `q` to a nearby tcp pose `target` (what the planner calls for each
/// RRT extension: "move the tcp by dx from q"). Each iteration takes the gradient-projection
/// step, with the null-space drive scaled by the remaining error over the first error (so it
/// acts with the motion and fades as the step converges), caps it at `max_joint_step` and clamps
/// the joints into the limits (never wraps them: the motion stays continuous).
pub fn step_towards(
    arm: &ArmModel,
    q: &JointVector,
    target: &Pose,
    mode: StepMode,
    params: &StepParams,
) -> StepOutcome {
    step_towards_posture(arm, q, target, mode, params, None)
}

/// A posture the null-space drive of [`step_towards_posture`] pulls the joints toward.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Posture {
    /// The preferred joint vector (e.g. the goal's IK solution).
    pub q: JointVector,
    /// Gain of the pull per iteration (1: the whole joint offset, before the cap).
    pub gain: f64,
    /// Largest null-space step per joint and iteration with the pull, rad (it replaces
    /// `StepParams::max_null_step` for the sum of both terms).
    pub max_step: f64,
}

/// [`step_towards`] whose null-space drive also pulls the joints toward `posture`:
/// `g = −k∇H + k_p (q_p − q)`, capped at the posture's `max_step` per joint and faded with the
/// error like the joint-limit term. The tcp motion is the same task; only the self-motion differs, so a
/// tree whose every step is taken this way drifts toward the posture's family of solutions.
pub fn step_towards_posture(
    arm: &ArmModel,
    q: &JointVector,
    target: &Pose,
    mode: StepMode,
    params: &StepParams,
    posture: Option<&Posture>,
) -> StepOutcome {
    let goal = Goal::from_pose(target, mode);
    let mut q = clamp_to_limits(arm, q);
    let mut hit_limit = false;
    let mut iterations = 0;
    let mut r = residual(&chain_state(arm, &q), &goal);
    let e0 = r.e.norm().max(1e-12);
    while !r.within(params.tol_position, params.tol_rotation) && iterations < params.max_iterations {
        let fade = (r.e.norm() / e0).min(1.0);
        let limits = null_drive(arm, &q, params.nullspace_gain, params.max_null_step);
        let g = match posture {
            None => limits * fade,
            Some(p) => {
                let mut g = limits + (p.q - q) * p.gain;
                cap_step(&mut g, p.max_step);
                g * fade
            }
        };
        let Some(mut dq) = dls_step(&r, &g, LM_WEIGHT * r.energy()) else { break };
        cap_step(&mut dq, params.max_joint_step);
        let raw = q + dq;
        let next = clamp_to_limits(arm, &raw);
        hit_limit |= next != raw;
        q = next;
        iterations += 1;
        r = residual(&chain_state(arm, &q), &goal);
    }
    StepOutcome {
        q,
        converged: r.within(params.tol_position, params.tol_rotation),
        within_limits: arm.within_limits(&q),
        position_error: r.position_error,
        rotation_error: r.rotation_error,
        iterations,
        hit_limit,
    }
}

/// One attempt from `q`: gradient-projection iterations until converged, stalled, out of
/// iterations or past the deadline.
struct Attempt {
    q: JointVector,
    r: Residual,
    converged: bool,
}

fn descend(
    arm: &ArmModel,
    goal: &Goal,
    q0: JointVector,
    p: &IkParams,
    iterations: &mut usize,
    deadline: Option<Instant>,
) -> Attempt {
    let mut q = wrap_into_limits(arm, &q0);
    let mut r = residual(&chain_state(arm, &q), goal);
    let e0 = r.e.norm().max(1e-12);
    let mut checkpoint = r.energy();
    for it in 0..p.max_iterations {
        if r.within(p.tol_position, p.tol_rotation) {
            return Attempt { q, r, converged: true };
        }
        // Stall test: less than a 2× drop of the error over STALL_PERIOD iterations means a
        // local minimum or a limit in the way; restart.
        if it > 0 && it % STALL_PERIOD == 0 {
            let en = r.energy();
            if en > STALL_FACTOR * checkpoint {
                break;
            }
            checkpoint = en;
            if deadline.is_some_and(|d| Instant::now() >= d) {
                break;
            }
        }
        let fade = (r.e.norm() / e0).min(1.0);
        let g = null_drive(arm, &q, p.nullspace_gain, p.max_null_step) * fade;
        let Some(mut dq) = dls_step(&r, &g, LM_WEIGHT * r.energy()) else { break };
        cap_step(&mut dq, p.max_joint_step);
        q = wrap_into_limits(arm, &(q + dq));
        *iterations += 1;
        r = residual(&chain_state(arm, &q), goal);
    }
    let converged = r.within(p.tol_position, p.tol_rotation);
    Attempt { q, r, converged }
}

/// After convergence: null-space steps that lower H, each followed by Newton corrections back
/// within tolerance; a step is kept only when it ends within tolerance with a lower H.
fn polish(arm: &ArmModel, goal: &Goal, a: Attempt, p: &IkParams, iterations: &mut usize) -> Attempt {
    let mut best = a;
    let mut h = limit_objective_floored(arm, &best.q);
    // Adaptive gain: doubled after a kept step, quartered after a rejected one.
    let mut gain = p.nullspace_gain;
    for _ in 0..p.polish_iterations {
        let g = null_drive(arm, &best.q, gain, p.max_null_step);
        let Some(dq) = dls_step(&best.r, &g, 0.0) else { break };
        if dq.amax() < 1e-6 {
            break;
        }
        let mut q = clamp_to_limits(arm, &(best.q + dq));
        *iterations += 1;
        let mut r = residual(&chain_state(arm, &q), goal);
        for _ in 0..4 {
            if r.within(p.tol_position, p.tol_rotation) {
                break;
            }
            let Some(dq) = dls_step(&r, &JointVector::zeros(), LM_WEIGHT * r.energy()) else { break };
            q = clamp_to_limits(arm, &(q + dq));
            *iterations += 1;
            r = residual(&chain_state(arm, &q), goal);
        }
        let hn = limit_objective_floored(arm, &q);
        if r.within(p.tol_position, p.tol_rotation) && hn < h {
            best = Attempt { q, r, converged: true };
            h = hn;
            gain *= 2.0;
        } else {
            gain *= 0.25;
        }
    }
    best
}

/// Full IK solve with a time budget and seeded random restarts: the first attempt starts from
/// `seed` (wrapped into the limits), later ones from configurations drawn uniformly within the
/// limits from `rng`. Returns the first converged solution (polished by the null-space term), or
/// the closest one found when the budget runs out. A non-finite target or a zero approach vector
/// returns the seed, not converged, with infinite errors.
pub fn solve(
    arm: &ArmModel,
    target: &IkTarget,
    seed: &JointVector,
    params: &IkParams,
    rng: &mut impl rand::Rng,
) -> IkOutcome {
    let start = Instant::now();
    let deadline = start.checked_add(params.budget);
    let Some(goal) = Goal::from_target(target) else {
        return IkOutcome {
            converged: false,
            q: wrap_into_limits(arm, seed),
            position_error: f64::INFINITY,
            rotation_error: f64::INFINITY,
            iterations: 0,
            restarts: 0,
            elapsed: start.elapsed(),
        };
    };
    let mut iterations = 0;
    let mut restarts = 0;
    let mut q0 = *seed;
    let mut best: Option<Attempt> = None;
    loop {
        // The attempt from the seed runs to its end (at most `max_iterations`); restarts stop
        // at the deadline.
        let a = descend(arm, &goal, q0, params, &mut iterations, if restarts == 0 { None } else { deadline });
        if a.converged {
            let a = if params.nullspace_gain > 0.0 && params.polish_iterations > 0 {
                polish(arm, &goal, a, params, &mut iterations)
            } else {
                a
            };
            best = Some(a);
            break;
        }
        if best.as_ref().is_none_or(|b| a.r.energy() < b.r.energy()) {
            best = Some(a);
        }
        if restarts >= params.max_restarts || deadline.is_none_or(|d| Instant::now() >= d) {
            break;
        }
        restarts += 1;
        q0 = JointVector::from_fn(|i, _| rng.random_range(arm.joints[i].lower..=arm.joints[i].upper));
    }
    // `best` is always set: the loop runs at least one attempt.
    let (q, position_error, rotation_error, converged) = match best {
        Some(b) => (b.q, b.r.position_error, b.r.rotation_error, b.converged && arm.within_limits(&b.q)),
        None => (wrap_into_limits(arm, seed), f64::INFINITY, f64::INFINITY, false),
    };
    IkOutcome { converged, q, position_error, rotation_error, iterations, restarts, elapsed: start.elapsed() }
}

/// Position and rotation error of `q` against `target` (m, rad; the rotation error of a
/// [`IkTarget::PositionApproach`] is the angle between the approach axes, 0 for a position).
pub fn target_error(arm: &ArmModel, q: &JointVector, target: &IkTarget) -> (f64, f64) {
    let (p, r) = fk_matrix(arm, q);
    match target {
        IkTarget::Pose(t) => {
            let w = rotation_log(&(t.rotation.to_rotation_matrix().into_inner() * r.transpose()));
            ((t.translation.vector - p).norm(), w.norm())
        }
        IkTarget::PositionApproach { position, approach } => {
            let z = r.column(2).into_owned();
            ((position - p).norm(), z.cross(approach).norm().atan2(z.dot(approach)))
        }
        IkTarget::Position(t) => ((t - p).norm(), 0.0),
    }
}

/// The other joint vectors that put every joint's axis and the tcp exactly where `q` does:
/// a roll–pitch–roll triple (joints i, i+1, i+2, axes z, y, z, the links between them along z)
/// turns into `(q_i + π, −q_{i+1}, q_{i+2} + π)` with the same product of rotations, so its
/// links are only turned half a turn about their own axes. The triples tried start at joints 1,
/// 3 and 5 (shoulder, elbow, wrist; composed, up to 7 twins). A twin is kept only when it is
/// within the joint limits (rolls wrapped into [−π, π]) and FK confirms it: every joint origin
/// and axis line (a pitch axis turns to point the other way), and the tcp pose, within 1e-9 of
/// `q`'s (an arm whose chain is not of this kind has none). The twins of a goal differ from it
/// by π in some roll: a planner that has to move continuously from a start is offered the twin
/// nearest it.
pub fn twins(arm: &ArmModel, q: &JointVector) -> Vec<JointVector> {
    let reference = chain_state(arm, q);
    let wrap = |x: f64| {
        let y = (x + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
        if (y - x).abs() < 1e-12 { x } else { y }
    };
    let mut out = Vec::new();
    for mask in 1u32..8 {
        let mut t = *q;
        // the triples 1-2-3, 3-4-5, 5-6-7 of the 7-joint vector
        for (bit, i) in [0usize, 2, 4].into_iter().enumerate() {
            if mask & (1 << bit) != 0 {
                t[i] = wrap(t[i] + std::f64::consts::PI);
                t[i + 1] = -t[i + 1];
                t[i + 2] = wrap(t[i + 2] + std::f64::consts::PI);
            }
        }
        if !arm.within_limits(&t) {
            continue;
        }
        let c = chain_state(arm, &t);
        let same = (0..t.len()).all(|k| {
            let (a, b) = (c.axes[k], reference.axes[k]);
            (c.origins[k] - reference.origins[k]).norm() < 1e-9 && ((a - b).norm() < 1e-9 || (a + b).norm() < 1e-9)
        }) && (c.tcp_position - reference.tcp_position).norm() < 1e-9
            && (c.tcp_rotation - reference.tcp_rotation).norm() < 1e-9;
        if same {
            out.push(t);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::fk;
    use crate::kinematics::joint_limits::mid_range;
    use rand::{Rng, SeedableRng};
    use std::path::PathBuf;

    fn arm() -> ArmModel {
        ArmModel::from_urdf_file(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("models/powercube_lwa3_bh8.urdf"))
            .expect("urdf")
    }

    #[test]
    fn twins_put_every_joint_axis_and_the_tcp_where_the_original_does() {
        let arm = arm();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let (lo, hi) = (arm.lower(), arm.upper());
        for _ in 0..200 {
            let q = JointVector::from_fn(|i, _| rng.random_range(lo[i]..hi[i]));
            let reference = fk::fk_frames(&arm, &q);
            let twins = twins(&arm, &q);
            // the PowerCube's roll-pitch chain: 7 twins, unless a roll turned by π leaves its limit
            assert!(twins.len() <= 7);
            for t in &twins {
                assert!(arm.within_limits(t));
                assert!((t - q).amax() > 3.0, "a twin turns some roll by π: {t:?} vs {q:?}");
                let f = fk::fk_frames(&arm, t);
                for k in 0..q.len() {
                    assert!((f.origins[k] - reference.origins[k]).norm() < 1e-9);
                }
                assert!((f.tcp.translation.vector - reference.tcp.translation.vector).norm() < 1e-9);
                assert!(f.tcp.rotation.angle_to(&reference.tcp.rotation) < 1e-9);
            }
        }
        // away from the roll limits all 7 exist
        let q = JointVector::from_column_slice(&[0.3, 0.4, -0.5, 0.6, 0.7, -0.8, 0.9]);
        assert_eq!(twins(&arm, &q).len(), 7);
    }

    fn random_q(arm: &ArmModel, rng: &mut impl Rng) -> JointVector {
        JointVector::from_fn(|i, _| rng.random_range(arm.joints[i].lower..arm.joints[i].upper))
    }

    #[test]
    fn rotation_log_matches_nalgebra() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        for _ in 0..1000 {
            let v = Vec3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0));
            let v = v.normalize() * rng.random_range(0.0..std::f64::consts::PI);
            let m = Rotation3::new(v).into_inner();
            assert!((rotation_log(&m) - v).norm() < 1e-9, "{v:?}");
        }
    }

    #[test]
    fn cholesky_solves_a_spd_system() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(6);
        let b = SMatrix::<f64, 6, 6>::from_fn(|_, _| rng.random_range(-1.0..1.0));
        let m = b * b.transpose() + Sym6::identity() * 0.1;
        let x = TaskVector::from_fn(|i, _| i as f64 - 2.0);
        let mut l = m;
        let det = cholesky6(&mut l).expect("spd");
        assert!((det - m.determinant()).abs() < 1e-9 * det.abs().max(1.0));
        assert!((cholesky6_solve(&l, &(m * x)) - x).norm() < 1e-9);
    }

    #[test]
    fn solves_from_the_singular_zero_pose() {
        let a = arm();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(8);
        let q_t = JointVector::from_column_slice(&[0.4, 0.6, 0.0, 1.2, 0.0, 0.8, 0.0]);
        let target = IkTarget::Pose(fk(&a, &q_t));
        let out = solve(&a, &target, &JointVector::zeros(), &IkParams::default(), &mut rng);
        assert!(out.converged, "{out:?}");
        let (ep, er) = target_error(&a, &out.q, &target);
        assert!(ep < 1e-5 && er < 1e-5);
    }

    #[test]
    fn position_approach_leaves_the_spin_free() {
        let a = arm();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        for _ in 0..50 {
            let t = fk(&a, &random_q(&a, &mut rng));
            let target =
                IkTarget::PositionApproach { position: t.translation.vector, approach: t.rotation * Vec3::z() * 2.0 };
            let seed = random_q(&a, &mut rng);
            let out = solve(&a, &target, &seed, &IkParams::default(), &mut rng);
            assert!(out.converged, "{out:?}");
            let (ep, er) = target_error(&a, &out.q, &target);
            assert!(ep < 1e-5 && er < 1e-5, "{ep} {er}");
        }
        // Position only.
        let p = fk(&a, &random_q(&a, &mut rng)).translation.vector;
        let out = solve(&a, &IkTarget::Position(p), &mid_range(&a), &IkParams::default(), &mut rng);
        assert!(out.converged && (fk(&a, &out.q).translation.vector - p).norm() < 1e-5);
    }

    #[test]
    fn unreachable_target_returns_the_closest_pose_within_the_budget() {
        let a = arm();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(10);
        let target = IkTarget::Position(Vec3::new(2.0, 0.0, 0.5));
        // the wall-clock budget ends the restarts (bounded loosely: the machine may be busy)
        let params = IkParams { budget: Duration::from_millis(2), ..IkParams::default() };
        let out = solve(&a, &target, &JointVector::zeros(), &params, &mut rng);
        assert!(!out.converged);
        assert!(out.elapsed < Duration::from_secs(2), "{:?}", out.elapsed);
        assert!(a.within_limits(&out.q));
        // the closest pose, from a fixed number of restarts (not a wall-clock budget, so the
        // result does not depend on how busy the machine is)
        let params = IkParams { budget: Duration::from_secs(60), max_restarts: 40, ..IkParams::default() };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let out = solve(&a, &target, &JointVector::zeros(), &params, &mut rng);
        assert!(!out.converged);
        assert!(a.within_limits(&out.q));
        // Reach is 1.2672 m from the shoulder at z = 0.25: the closest point is ~ (1.2672·cos, 0, ·).
        let shoulder = Vec3::new(0.0, 0.0, 0.25);
        let best = (target_error(&a, &out.q, &target).0, out.position_error);
        let ideal = (Vec3::new(2.0, 0.0, 0.5) - shoulder).norm() - (1.2672 - 0.25);
        assert!((best.0 - best.1).abs() < 1e-12);
        assert!(best.0 < ideal + 1e-3, "closest {} vs ideal {ideal}", best.0);
        // Non-finite and degenerate targets.
        let nan = IkTarget::Position(Vec3::new(f64::NAN, 0.0, 0.0));
        assert!(!solve(&a, &nan, &JointVector::zeros(), &params, &mut rng).converged);
        let zero = IkTarget::PositionApproach { position: Vec3::new(0.5, 0.0, 0.5), approach: Vec3::zeros() };
        assert!(!solve(&a, &zero, &JointVector::zeros(), &params, &mut rng).converged);
    }

    #[test]
    fn step_towards_follows_a_short_cartesian_move() {
        let a = arm();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(13);
        let sp = StepParams::default();
        let (mut tried, mut converged) = (0, 0);
        while tried < 300 {
            let q = random_q(&a, &mut rng);
            // Well-conditioned starts: the elbow and wrist bent, 10% of the range from the limits
            // (a straight elbow or wrist is singular and a 2 cm move may be impossible there).
            let bent = q[1].abs() > 0.3 && q[3].abs() > 0.5 && q[5].abs() > 0.3;
            if !bent || crate::kinematics::joint_limits::near_limit(&a, &q, 0.1) {
                continue;
            }
            tried += 1;
            let t = fk(&a, &q);
            let dx = Vec3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0));
            let target = Pose::from_parts((t.translation.vector + dx.normalize() * 0.02).into(), t.rotation);
            for mode in [StepMode::Pose, StepMode::PositionApproach, StepMode::Position] {
                let out = step_towards(&a, &q, &target, mode, &sp);
                assert!(out.within_limits && a.within_limits(&out.q));
                let got = fk(&a, &out.q);
                let ep = (got.translation.vector - target.translation.vector).norm();
                assert!((ep - out.position_error).abs() < 1e-12);
                if out.converged {
                    converged += 1;
                    assert!(ep <= sp.tol_position);
                    let er = match mode {
                        StepMode::Pose => got.rotation.angle_to(&target.rotation),
                        StepMode::PositionApproach => (got.rotation * Vec3::z()).angle(&(target.rotation * Vec3::z())),
                        StepMode::Position => 0.0,
                    };
                    assert!(er <= sp.tol_rotation + 1e-12, "{mode:?}: {er}");
                    // a short move: small, continuous joint motion
                    assert!((out.q - q).amax() < 0.5, "{mode:?}: jump {}", (out.q - q).amax());
                } else {
                    assert!(out.hit_limit || out.iterations == sp.max_iterations, "{out:?}");
                }
            }
        }
        assert!(converged >= 891, "{converged}/900 short moves converged");
    }

    #[test]
    fn the_posture_pull_moves_the_joints_toward_the_posture_and_the_tcp_to_the_same_target() {
        let a = arm();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(14);
        let sp = StepParams::default();
        let (mut tried, mut closer, mut sum_with, mut sum_without) = (0, 0, 0.0, 0.0);
        while tried < 200 {
            let q = random_q(&a, &mut rng);
            let bent = q[1].abs() > 0.3 && q[3].abs() > 0.5 && q[5].abs() > 0.3;
            if !bent || crate::kinematics::joint_limits::near_limit(&a, &q, 0.1) {
                continue;
            }
            let t = fk(&a, &q);
            let dx = Vec3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0));
            let target = Pose::from_parts((t.translation.vector + dx.normalize() * 0.03).into(), t.rotation);
            let offset = JointVector::from_fn(|_, _| rng.random_range(-0.5..0.5));
            let posture = Posture { q: q + offset, gain: 1.0, max_step: 0.05 };
            let plain = step_towards(&a, &q, &target, StepMode::Pose, &sp);
            let pulled = step_towards_posture(&a, &q, &target, StepMode::Pose, &sp, Some(&posture));
            if !(plain.converged && pulled.converged) {
                continue;
            }
            tried += 1;
            // the same task: the tcp is on the target either way
            assert!(pulled.position_error <= sp.tol_position && pulled.rotation_error <= sp.tol_rotation);
            let (dw, dn) = ((pulled.q - posture.q).norm(), (plain.q - posture.q).norm());
            closer += usize::from(dw < dn);
            sum_with += dw;
            sum_without += dn;
        }
        assert!(closer >= 180, "{closer}/200 steps ended nearer the posture");
        assert!(sum_with < 0.99 * sum_without, "{sum_with} vs {sum_without}");
    }
}
