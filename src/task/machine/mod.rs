//! The table-clearing state machine of the paper's §4.4, as data: zero pose, idle, watching; a
//! new stable target → plan to the grasp, approach, close, lift, check the grasp, plan to the
//! throw point, release; the next waiting target is taken from there; when nothing is left,
//! back to the zero pose. [`Machine::step`] decides from a [`Percept`] (what the camera, the
//! arm and the hand report at one physics step) and answers with [`Command`]s for the world
//! loop to carry out; it never touches the simulator. Times in s of simulated time.

use super::log::ExecutedPlan;
use super::motion::{GraspMotion, Motion, PlanFailure, PlannedMotion};
use super::outcome::{Event, FailureStage, Milestone, TaskState};
use super::perceive::{FrameNews, SeenRegion, TargetInfo};
use crate::control::{Follower, HandController, HandPhase, JointTrajectory};
use crate::kinematics::{HandConfig, LinkShape};
use crate::math::{JointVector, Pose, Vec3};
use crate::sim::HandState;
use std::collections::VecDeque;
use std::time::Instant;

/// The throw point above the bin (paper §4: (−0.700, 0.550, 0.250) m).
pub const THROW_POINT: [f64; 3] = [-0.700, 0.550, 0.250];

/// How long the arm waits at idle, with nothing queued and the person gone, before it ends the
/// run (or goes home first when a skipped last target left it elsewhere), s.
pub const IDLE_BEFORE_END_S: f64 = 3.0;
/// Longest the hand closes before the lift starts anyway (the grasp check then judges it), s.
pub const CLOSE_TIMEOUT_S: f64 = 3.5;
/// How long the opened hand is given to let go before the arm moves on, s.
pub const RELEASE_S: f64 = 0.8;
/// How long after the person's last delivery ends the person counts as gone for good, s.
pub const PERSON_GONE_AFTER_S: f64 = 2.5;
/// How long nothing may move in view before a held reach goes on, s.
pub const QUIET_S: f64 = 0.3;
/// Longest one motion holds for motion in view, s (then it goes on: an object rolling on the
/// table must not stall the robot for good).
pub const MAX_HOLD_S: f64 = 10.0;
/// Longest wait for the arm to settle after a trajectory's end, s.
pub const SETTLE_MAX_S: f64 = 0.5;
/// Sampling of a path when it is checked against a newly seen object, s of trajectory time.
const RECHECK_DT_S: f64 = 0.02;
/// Sampling of an executed plan for the log's joint plots, s.
const EXECUTED_DT_S: f64 = 0.02;
/// The lift after a grasp, m.
const LIFT_M: f64 = 0.10;

/// Joint error (rad) under which the arm counts as settled at a trajectory's end.
const SETTLE_RAD: f64 = 0.5e-3;
/// The arm is at the zero pose when no joint is farther from 0 than this, rad (the servos hold
/// it within about 2 mrad).
const AT_ZERO_RAD: f64 = 0.02;
/// Two estimates of objects' base centres closer than this (m) are of the same object.
const NEAR_M: f64 = 0.06;
/// Most times a target blocked by its neighbours waits for the others to be cleared.
const MAX_DEFERRALS: usize = 2;
/// Ids of the regions' obstacles in the planner's world start here (detector ids are small).
pub const REGION_ID_BASE: usize = 1_000_000;

/// What the world reports at one physics step, before it is taken.
pub struct Percept<'a> {
    /// Simulated time, s.
    pub t: f64,
    /// Physics time step, s.
    pub dt: f64,
    /// Measured joint angles, rad.
    pub q: JointVector,
    /// Measured hand.
    pub hand_state: HandState,
    /// The hand's controller (read only: its phase and grasp check).
    pub hand: &'a HandController,
    /// What the camera's frame of this step showed, when one was taken.
    pub frame: Option<FrameNews>,
    /// When the person's last delivery ends, s.
    pub person_done_s: f64,
}

/// What the hand is told to do.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum HandAction {
    /// Close until every finger stalls, then hold.
    Close,
    /// Open from where the fingers are.
    Open,
    /// Open to this proximal angle, rad (a pre-shape; the open angle for the open hand).
    Preshape(f64),
}

