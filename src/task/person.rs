//! The person who brings the objects (paper §4: objects are placed by hand): a mocap hand enters
//! the camera's view from the far side of the table, carries the object over the table at its
//! entry height, lowers it straight down to its place, sets it down, lets go and withdraws.
//! Deliveries are serialised (one person). Times in s, poses in the base frame. The person
//! holds the object through a weld (a person's grip), unlike the robot, whose grasp is friction
//! only.

use crate::math::{Pose, Vec3};
use crate::sim::Sim;
use nalgebra::{Translation3, UnitQuaternion};

/// Where the person stands: beyond the table's far edge, out of the camera's view.
const START_X: f64 = -1.45;
/// Height of the hand when it enters and leaves, m.
const START_Z: f64 = 1.05;
/// Hand pose offset above the object's top (the palm rests on the object).
const GRIP_ABOVE_TOP: f64 = 0.016;
/// Phase durations, s: carry over, lower, let go, rise, withdraw.
const CARRY: f64 = 2.0;
/// The share of [`CARRY`] spent crossing over the table at the entry height; the rest is the
/// descent straight down to just above the spot. A person lifts an object over what already
/// stands on the table: a straight slant from the entry point would sweep the carried object
/// through taller objects nearer the far edge (a trial's chips can was knocked over so).
const CROSS: f64 = 0.65;
const LOWER: f64 = 1.0;
const LET_GO: f64 = 0.3;
const RISE: f64 = 0.6;
const WITHDRAW: f64 = 1.5;
/// Height above the table the object is let go from, m.
const DROP: f64 = 0.003;
/// The person does not reach in while the robot's hand or wrist is within this horizontal
/// distance of the spot (m): people keep clear of a moving arm.
const KEEP_CLEAR: f64 = 0.30;
/// How long the person waits before looking again, s.
const WAIT_STEP: f64 = 0.5;
/// Longest the person waits for the arm to leave, s; then the object is brought anyway.
const MAX_WAIT: f64 = 30.0;

/// One delivery: object index in the sim, its table pose and height.
#[derive(Debug, Clone, PartialEq)]
pub struct Delivery {
    /// Index of the object in [`Sim::objects`].
    pub object: usize,
    /// Pose of the object's centre once set down.
    pub pose: Pose,
    /// Object height, m.
    pub height: f64,
    /// Scheduled start, s (the person starts when free).
    pub start: f64,
}

/// What the person is doing at a time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PersonPhase {
    /// Out of view.
    Away,
    /// Bringing object `i`.
    Carrying(usize),
    /// Withdrawing after setting object `i` down.
    Withdrawing(usize),
}

/// The person's schedule and state.
#[derive(Debug, Clone)]
pub struct Person {
    deliveries: Vec<Delivery>,
    started: Vec<bool>,
    released: Vec<bool>,
    waited: Vec<f64>,
}

fn smooth(s: f64) -> f64 {
    let s = s.clamp(0.0, 1.0);
    s * s * (3.0 - 2.0 * s)
}

fn lerp(a: &Vec3, b: &Vec3, s: f64) -> Vec3 {
    a + (b - a) * smooth(s)
}

impl Person {
    /// Schedules deliveries (serialised: each starts when the previous one has ended).
    pub fn new(mut deliveries: Vec<Delivery>) -> Self {
        deliveries.sort_by(|a, b| a.start.total_cmp(&b.start));
        let mut free_at: f64 = 0.0;
        for d in &mut deliveries {
            d.start = d.start.max(free_at);
            free_at = d.start + Self::duration();
        }
        let n = deliveries.len();
        Self { deliveries, started: vec![false; n], released: vec![false; n], waited: vec![0.0; n] }
    }

    /// True when the robot's hand and wrist keep [`KEEP_CLEAR`] from the spot `c` (the person
    /// looks at the arm: the simulated world, not the pipeline).
    fn arm_clear(sim: &Sim, c: &Vec3) -> bool {
        let tcp = sim.tcp_pose_truth();
        let wrist = tcp * nalgebra::Point3::new(0.0, 0.0, -0.25);
        [tcp.translation.vector, wrist.coords].iter().all(|p| (p.xy() - c.xy()).norm() >= KEEP_CLEAR)
    }

