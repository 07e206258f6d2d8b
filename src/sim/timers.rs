//! MuJoCo's own stage timers: the clock they read (`mjcb_time`, installed once per process) and
//! where a run's steps spent their time.

use super::Sim;
use std::sync::Once;

static TIMER: Once = Once::new();

/// Seconds since the process's first call: MuJoCo's clock for its per-stage timers.
extern "C" fn seconds_now() -> f64 {
    static START: std::sync::OnceLock<std::time::Instant> = std::sync::OnceLock::new();
    START.get_or_init(std::time::Instant::now).elapsed().as_secs_f64()
}

/// Installs MuJoCo's timer callback, so that `mj_step` times its stages ([`Sim::physics_stages`]).
/// It costs about 15 clock reads a step (under 1% of a step of this scene).
pub(super) fn install_timer() {
    TIMER.call_once(|| {
        // SAFETY: called once per process (Once guards it), before the first step of any model;
        // the callback is thread-safe (it reads a monotonic clock) and never fails.
        unsafe { mujoco_rs::mujoco_c::mjcb_time = Some(seconds_now) };
    });
}

/// Where `mj_step`'s time went, summed over the steps since the data was made (MuJoCo's own
/// timers, s).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct PhysicsStages {
    /// Steps timed.
    pub steps: u64,
    /// Whole steps.
    pub step_s: f64,
    /// Kinematics, inertia and the rest of the position stage but collision and constraints.
    pub kinematics_s: f64,
    /// Collision detection: broad phase.
    pub collision_broad_s: f64,
    /// Collision detection: narrow phase.
    pub collision_narrow_s: f64,
    /// Making the constraints (contacts, equalities, limits) and their projection.
    pub make_constraints_s: f64,
    /// Velocity-dependent terms.
    pub velocity_s: f64,
    /// Actuation.
    pub actuation_s: f64,
    /// The constraint solver.
    pub solver_s: f64,
    /// Integration.
    pub advance_s: f64,
}

impl PhysicsStages {
    /// Adds `o`'s steps and times to these.
    pub fn add(&mut self, o: &Self) {
        self.steps += o.steps;
        for (a, b) in self.times_mut().into_iter().zip(o.times()) {
            *a += b;
        }
    }

    /// Scales the steps and times by `k` (a mean over trials: `1 / trials`).
    pub fn scale(&mut self, k: f64) {
        self.steps = (self.steps as f64 * k).round() as u64;
        for a in self.times_mut() {
            *a *= k;
        }
    }

    fn times(&self) -> [f64; 9] {
        [
            self.step_s,
            self.kinematics_s,
            self.collision_broad_s,
            self.collision_narrow_s,
            self.make_constraints_s,
            self.velocity_s,
            self.actuation_s,
            self.solver_s,
            self.advance_s,
        ]
    }

    fn times_mut(&mut self) -> [&mut f64; 9] {
        [
            &mut self.step_s,
            &mut self.kinematics_s,
            &mut self.collision_broad_s,
            &mut self.collision_narrow_s,
            &mut self.make_constraints_s,
            &mut self.velocity_s,
            &mut self.actuation_s,
            &mut self.solver_s,
            &mut self.advance_s,
        ]
    }
}

impl Sim {
    /// Where the steps' time went, by MuJoCo's stage timers.
    pub fn physics_stages(&self) -> PhysicsStages {
        use mujoco_rs::mujoco_c::mjtTimer::*;
        let t = self.data.timer();
        let d = |k: mujoco_rs::mujoco_c::mjtTimer| t[k as usize].duration;
        let position = d(mjTIMER_POSITION);
        let (broad, narrow) = (d(mjTIMER_COL_BROAD), d(mjTIMER_COL_NARROW));
        let make = d(mjTIMER_POS_MAKE) + d(mjTIMER_POS_PROJECT);
        PhysicsStages {
            steps: t[mjTIMER_STEP as usize].number.max(0) as u64,
            step_s: d(mjTIMER_STEP),
            kinematics_s: (position - broad - narrow - make).max(0.0),
            collision_broad_s: broad,
            collision_narrow_s: narrow,
            make_constraints_s: make,
            velocity_s: d(mjTIMER_VELOCITY),
            actuation_s: d(mjTIMER_ACTUATION),
            solver_s: d(mjTIMER_CONSTRAINT),
            advance_s: d(mjTIMER_ADVANCE),
        }
    }
}