/// A failed target's stage and why.
pub type Failure = (FailureStage, String);

/// What the world loop carries out, in order, before the physics step.
#[derive(Debug)]
pub enum Command {
    /// The servos' reference for the coming step (position, velocity).
    ArmReference(JointVector, JointVector),
    /// The hand.
    Hand(HandAction),
    /// An event for the log; with a milestone, the observer annotates it first.
    Log(Event, Option<Milestone>),
    /// The detector forgets a target, so the object is reported again once it is still.
    Forget(usize),
    /// A target's outcome: `None` cleared (released over the bin), else why it failed.
    Outcome(usize, Option<Failure>),
    /// A plan started, for the log's joint plots.
    Executed(ExecutedPlan),
    /// The run ends here; `Some` when it is cut short, with why.
    Stop(Option<Failure>),
}

enum Phase {
    Background,
    Idle,
    Following {
        follower: Follower,
        then: Next,
        state: TaskState,
    },
    Closing {
        since: f64,
    },
    Releasing {
        since: f64,
    },
    /// A throw or the way home that found no plan beside something not yet recognised: tried
    /// again at `retry_at`; the wait began at `since`.
    Waiting {
        retry: Retry,
        retry_at: f64,
        since: f64,
    },
}

/// What a [`Phase::Waiting`] tries again.
enum Retry {
    Throw(Box<Job>),
    Zero,
}

#[derive(Clone, Copy, PartialEq)]
enum Next {
    Approach,
    Close,
    CheckGrasp,
    Release,
    Idle,
}

/// Why a grasp is let go of, in the event log's words.
struct LetGo {
    /// The event after the first failure.
    first: String,
    /// The event after the second.
    second: String,
    /// The outcome recorded after the second.
    failure: Failure,
}

/// The §4.4 machine: its phase, the queue of waiting targets, the one in hand, and the planner
/// it asks (pure: no simulator).
pub struct Machine {
    motion: Motion,
    open_angle: f64,
    phase: Phase,
    queue: VecDeque<Job>,
    current: Option<Job>,
    ledger: Ledger,
    carried: Option<TargetInfo>,
    idle_since: f64,
    /// The last frame in which something other than the robot moved in view.
    last_moving_t: f64,
    /// The motion under way meets an object seen after it was planned: stop, then plan again.
    replan: bool,
    /// What the camera sees on the table, as of the last frame.
    regions: Vec<SeenRegion>,
    /// The regions the motion under way was checked against since it was planned.
    checked: Vec<crate::perception::Footprint>,
    /// While a [`Phase::Waiting`] is tried again: when its wait began.
    wait_began: Option<f64>,
    holding: bool,
    tracking_max: f64,
    plan_s: f64,
    out: Vec<Command>,
}

impl Machine {
    /// A machine learning the background, planning with `motion`; `open_angle` is the hand's
    /// open proximal angle (rad).
    pub fn new(motion: Motion, open_angle: f64) -> Self {
        Self {
            motion,
            open_angle,
            phase: Phase::Background,
            queue: VecDeque::new(),
            current: None,
            ledger: Ledger::default(),
            carried: None,
            idle_since: 0.0,
            last_moving_t: f64::NEG_INFINITY,
            replan: false,
            regions: Vec::new(),
            checked: Vec::new(),
            wait_began: None,
            holding: false,
            tracking_max: 0.0,
            plan_s: 0.0,
            out: Vec::new(),
        }
    }

    /// The state the machine is in.
    pub fn state(&self) -> TaskState {
        match &self.phase {
            Phase::Background => TaskState::Background,
            Phase::Idle => TaskState::Idle,
            Phase::Following { state, .. } => *state,
            Phase::Closing { .. } => TaskState::Closing,
            Phase::Releasing { .. } => TaskState::Releasing,
            Phase::Waiting { retry: Retry::Throw(_), .. } => TaskState::Lifting,
            Phase::Waiting { retry: Retry::Zero, .. } => TaskState::Idle,
        }
    }