    /// Puts delivery `k` and every later one off by `dt` seconds (one person, in order).
    fn postpone(&mut self, k: usize, dt: f64) {
        self.waited[k] += dt;
        for d in &mut self.deliveries[k..] {
            d.start += dt;
        }
    }

    /// Duration of one delivery, s.
    pub fn duration() -> f64 {
        CARRY + LOWER + LET_GO + RISE + WITHDRAW
    }

    /// The deliveries with their actual start times.
    pub fn deliveries(&self) -> &[Delivery] {
        &self.deliveries
    }

    /// Time at which delivery `k` lets go of its object, s.
    pub fn release_time(&self, k: usize) -> f64 {
        self.deliveries[k].start + CARRY + LOWER
    }

    /// Time after which the person has left the view for good, s.
    pub fn done_time(&self) -> f64 {
        self.deliveries.last().map(|d| d.start + Self::duration()).unwrap_or(0.0)
    }

    fn hand_rotation() -> UnitQuaternion<f64> {
        // the forearm (hand frame -y) points back toward the person at -x
        UnitQuaternion::from_euler_angles(0.0, 0.0, -std::f64::consts::FRAC_PI_2)
    }

    fn hand_pose(p: Vec3) -> Pose {
        Pose::from_parts(Translation3::from(p), Self::hand_rotation())
    }

    /// Moves the person for simulated time `t` (call before each physics step).
    pub fn update(&mut self, sim: &mut Sim, t: f64) -> PersonPhase {
        for k in 0..self.deliveries.len() {
            let d = self.deliveries[k].clone();
            let t0 = d.start;
            let t_end = t0 + Self::duration();
            if t < t0 || t >= t_end {
                continue;
            }
            let c = d.pose.translation.vector;
            let top = c.z + d.height / 2.0;
            let start = Vec3::new(START_X, c.y, START_Z.max(top + 0.35));
            let above = Vec3::new(c.x, c.y, top + GRIP_ABOVE_TOP + 0.12);
            let down = Vec3::new(c.x, c.y, top + GRIP_ABOVE_TOP + DROP);
            if !self.started[k] && self.waited[k] < MAX_WAIT && !Self::arm_clear(sim, &c) {
                self.postpone(k, WAIT_STEP);
                continue;
            }
            if !self.started[k] {
                // the person picks the object up out of view and grips it
                self.started[k] = true;
                sim.set_human_hand(&Self::hand_pose(start));
                let obj = Pose::from_parts(
                    Translation3::from(start - Vec3::new(0.0, 0.0, GRIP_ABOVE_TOP + d.height / 2.0)),
                    d.pose.rotation,
                );
                sim.set_object_pose(d.object, &obj);
                sim.set_carried(d.object, true);
            }
            let tau = t - t0;
            let over = Vec3::new(c.x, c.y, start.z);
            let p = if tau < CROSS * CARRY {
                lerp(&start, &over, tau / (CROSS * CARRY))
            } else if tau < CARRY {
                lerp(&over, &above, (tau - CROSS * CARRY) / ((1.0 - CROSS) * CARRY))
            } else if tau < CARRY + LOWER {
                lerp(&above, &down, (tau - CARRY) / LOWER)
            } else if tau < CARRY + LOWER + LET_GO {
                if !self.released[k] {
                    self.released[k] = true;
                    sim.set_carried(d.object, false);
                }
                down
            } else if tau < CARRY + LOWER + LET_GO + RISE {
                lerp(&down, &above, (tau - CARRY - LOWER - LET_GO) / RISE)
            } else {
                lerp(&above, &(start + Vec3::new(0.0, 0.0, 0.5)), (tau - CARRY - LOWER - LET_GO - RISE) / WITHDRAW)
            };
            sim.set_human_hand(&Self::hand_pose(p));
            return if self.released[k] { PersonPhase::Withdrawing(k) } else { PersonPhase::Carrying(k) };
        }
        // away: park out of view
        sim.set_human_hand(&Self::hand_pose(Vec3::new(START_X - 0.5, -1.5, 1.6)));
        PersonPhase::Away
    }
}