    /// The carried object's shape and pose with the arm at `q`, for the robot's mask.
    pub fn carried_shape(&self, q: &JointVector) -> Option<(LinkShape, Pose)> {
        self.carried.as_ref().and_then(|c| self.motion.carried_shape(q, c))
    }

    /// The reference of the trajectory under way now, when one is.
    pub fn arm_reference_now(&self) -> Option<(JointVector, JointVector)> {
        match &self.phase {
            Phase::Following { follower, .. } => Some(follower.reference_now()),
            _ => None,
        }
    }

    /// Largest tracking error of the trajectories followed to their end, rad.
    pub fn max_tracking_error_rad(&self) -> f64 {
        self.tracking_max
    }

    /// Wall time spent planning, s.
    pub fn planning_s(&self) -> f64 {
        self.plan_s
    }

    /// The targets still waiting or in hand, with why they did not finish, for a run that ends.
    pub fn unfinished(&self) -> Vec<(usize, Failure)> {
        let held = self.current.iter().map(|j| (j.target.id, "still being handled at the end"));
        let waiting = self.queue.iter().map(|j| (j.target.id, "still waiting at the end"));
        held.chain(waiting).map(|(id, why)| (id, (FailureStage::Timeout, why.to_string()))).collect()
    }

    /// Tells the trajectory under way where the arm is after a physics step (at time `t`).
    pub fn record_step(&mut self, t: f64, q: &JointVector) {
        if let Phase::Following { follower, .. } = &mut self.phase {
            follower.record_at(t, q);
        }
    }

    /// One physics step's decisions: the frame's news first, then the phase.
    pub fn step(&mut self, p: &Percept) -> Vec<Command> {
        if let Some(news) = &p.frame {
            self.on_frame(news, p);
        }
        let next = match &mut self.phase {
            Phase::Background => None,
            Phase::Idle => self.on_idle(p),
            Phase::Following { .. } => self.on_following(p),
            Phase::Closing { since } => {
                let since = *since;
                self.on_closing(p, since)
            }
            Phase::Releasing { since } => {
                let since = *since;
                if p.t - since > RELEASE_S { self.next_job_or_home(p) } else { None }
            }
            Phase::Waiting { retry_at, .. } => {
                if p.t >= *retry_at {
                    self.retry(p)
                } else {
                    None
                }
            }
        };
        if let Some(phase) = next {
            self.phase = phase;
        }
        std::mem::take(&mut self.out)
    }

    fn log(&mut self, e: Event) {
        self.out.push(Command::Log(e, None));
    }

    fn on_frame(&mut self, news: &FrameNews, p: &Percept) {
        let t = p.t;
        match news {
            FrameNews::Learning => {}
            FrameNews::BackgroundLearnt => {
                self.log(Event::new(t, TaskState::Idle, None, "background learnt; watching"));
                self.phase = Phase::Idle;
                self.idle_since = t;
            }
            FrameNews::Seen { fresh, moving, regions } => {
                if *moving {
                    self.last_moving_t = t;
                }
                let hand = HandConfig { spread: p.hand_state.spread, proximal: p.hand_state.proximal };
                for target in fresh {
                    self.on_new_target(target, t, hand);
                }
                self.regions.clone_from(regions);
                // on a still frame; and on a moving one while the arm goes on (held as long as
                // it may hold), when what moves is checked against the path ahead as it comes
                if !*moving || !self.holding {
                    self.check_regions_ahead(t, hand, &p.q);
                }
            }
        }
    }

    /// A target that just became stable: queued, unless it is one already handled or given up.
    fn on_new_target(&mut self, target: &TargetInfo, t: f64, hand: HandConfig) {
        let near = |p: &Vec3| (p.xy() - target.base_centre.xy()).norm() < NEAR_M;
        let l = &self.ledger;
        if l.given_up.iter().any(near) {
            return; // the object of a twice-failed grasp: left where it is
        }
        // the same object seen again (a new track after an occlusion): already handled
        if l.handled.iter().any(|(p, _)| near(p)) && !l.failed_grasps.iter().any(|(p, _)| near(p)) {
            return;
        }
        let attempts = l.failed_grasps.iter().find(|(p, _)| near(p)).map(|(_, a)| *a).unwrap_or(0);
        self.ledger.handled.push((target.base_centre, target.id));
        let mut e = Event::new(t, self.state(), Some(target.id), "new stable target");
        e.grasp_point = Some([target.grasp_point.x, target.grasp_point.y, target.grasp_point.z]);
        let m = Milestone::Detected { target: target.id, grasp_point: target.grasp_point };
        self.out.push(Command::Log(e, Some(m)));
        // a motion under way was planned without this object: does the rest of it (and the
        // final approach after it) keep clear?
        if !self.replan
            && let Some(why) = self.path_ahead_meets(hand, target, crate::collision::DEFAULT_MARGIN)
        {
            let what = format!("the path ahead meets target {} ({why}); stopping to plan again", target.id);
            let e = Event::new(t, self.state(), self.current.as_ref().map(|j| j.target.id), what);
            self.log(e);
            self.replan = true;
        }
        self.ledger.known.push(target.clone());
        self.queue.push_back(Job::new(target.clone(), attempts));
    }

    fn on_idle(&mut self, p: &Percept) -> Option<Phase> {
        if let Some(k) = self.queue.iter().position(|j| j.retry_at <= p.t) {
            let job = self.queue.remove(k)?;
            return Some(self.start_job(job, p));
        }
        if !self.queue.is_empty() {
            return None; // each waits for something not yet recognised
        }
        if p.t - self.idle_since > IDLE_BEFORE_END_S && p.t > p.person_done_s + PERSON_GONE_AFTER_S {
            // the last job was skipped where the arm stood (after a throw): home first
            if p.q.amax() > AT_ZERO_RAD {
                return self.start_zero(p);
            }
            self.log(Event::new(p.t, TaskState::Idle, None, "table clear; waiting at the zero pose"));
            self.out.push(Command::Stop(None));
        }
        None
    }

    fn on_following(&mut self, p: &Percept) -> Option<Phase> {
        let Phase::Following { follower, then, state } = &mut self.phase else { return None };
        let (then, state) = (*then, *state);
        // a person reaching in, or anything else moving in view: the motion waits for the
        // scene to be still (a monitored stop), for at most MAX_HOLD_S
        let mut hold_event = None;
        if watches_workspace(state) {
            let moving = p.t - self.last_moving_t < QUIET_S;
            let capped = follower.paused_s() >= MAX_HOLD_S;
            let hold = self.replan || (moving && !capped);
            if hold {
                follower.pause();
            } else {
                follower.resume();
            }
            if hold != self.holding {
                self.holding = hold;
                // a stop to plan again has logged its own reason
                if !self.replan {
                    hold_event = Some(if hold {
                        "something moves in the workspace: holding".to_string()
                    } else if moving {
                        format!("held {MAX_HOLD_S} s while the workspace kept moving: going on")
                    } else {
                        "the workspace is still: going on".to_string()
                    });
                }
            }
        }
        let (q_ref, qd_ref) = follower.advance(p.dt);
        let stopped = follower.is_stopped();
        let done = follower_done(follower, p);
        let tracking = follower.stats().max_error_rad;
        if let Some(what) = hold_event {
            let e = Event::new(p.t, state, self.current.as_ref().map(|j| j.target.id), what);
            self.log(e);
        }
        self.out.push(Command::ArmReference(q_ref, qd_ref));
        // a motion that meets a newly seen object is planned again once the arm has stopped,
        // or at its end if it ends first: it never goes on to the next stage
        if self.replan && (stopped || done) {
            self.replan = false;
            self.holding = false;
            return self.plan_again(p, state);
        }
        if !done {
            return None;
        }
        self.holding = false;
        self.tracking_max = self.tracking_max.max(tracking);
        Some(match then {
            Next::Approach => self.approach(p),
            Next::Close => self.close(p),
            Next::CheckGrasp => self.check_grasp(p),
            Next::Release => self.release(p),
            Next::Idle => {
                self.log(Event::new(p.t, TaskState::Idle, None, "at the zero pose; watching"));
                self.idle_since = p.t;
                Phase::Idle
            }
        })
    }

    /// The motion under way (in `state`) stopped for an object seen after it was planned.
    fn plan_again(&mut self, p: &Percept, state: TaskState) -> Option<Phase> {
        match (state, self.current.take()) {
            // carrying: the throw is planned again from here
            (TaskState::ToThrow, Some(job)) => Some(self.start_throw(job, p)),
            // on the way home with nothing waiting: home again, on a new path
            (TaskState::ToZero, None) if self.queue.is_empty() => self.start_zero(p),
            (_, job) => {
                if let Some(mut job) = job {
                    job.approach = None;
                    self.queue.push_front(job);
                }
                Some(Phase::Idle)
            }
        }
    }

    /// At the pre-grasp pose: the straight final approach.
    fn approach(&mut self, p: &Percept) -> Phase {
        let job = self.current.as_mut();
        let Some((target, grasp_point, a)) =
            job.and_then(|j| j.approach.take().map(|a| (j.target.id, j.commanded(), a)))
        else {
            return Phase::Idle;
        };
        self.checked.clear();
        let e = Event::new(p.t, TaskState::Approach, Some(target), "final approach");
        self.out.push(Command::Log(e, Some(Milestone::StartApproach { target, grasp_point })));
        self.out.push(Command::Executed(executed("grasp", Some(target), p.t, a.trajectory.as_ref())));
        Phase::Following { follower: Follower::new(a.trajectory), then: Next::Close, state: TaskState::Approach }
    }

    /// At the grasp point: close the hand.
    fn close(&mut self, p: &Percept) -> Phase {
        if let Some(j) = self.current.as_ref() {
            let (target, grasp_point) = (j.target.id, j.commanded());
            let e = Event::new(p.t, TaskState::Closing, Some(target), "at the grasp point; closing");
            self.out.push(Command::Log(e, Some(Milestone::AtGraspPoint { target, grasp_point })));
        }
        self.out.push(Command::Hand(HandAction::Close));
        Phase::Closing { since: p.t }
    }

    /// The hand has closed (or the close timed out): lift straight up.
    fn on_closing(&mut self, p: &Percept, since: f64) -> Option<Phase> {
        let done = p.hand.phase() == HandPhase::Holding;
        if !(done || p.t - since > CLOSE_TIMEOUT_S) {
            return None;
        }
        let t0 = Instant::now();
        let lifted = self.carried.as_ref().or(self.current.as_ref().map(|j| &j.target));
        let obstacles = self.obstacles(None, p);
        self.checked.clear();
        let lift = self.motion.plan_lift(&p.q, LIFT_M, lifted, &obstacles);
        self.plan_s += t0.elapsed().as_secs_f64();
        match lift {
            Ok(m) => {
                let e = Event::new(p.t, TaskState::Lifting, self.current.as_ref().map(|j| j.target.id), "lifting");
                self.log(e);
                let follower = Follower::new(m.trajectory);
                Some(Phase::Following { follower, then: Next::CheckGrasp, state: TaskState::Lifting })
            }
            Err(f) => {
                let reason = failure_text(&f);
                // the fingers have closed on it where it stands: let go and try once more from
                // a re-detection, as after a grasp that did not hold
                if let Some(job) = self.current.take() {
                    let why = LetGo {
                        first: format!("no lift path: {reason}"),
                        second: format!("no lift path again: {reason}"),
                        failure: (FailureStage::Planning, format!("no lift path: {reason}")),
                    };
                    self.let_go(job, p.t, why);
                }
                self.out.push(Command::Hand(HandAction::Open));
                Some(Phase::Releasing { since: p.t })
            }
        }
    }

    /// Lifted: does the grasp hold? Then to the throw point, else let go.
    fn check_grasp(&mut self, p: &Percept) -> Phase {
        let why_not = p.hand.why_not_holding(&p.hand_state);
        let Some(job) = self.current.take() else { return Phase::Idle };
        match why_not {
            None => {
                let e = Event::new(p.t, TaskState::Lifting, Some(job.target.id), "grasp holds; planning the throw");
                self.log(e);
                self.carried = Some(job.target.clone());
                self.start_throw(job, p)
            }
            Some(why_not) => {
                self.out.push(Command::Hand(HandAction::Open));
                let why = LetGo {
                    first: format!("grasp failed ({why_not})"),
                    second: format!("grasp failed twice ({why_not})"),
                    failure: (
                        FailureStage::Grasp,
                        "the hand closed on air or lost the object while lifting".to_string(),
                    ),
                };
                self.let_go(job, p.t, why);
                Phase::Releasing { since: p.t }
            }
        }
    }

    /// At the throw point: open the hand over the bin.
    fn release(&mut self, p: &Percept) -> Phase {
        if let Some(j) = self.current.take() {
            let id = j.target.id;
            let throw_point = Vec3::from(THROW_POINT);
            let e = Event::new(p.t, TaskState::Releasing, Some(id), "at the throw point; releasing");
            self.out.push(Command::Log(e, Some(Milestone::AtThrowPoint { target: id, throw_point })));
            self.out.push(Command::Outcome(id, None));
            self.ledger.known.retain(|k| k.id != id);
            self.ledger.handled.retain(|(_, h)| *h != id);
        }
        self.carried = None;
        self.out.push(Command::Hand(HandAction::Open));
        Phase::Releasing { since: p.t }
    }

    /// The next waiting target, or back to the zero pose (`None`: no path home, the run stops).
    fn next_job_or_home(&mut self, p: &Percept) -> Option<Phase> {
        match self.queue.iter().position(|j| j.retry_at <= p.t).and_then(|k| self.queue.remove(k)) {
            Some(job) => Some(self.start_job(job, p)),
            None if !self.queue.is_empty() => Some(Phase::Idle),
            None => self.start_zero(p),
        }
    }

    /// A [`Phase::Waiting`] that is due: the throw or the way home planned again.
    fn retry(&mut self, p: &Percept) -> Option<Phase> {
        let Phase::Waiting { retry, since, .. } = std::mem::replace(&mut self.phase, Phase::Idle) else {
            return None;
        };
        self.wait_began = Some(since);
        let next = match retry {
            Retry::Throw(job) => Some(self.start_throw(*job, p)),
            Retry::Zero => self.start_zero(p),
        };
        self.wait_began = None;
        next.or(Some(Phase::Idle))
    }

    /// A grasp that is let go of (it did not hold, or it cannot be lifted): the object is
    /// forgotten, to be grasped once more from a re-detection; after the second failure it is
    /// left where it is (the hand is opened by the caller).
    fn let_go(&mut self, job: Job, t: f64, why: LetGo) {
        let id = job.target.id;
        self.out.push(Command::Forget(id));
        self.ledger.known.retain(|k| k.id != id);
        if job.attempts < 1 {
            self.log(Event::new(
                t,
                TaskState::Lifting,
                Some(id),
                format!("{}; will retry from a re-detection", why.first),
            ));
            self.ledger.failed_grasps.push((job.target.base_centre, job.attempts + 1));
            self.ledger.handled.retain(|(_, h)| *h != id);
        } else {
            self.log(Event::new(t, TaskState::Lifting, Some(id), format!("{}; giving up", why.second)));
            self.out.push(Command::Outcome(id, Some(why.failure)));
            self.ledger.given_up.push(job.target.base_centre);
        }
    }

    /// Plans the reach for `job` from where the arm stands and starts it; a target blocked by
    /// its neighbours waits while the others go first, one that cannot be reached is skipped.
    fn start_job(&mut self, mut job: Job, p: &Percept) -> Phase {
        let others = self.obstacles(Some(job.target.id), p);
        self.checked.clear();
        let t0 = Instant::now();
        let plan = self.motion.plan_grasp(&p.q, &job.target, &others);
        self.plan_s += t0.elapsed().as_secs_f64();
        // the hand takes the shape the reach was planned with, on the way; open when none
        let shape = plan.as_ref().ok().and_then(|g| g.preshape).unwrap_or(self.open_angle);
        self.out.push(Command::Hand(HandAction::Preshape(shape)));
        let t = p.t;
        let id = job.target.id;
        match plan {
            Ok(GraspMotion { to_pre, approach, preshape, grasp_point, choice }) => {
                let what = match preshape {
                    Some(a) => format!("to the grasp pose, the hand pre-shaped to {a:.2} rad"),
                    None => "to the grasp pose".to_string(),
                };
                let mut e = Event::new(t, TaskState::ToGrasp, Some(id), what);
                planned(&mut e, &to_pre);
                e.grasp_point = Some([grasp_point.x, grasp_point.y, grasp_point.z]);
                e.grasp = Some(choice);
                e.rejected = self.motion.rejected().to_vec();
                self.out.push(Command::Log(e, Some(Milestone::StartReach { target: id })));
                self.out.push(Command::Executed(executed("grasp", Some(id), t, to_pre.trajectory.as_ref())));
                job.approach = Some(approach);
                job.grasp_point = Some(grasp_point);
                let follower = Follower::new(to_pre.trajectory);
                self.current = Some(job);
                Phase::Following { follower, then: Next::Approach, state: TaskState::ToGrasp }
            }
            Err(PlanFailure::Blocked(r) | PlanFailure::NoPath(r))
                if self.may_wait(job.waiting_since, t, Some(&job.target.base_centre)) =>
            {
                if job.waiting_since.is_none() {
                    let what = format!("no grasp beside something not yet recognised ({r}); waiting");
                    let mut e = Event::new(t, TaskState::Idle, Some(id), what);
                    e.rejected = self.motion.rejected().to_vec();
                    self.log(e);
                }
                job.waiting_since.get_or_insert(t);
                job.retry_at = t + REGION_RETRY_S;
                self.queue.push_back(job);
                Phase::Idle
            }
            Err(PlanFailure::Blocked(r)) if job.deferred < MAX_DEFERRALS && !self.queue.is_empty() => {
                let what = format!("blocked by a neighbour ({r}); taking the others first");
                let mut e = Event::new(t, TaskState::Idle, Some(id), what);
                e.rejected = self.motion.rejected().to_vec();
                self.log(e);
                job.deferred += 1;
                self.queue.push_back(job);
                Phase::Idle
            }
            Err(f) => {
                let failure = match &f {
                    PlanFailure::Unreachable(r) => (FailureStage::Unreachable, r.clone()),
                    PlanFailure::Blocked(r) => (FailureStage::Unreachable, format!("blocked by a neighbour: {r}")),
                    PlanFailure::NoPath(r) => (FailureStage::Planning, r.clone()),
                };
                let mut e = Event::new(t, TaskState::Idle, Some(id), format!("{}; skipping it", failure_text(&f)));
                e.rejected = self.motion.rejected().to_vec();
                self.log(e);
                self.out.push(Command::Outcome(id, Some(failure)));
                Phase::Idle
            }
        }
    }

    /// Plans the throw of `job`'s object, held in the hand, from where the arm stands and
    /// starts it. With no path the hand lets the object go where it is, and the target's
    /// outcome is a planning failure.
    fn start_throw(&mut self, job: Job, p: &Percept) -> Phase {
        let throw = Vec3::from(THROW_POINT);
        let id = job.target.id;
        let others = self.obstacles(Some(id), p);
        self.checked.clear();
        let t0 = Instant::now();
        let plan = self.motion.plan_throw(&p.q, &job.target, &others, &throw);
        self.plan_s += t0.elapsed().as_secs_f64();
        match plan {
            Ok(m) => {
                let mut e = Event::new(p.t, TaskState::ToThrow, Some(id), "to the throw point");
                planned(&mut e, &m);
                self.log(e);
                self.out.push(Command::Executed(executed("throw", Some(id), p.t, m.trajectory.as_ref())));
                self.current = Some(job);
                Phase::Following {
                    follower: Follower::new(m.trajectory),
                    then: Next::Release,
                    state: TaskState::ToThrow,
                }
            }
            Err(f) if self.may_wait(self.wait_began, p.t, None) => {
                if self.wait_began.is_none() {
                    let what =
                        format!("no throw path beside something not yet recognised: {}; waiting", failure_text(&f));
                    self.log(Event::new(p.t, TaskState::Lifting, Some(id), what));
                }
                let since = self.wait_began.unwrap_or(p.t);
                Phase::Waiting { retry: Retry::Throw(Box::new(job)), retry_at: p.t + REGION_RETRY_S, since }
            }
            Err(f) => {
                let reason = failure_text(&f);
                let what = format!("no throw path: {reason}; putting it down");
                self.log(Event::new(p.t, TaskState::Lifting, Some(id), what));
                self.out.push(Command::Outcome(id, Some((FailureStage::Planning, reason))));
                self.out.push(Command::Hand(HandAction::Open));
                self.carried = None;
                Phase::Releasing { since: p.t }
            }
        }
    }

    /// Plans the way back to the zero pose from where the arm stands and starts it; when there
    /// is none, the run stops (stage planning, with why) and `None` is returned.
    fn start_zero(&mut self, p: &Percept) -> Option<Phase> {
        let t0 = Instant::now();
        self.checked.clear();
        let plan = self.motion.plan_zero(&p.q, &self.obstacles(None, p));
        self.plan_s += t0.elapsed().as_secs_f64();
        let m = match plan {
            Ok(m) => m,
            Err(f) if self.may_wait(self.wait_began, p.t, None) => {
                if self.wait_began.is_none() {
                    let what =
                        format!("no path home beside something not yet recognised: {}; waiting", failure_text(&f));
                    self.log(Event::new(p.t, TaskState::Idle, None, what));
                }
                let since = self.wait_began.unwrap_or(p.t);
                return Some(Phase::Waiting { retry: Retry::Zero, retry_at: p.t + REGION_RETRY_S, since });
            }
            Err(f) => {
                let why = format!("no path back to the zero pose: {}", failure_text(&f));
                self.out.push(Command::Stop(Some((FailureStage::Planning, why))));
                return None;
            }
        };
        let mut e = Event::new(p.t, TaskState::ToZero, None, "nothing left; back to the zero pose");
        planned(&mut e, &m);
        self.log(e);
        self.out.push(Command::Executed(executed("zero", None, p.t, m.trajectory.as_ref())));
        Some(Phase::Following { follower: Follower::new(m.trajectory), then: Next::Idle, state: TaskState::ToZero })
    }
}

/// The motions that stop while something moves in view and are checked against objects seen
/// after they were planned: the reach, the final approach, the carry to the bin, the way home.
fn watches_workspace(state: TaskState) -> bool {
    matches!(state, TaskState::ToGrasp | TaskState::Approach | TaskState::ToThrow | TaskState::ToZero)
}

/// The trajectory's time is up and the arm has settled on its end (joint error below
/// [`SETTLE_RAD`], or [`SETTLE_MAX_S`] passed): the servos lag a moving reference, and grasping
/// or releasing before they catch up costs millimetres at the tcp.
fn follower_done(f: &Follower, p: &Percept) -> bool {
    let Some(end) = f.ended_at() else { return false };
    let err = (p.q - f.end()).amax();
    err < SETTLE_RAD || p.t - end >= SETTLE_MAX_S
}

fn failure_text(f: &PlanFailure) -> String {
    match f {
        PlanFailure::Unreachable(r) => format!("unreachable ({r})"),
        PlanFailure::NoPath(r) => format!("no path ({r})"),
        PlanFailure::Blocked(r) => format!("blocked by a neighbour ({r})"),
    }
}

fn executed(kind: &str, target: Option<usize>, t: f64, traj: &dyn JointTrajectory) -> ExecutedPlan {
    let d = traj.duration();
    let n = ((d / EXECUTED_DT_S).ceil() as usize).max(1);
    let samples = (0..=n).map(|k| (d * k as f64 / n as f64, traj.sample(d * k as f64 / n as f64).0)).collect();
    ExecutedPlan { kind: kind.into(), target, start: t, samples }
}

/// Puts the planning time of `m` and the planner that found it on its event `e`.
fn planned(e: &mut Event, m: &PlannedMotion) {
    e.planning_ms = Some(m.planning_ms);
    e.planner = m.planner.map(|k| k.as_str().to_string());
}

mod jobs;
mod regions;

use jobs::{Job, Ledger};
use regions::REGION_RETRY_S;

#[cfg(test)]
mod tests;
