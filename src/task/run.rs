//! The closed loop of the paper's §4.4 as one state machine: zero pose, idle, watching; a new
//! stable target → plan to the grasp, approach, close, lift, check the grasp, plan to the throw
//! point, release; the next waiting target is taken from there; when nothing is left, back to
//! the zero pose. The camera runs the whole time at its frame rate; physics at 500 Hz; planning
//! takes no simulated time (deterministic), its wall time is reported.

use super::log::{ExecutedPlan, TrajectoryRow};
use super::mask::robot_mask;
use super::outcome::{Event, FailureStage, Milestone, Observer, StageProfile, TaskState};
use super::person::{Delivery, Person};
use super::pipeline::{Motion, Perception, PlanFailure, PlannedMotion, TargetInfo};
use super::scenario::Scenario;
use crate::camera::{CameraCalibration, RgbImage};
use crate::control::{Follower, GraspParams, HandController, HandPhase};
use crate::kinematics::{ArmModel, HandConfig, LinkShape, fk};
use crate::math::{JointVector, Pose, Vec3, quat_wxyz};
use crate::sim::{Sim, SimError};
use std::collections::VecDeque;
use std::path::PathBuf;
use std::time::Instant;

/// The throw point above the bin (paper §4: (−0.700, 0.550, 0.250) m).
pub const THROW_POINT: [f64; 3] = [-0.700, 0.550, 0.250];

/// Errors that stop a run before it starts (broken input or set-up).
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The simulator.
    #[error(transparent)]
    Sim(#[from] SimError),
    /// The URDF.
    #[error(transparent)]
    Kinematics(#[from] crate::kinematics::KinematicsError),
    /// The calibration file.
    #[error(transparent)]
    Calibration(#[from] crate::camera::CalibrationFileError),
    /// Anything else about the set-up.
    #[error("{0}")]
    Setup(String),
}

/// How to run.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Scene file.
    pub scene: PathBuf,
    /// URDF for the planner.
    pub urdf: PathBuf,
    /// Camera calibration file.
    pub calibration: PathBuf,
    /// Workcell file (static obstacles for the planner).
    pub workcell: PathBuf,
    /// Keep an RGB frame every this many seconds for the GIF (None: no GIF).
    pub gif_every_s: Option<f64>,
    /// Keep the trajectory log (every this many physics steps).
    pub log_every_steps: Option<usize>,
    /// Print events as they happen.
    pub verbose: bool,
    /// Wall-clock limit, s (a hang guard).
    pub wall_limit_s: f64,
    /// Show the run in the native viewer (feature `viewer`).
    pub viewer: bool,
}

/// What a run produced.
#[derive(Debug, Clone, Default)]
pub struct RunReport {
    /// The event log.
    pub events: Vec<Event>,
    /// Simulated duration, s.
    pub sim_time_s: f64,
    /// Wall time, s.
    pub wall_time_s: f64,
    /// Wall time by stage.
    pub profile: StageProfile,
    /// Trajectory log.
    pub trajectory: Vec<TrajectoryRow>,
    /// Executed plans.
    pub plans: Vec<ExecutedPlan>,
    /// RGB frames for the GIF.
    pub gif_frames: Vec<RgbImage>,
    /// Outcome per detector target: None = cleared.
    pub target_outcomes: Vec<(usize, Option<(FailureStage, String)>)>,
    /// Why the run stopped early, if it did.
    pub aborted: Option<(FailureStage, String)>,
    /// Max tracking error of all executed plans, rad.
    pub max_tracking_error_rad: f64,
}

enum Phase {
    Background { frames: usize },
    Idle,
    Following { follower: Follower, then: Next, state: TaskState },
    Closing { since: f64 },
    Releasing { since: f64 },
}

#[derive(Clone, Copy, PartialEq)]
enum Next {
    Approach,
    Close,
    CheckGrasp,
    Release,
    Idle,
}

struct Job {
    target: TargetInfo,
    attempts: usize,
    approach: Option<PlannedMotion>,
    /// The grasp point the current plan ends at (the detector's, or the side of an upright
    /// cylinder turned about its axis); `None` before a plan.
    grasp_point: Option<Vec3>,
    /// Times this target was put back in the queue because a neighbour blocked every grasp.
    deferred: usize,
}

impl Job {
    /// The grasp point the hand is sent to.
    fn commanded(&self) -> Vec3 {
        self.grasp_point.unwrap_or(self.target.grasp_point)
    }
}

/// Most times a target blocked by its neighbours waits for the others to be cleared.
const MAX_DEFERRALS: usize = 2;

/// Runs a scenario in closed loop; `observer` (a scorer) watches, never steers.
pub fn run(scn: &Scenario, opts: &RunOptions, observer: &mut dyn Observer) -> Result<RunReport, RunError> {
    let wall0 = Instant::now();
    let bodies: Vec<_> = scn.objects.iter().map(|o| o.body.clone()).collect();
    let mut sim = Sim::load_with_objects(&opts.scene, &bodies)?;
    let arm = ArmModel::from_urdf_file(&opts.urdf)?;
    let calib = CameraCalibration::load(&opts.calibration)?;
    let mut perception = Perception::new(calib, scn.noise, scn.seed, &opts.calibration)?;
    let mut motion = Motion::new(arm.clone(), &opts.workcell, scn.seed)?;
    let mut hand = HandController::new(GraspParams::default());
    let mut report = RunReport::default();
    let mut prof = StageProfile::default();

    let deliveries: Vec<Delivery> = scn
        .objects
        .iter()
        .filter(|o| o.skip_reason.is_none())
        .filter_map(|o| {
            sim.object_index(&o.body.name).map(|i| Delivery {
                object: i,
                pose: o.pose,
                height: o.body.shape.height(),
                start: o.arrive_s,
            })
        })
        .collect();
    let mut person = Person::new(deliveries);
    sim.reset_arm(&JointVector::zeros());
    sim.reset_hand(0.0, hand.params().open_angle);
    observer.on_start(&sim);
    #[cfg(feature = "viewer")]
    if opts.viewer {
        sim.open_viewer()?;
    }

    let dt = sim.timestep();
    let frame_period = 1.0 / scn.camera_hz;
    let mut next_frame = 0.0;
    let mut next_gif = 0.0;
    let mut phase = Phase::Background { frames: 0 };
    let mut queue: VecDeque<Job> = VecDeque::new();
    let mut current: Option<Job> = None;
    let mut ledger = Ledger::default();
    let mut carried: Option<TargetInfo> = None;
    let mut idle_since = 0.0;
    let mut step: usize = 0;
    let mut tracking_max: f64 = 0.0;
    // the last frame in which something other than the robot moved in view
    let mut last_moving_t = f64::NEG_INFINITY;
    // the motion under way meets an object placed after it was planned: stop, then plan again
    let mut replan = false;
    let mut holding = false;

    loop {
        let t = sim.time();
        if t >= scn.max_time_s {
            log_event(&mut report, Event::new(t, state_of(&phase), None, "time limit reached"), opts.verbose);
            break;
        }
        if wall0.elapsed().as_secs_f64() > opts.wall_limit_s {
            report.aborted = Some((FailureStage::Timeout, format!("wall-clock limit of {} s", opts.wall_limit_s)));
            break;
        }
        let t_other = Instant::now();
        person.update(&mut sim, t);
        prof.other_s += t_other.elapsed().as_secs_f64();

        // ---- the camera -----------------------------------------------------------------
        if t + 1e-9 >= next_frame {
            next_frame += frame_period;
            let t0 = Instant::now();
            let frame = sim.render_depth()?;
            prof.render_s += t0.elapsed().as_secs_f64();
            if let Phase::Background { frames } = &mut phase {
                let t1 = Instant::now();
                perception.add_background(&frame, &mut prof);
                prof.detect_s += t1.elapsed().as_secs_f64();
                *frames += 1;
                if *frames >= 10 {
                    perception.finish_background()?;
                    log_event(
                        &mut report,
                        Event::new(t, TaskState::Idle, None, "background learnt; watching"),
                        opts.verbose,
                    );
                    phase = Phase::Idle;
                    idle_since = t;
                }
            } else {
                let t1 = Instant::now();
                let hs = sim.hand_state();
                let hc = HandConfig { spread: hs.spread, proximal: hs.proximal };
                let q_cam = sim.arm_q();
                let extra: Vec<(LinkShape, Pose)> =
                    carried.as_ref().and_then(|c| motion.carried_shape(&q_cam, c)).into_iter().collect();
                let shadow = perception.projector_shadow();
                let region = perception.read_region();
                let mask = robot_mask(&arm, &sim.arm_q(), &hc, &perception.calib, &extra, 4.0, shadow.as_ref(), region);
                let noise_before = prof.noise_s;
                let fresh = perception.observe(&frame, t, &mask, &mut prof);
                prof.detect_s += t1.elapsed().as_secs_f64() - (prof.noise_s - noise_before);
                if perception.scene_moving() {
                    last_moving_t = t;
                }
                for target in fresh {
                    let near = |p: &Vec3| (p.xy() - target.base_centre.xy()).norm() < NEAR_M;
                    if ledger.given_up.iter().any(near) {
                        continue; // the object of a twice-failed grasp: left where it is
                    }
                    // the same object seen again (a new track after an occlusion): already handled
                    if ledger.handled.iter().any(|(p, _)| near(p)) && !ledger.failed_grasps.iter().any(|(p, _)| near(p))
                    {
                        continue;
                    }
                    ledger.handled.push((target.base_centre, target.id));
                    let attempts = ledger.failed_grasps.iter().find(|(p, _)| near(p)).map(|(_, a)| *a).unwrap_or(0);
                    let mut e = Event::new(t, state_of(&phase), Some(target.id), "new stable target");
                    e.grasp_point = Some([target.grasp_point.x, target.grasp_point.y, target.grasp_point.z]);
                    observer.on_milestone(
                        &sim,
                        &Milestone::Detected { target: target.id, grasp_point: target.grasp_point },
                        &mut e,
                    );
                    log_event(&mut report, e, opts.verbose);
                    // a reach under way was planned without this object: does the rest of it
                    // (and the final approach after it) keep clear?
                    if !replan && let Some(why) = path_ahead_meets(&phase, &current, &motion, hc, &target, &carried) {
                        let e = Event::new(
                            t,
                            state_of(&phase),
                            current.as_ref().map(|j| j.target.id),
                            format!("the path ahead meets target {} ({why}); stopping to plan again", target.id),
                        );
                        log_event(&mut report, e, opts.verbose);
                        replan = true;
                    }
                    ledger.known.push(target.clone());
                    queue.push_back(Job { target, attempts, approach: None, grasp_point: None, deferred: 0 });
                }
            }
            if let Some(every) = opts.gif_every_s
                && t + 1e-9 >= next_gif
            {
                next_gif += every;
                let t2 = Instant::now();
                report.gif_frames.push(sim.render_rgb()?);
                prof.gif_s += t2.elapsed().as_secs_f64();
            }
        }

        // ---- the state machine ------------------------------------------------------------
        let t_other = Instant::now();
        let q_now = sim.arm_q();
        let mut new_phase: Option<Phase> = None;
        match &mut phase {
            Phase::Background { .. } => {}
            Phase::Idle => {
                if let Some(job) = queue.pop_front() {
                    new_phase = Some(start_job(
                        job,
                        &q_now,
                        t,
                        &mut motion,
                        &mut hand,
                        &ledger.known,
                        &mut current,
                        &mut queue,
                        &mut report,
                        &mut prof,
                        opts.verbose,
                    ));
                } else if t - idle_since > 3.0 && person_done(&person, t) {
                    // the last job was skipped where the arm stood (after a throw): home first
                    if q_now.amax() > AT_ZERO_RAD {
                        match start_zero(&q_now, t, &mut motion, &ledger.known, &mut report, &mut prof, opts.verbose) {
                            Some(p) => new_phase = Some(p),
                            None => break,
                        }
                    } else {
                        log_event(
                            &mut report,
                            Event::new(t, TaskState::Idle, None, "table clear; waiting at the zero pose"),
                            opts.verbose,
                        );
                        break;
                    }
                }
            }
            Phase::Following { follower, then, state } => {
                // a person reaching in, or anything else moving in view: the reach waits for
                // the scene to be still (a monitored stop), for at most MAX_HOLD_S
                if watches_workspace(*state) {
                    let moving = t - last_moving_t < QUIET_S;
                    let capped = follower.paused_s() >= MAX_HOLD_S;
                    let hold = replan || (moving && !capped);
                    if hold {
                        follower.pause();
                    } else {
                        follower.resume();
                    }
                    if hold != holding {
                        holding = hold;
                        // a stop to plan again has logged its own reason
                        if !replan {
                            let what = if hold {
                                "something moves in the workspace: holding".to_string()
                            } else if moving {
                                format!("held {MAX_HOLD_S} s while the workspace kept moving: going on")
                            } else {
                                "the workspace is still: going on".to_string()
                            };
                            let e = Event::new(t, *state, current.as_ref().map(|j| j.target.id), what);
                            log_event(&mut report, e, opts.verbose);
                        }
                    }
                }
                follower.command(&mut sim);
                // a reach that meets a newly seen object is planned again once the arm has
                // stopped, or at its end if it ends first: it never goes on to the next stage
                if replan && (follower.is_stopped() || follower_done(follower, &sim)) {
                    replan = false;
                    holding = false;
                    match (*state, current.take()) {
                        // carrying: the throw is planned again from here
                        (TaskState::ToThrow, Some(job)) => {
                            new_phase = Some(start_throw(
                                job,
                                &q_now,
                                t,
                                &mut motion,
                                &mut hand,
                                &sim.hand_state(),
                                &ledger.known,
                                &mut current,
                                &mut carried,
                                &mut report,
                                &mut prof,
                                opts.verbose,
                            ));
                        }
                        // on the way home with nothing waiting: home again, on a new path
                        (TaskState::ToZero, None) if queue.is_empty() => {
                            match start_zero(
                                &q_now,
                                t,
                                &mut motion,
                                &ledger.known,
                                &mut report,
                                &mut prof,
                                opts.verbose,
                            ) {
                                Some(p) => new_phase = Some(p),
                                None => break,
                            }
                        }
                        (_, job) => {
                            if let Some(mut job) = job {
                                job.approach = None;
                                queue.push_front(job);
                            }
                            new_phase = Some(Phase::Idle);
                        }
                    }
                } else if follower_done(follower, &sim) {
                    holding = false;
                    tracking_max = tracking_max.max(follower.stats().max_error_rad);
                    match *then {
                        Next::Approach => {
                            let job = current.as_mut();
                            match job.and_then(|j| j.approach.take().map(|a| (j.target.clone(), j.commanded(), a))) {
                                Some((target, grasp_point, a)) => {
                                    let mut e = Event::new(t, TaskState::Approach, Some(target.id), "final approach");
                                    observer.on_milestone(
                                        &sim,
                                        &Milestone::StartApproach { target: target.id, grasp_point },
                                        &mut e,
                                    );
                                    log_event(&mut report, e, opts.verbose);
                                    report.plans.push(executed("grasp", Some(target.id), t, a.trajectory.as_ref()));
                                    new_phase = Some(Phase::Following {
                                        follower: Follower::new(a.trajectory),
                                        then: Next::Close,
                                        state: TaskState::Approach,
                                    });
                                }
                                None => new_phase = Some(Phase::Idle),
                            }
                        }
                        Next::Close => {
                            if let Some(j) = current.as_ref() {
                                let mut e =
                                    Event::new(t, TaskState::Closing, Some(j.target.id), "at the grasp point; closing");
                                observer.on_milestone(
                                    &sim,
                                    &Milestone::AtGraspPoint { target: j.target.id, grasp_point: j.commanded() },
                                    &mut e,
                                );
                                log_event(&mut report, e, opts.verbose);
                            }
                            hand.close();
                            new_phase = Some(Phase::Closing { since: t });
                        }
                        Next::CheckGrasp => {
                            let hs = sim.hand_state();
                            let why_not = hand.why_not_holding(&hs);
                            let ok = why_not.is_none();
                            let why_not = why_not.unwrap_or_default();
                            if let Some(job) = current.take() {
                                if ok {
                                    let e = Event::new(
                                        t,
                                        TaskState::Lifting,
                                        Some(job.target.id),
                                        "grasp holds; planning the throw",
                                    );
                                    log_event(&mut report, e, opts.verbose);
                                    carried = Some(job.target.clone());
                                    new_phase = Some(start_throw(
                                        job,
                                        &q_now,
                                        t,
                                        &mut motion,
                                        &mut hand,
                                        &hs,
                                        &ledger.known,
                                        &mut current,
                                        &mut carried,
                                        &mut report,
                                        &mut prof,
                                        opts.verbose,
                                    ));
                                } else {
                                    hand.open(&hs);
                                    let failure = (
                                        FailureStage::Grasp,
                                        "the hand closed on air or lost the object while lifting".to_string(),
                                    );
                                    let what = [
                                        format!("grasp failed ({why_not})"),
                                        format!("grasp failed twice ({why_not})"),
                                    ];
                                    ledger.let_go(&mut perception, job, t, what, failure, &mut report, opts.verbose);
                                    new_phase = Some(Phase::Releasing { since: t });
                                }
                            } else {
                                new_phase = Some(Phase::Idle);
                            }
                        }
                        Next::Release => {
                            if let Some(j) = current.as_ref() {
                                let throw = Vec3::new(THROW_POINT[0], THROW_POINT[1], THROW_POINT[2]);
                                let mut e = Event::new(
                                    t,
                                    TaskState::Releasing,
                                    Some(j.target.id),
                                    "at the throw point; releasing",
                                );
                                observer.on_milestone(
                                    &sim,
                                    &Milestone::AtThrowPoint { target: j.target.id, throw_point: throw },
                                    &mut e,
                                );
                                log_event(&mut report, e, opts.verbose);
                                report.target_outcomes.push((j.target.id, None));
                                ledger.known.retain(|k| k.id != j.target.id);
                                ledger.handled.retain(|(_, id)| *id != j.target.id);
                            }
                            current = None;
                            carried = None;
                            hand.open(&sim.hand_state());
                            new_phase = Some(Phase::Releasing { since: t });
                        }
                        Next::Idle => {
                            log_event(
                                &mut report,
                                Event::new(t, TaskState::Idle, None, "at the zero pose; watching"),
                                opts.verbose,
                            );
                            idle_since = t;
                            new_phase = Some(Phase::Idle);
                        }
                    }
                    let _ = state;
                }
            }
            Phase::Closing { since } => {
                let hs = sim.hand_state();
                let done = hand.phase() == HandPhase::Holding;
                if done || t - *since > 3.5 {
                    // lift straight up
                    let t3 = Instant::now();
                    let lift = motion.plan_lift(
                        &q_now,
                        0.10,
                        carried.as_ref().or(current.as_ref().map(|j| &j.target)),
                        &ledger.known,
                    );
                    prof.plan_s += t3.elapsed().as_secs_f64();
                    match lift {
                        Ok(p) => {
                            log_event(
                                &mut report,
                                Event::new(t, TaskState::Lifting, current.as_ref().map(|j| j.target.id), "lifting"),
                                opts.verbose,
                            );
                            new_phase = Some(Phase::Following {
                                follower: Follower::new(p.trajectory),
                                then: Next::CheckGrasp,
                                state: TaskState::Lifting,
                            });
                        }
                        Err(f) => {
                            let reason = failure_text(&f);
                            // the fingers have closed on it where it stands: let go and try once
                            // more from a re-detection, as after a grasp that did not hold
                            if let Some(job) = current.take() {
                                let what = [format!("no lift path: {reason}"), format!("no lift path again: {reason}")];
                                let failure = (FailureStage::Planning, format!("no lift path: {reason}"));
                                ledger.let_go(&mut perception, job, t, what, failure, &mut report, opts.verbose);
                            }
                            hand.open(&hs);
                            new_phase = Some(Phase::Releasing { since: t });
                        }
                    }
                }
            }
            Phase::Releasing { since } => {
                if t - *since > 0.8 {
                    // next waiting target, or back to the zero pose
                    if let Some(job) = queue.pop_front() {
                        new_phase = Some(start_job(
                            job,
                            &q_now,
                            t,
                            &mut motion,
                            &mut hand,
                            &ledger.known,
                            &mut current,
                            &mut queue,
                            &mut report,
                            &mut prof,
                            opts.verbose,
                        ));
                    } else {
                        match start_zero(&q_now, t, &mut motion, &ledger.known, &mut report, &mut prof, opts.verbose) {
                            Some(p) => new_phase = Some(p),
                            None => break,
                        }
                    }
                }
            }
        }
        continue_phase(&mut phase, new_phase);
        prof.other_s += t_other.elapsed().as_secs_f64();

        // ---- physics ------------------------------------------------------------------------
        match sim_step(&mut sim, &mut hand, observer, dt, &mut prof) {
            Ok(()) => {}
            Err(SimError::Unstable { time }) => {
                report.aborted =
                    Some((FailureStage::SimulationUnstable, format!("non-finite state at t = {time:.3} s")));
                break;
            }
            Err(e) => return Err(e.into()),
        }
        if let Phase::Following { follower, .. } = &mut phase {
            follower.record(&sim);
        }
        step += 1;
        #[cfg(feature = "viewer")]
        if opts.viewer && step.is_multiple_of(8) {
            // real time: 8 steps of 2 ms
            std::thread::sleep(std::time::Duration::from_millis(12));
            if !sim.sync_viewer() {
                report.aborted = Some((FailureStage::Timeout, "viewer closed".into()));
                break;
            }
        }
        if let Some(every) = opts.log_every_steps
            && step.is_multiple_of(every.max(1))
        {
            let q = sim.arm_q();
            let q_ref = match &phase {
                Phase::Following { follower, .. } => follower.reference_now().0,
                _ => q,
            };
            let tcp = fk(&arm, &q);
            let hs = sim.hand_state();
            let p = tcp.translation.vector;
            report.trajectory.push(TrajectoryRow {
                t: sim.time(),
                q,
                q_ref,
                tcp: [p.x, p.y, p.z],
                tcp_quat: quat_wxyz(&tcp.rotation),
                hand: [hs.spread, hs.proximal[0], hs.proximal[1], hs.proximal[2]],
            });
        }
    }
    // a run cut short says why in its log
    if let Some((stage, why)) = report.aborted.clone() {
        let e = Event::new(sim.time(), state_of(&phase), None, format!("run stopped ({}): {why}", stage.as_str()));
        log_event(&mut report, e, opts.verbose);
    }
    // targets still waiting or in hand when the run ended
    if let Some(j) = current.take() {
        report
            .target_outcomes
            .push((j.target.id, Some((FailureStage::Timeout, "still being handled at the end".into()))));
    }
    for j in queue {
        report.target_outcomes.push((j.target.id, Some((FailureStage::Timeout, "still waiting at the end".into()))));
    }
    report.sim_time_s = sim.time();
    report.wall_time_s = wall0.elapsed().as_secs_f64();
    let accounted = prof.physics_s + prof.render_s + prof.noise_s + prof.detect_s + prof.plan_s + prof.gif_s;
    prof.other_s = (report.wall_time_s - accounted).max(0.0);
    report.profile = prof;
    report.max_tracking_error_rad = tracking_max;
    Ok(report)
}

fn continue_phase(phase: &mut Phase, new_phase: Option<Phase>) {
    if let Some(p) = new_phase {
        *phase = p;
    }
}

fn sim_step(
    sim: &mut Sim,
    hand: &mut HandController,
    observer: &mut dyn Observer,
    dt: f64,
    prof: &mut StageProfile,
) -> Result<(), SimError> {
    hand.update(sim, dt);
    let t0 = Instant::now();
    let r = sim.step(1);
    prof.physics_s += t0.elapsed().as_secs_f64();
    if r.is_ok() {
        observer.on_step(sim);
    }
    r
}

/// Two estimates of objects' base centres closer than this (m) are of the same object.
const NEAR_M: f64 = 0.06;

/// The arm is at the zero pose when no joint is farther from 0 than this, rad (the servos hold
/// it within about 2 mrad).
const AT_ZERO_RAD: f64 = 0.02;

/// The motions that stop while something moves in view and are checked against objects seen
/// after they were planned: the reach, the final approach, the carry to the bin, the way home.
fn watches_workspace(state: TaskState) -> bool {
    matches!(state, TaskState::ToGrasp | TaskState::Approach | TaskState::ToThrow | TaskState::ToZero)
}

/// The known targets other than target `id`: the obstacles of a plan for it.
fn others_than(known: &[TargetInfo], id: usize) -> Vec<TargetInfo> {
    known.iter().filter(|k| k.id != id).cloned().collect()
}

/// Where the motion under way in `phase` (a reach with the final approach after it, a throw
/// carrying `carried`, the way home) comes within the margin of `object`, seen after it was
/// planned; `None` when it keeps clear, or nothing is under way.
fn path_ahead_meets(
    phase: &Phase,
    current: &Option<Job>,
    motion: &Motion,
    hand: HandConfig,
    object: &TargetInfo,
    carried: &Option<TargetInfo>,
) -> Option<String> {
    let Phase::Following { follower, state, .. } = phase else { return None };
    if !watches_workspace(*state) {
        return None;
    }
    let mut path = follower.remaining(RECHECK_DT_S);
    if *state == TaskState::ToGrasp
        && let Some(a) = current.as_ref().and_then(|j| j.approach.as_ref())
    {
        path.extend(crate::control::sampled(a.trajectory.as_ref(), RECHECK_DT_S));
    }
    let carried = if *state == TaskState::ToThrow { carried.as_ref() } else { None };
    motion.path_meets(&path, hand, object, carried, crate::collision::DEFAULT_MARGIN)
}

/// How long nothing may move in view before a held reach goes on, s.
const QUIET_S: f64 = 0.3;
/// Longest one motion holds for motion in view, s (then it goes on: an object rolling on the
/// table must not stall the robot for good).
const MAX_HOLD_S: f64 = 10.0;
/// Sampling of a path when it is checked against a newly seen object, s of trajectory time.
const RECHECK_DT_S: f64 = 0.02;

/// Joint error (rad) under which the arm counts as settled at a trajectory's end.
const SETTLE_RAD: f64 = 0.5e-3;
/// Longest wait for the arm to settle after a trajectory's end, s.
const SETTLE_MAX_S: f64 = 0.5;

/// The trajectory's time is up and the arm has settled on its end (joint error below
/// [`SETTLE_RAD`], or [`SETTLE_MAX_S`] passed): the servos lag a moving reference, and grasping
/// or releasing before they catch up costs millimetres at the tcp.
fn follower_done(f: &Follower, sim: &Sim) -> bool {
    let Some(end) = f.ended_at() else { return false };
    let t = sim.time();
    let err = (sim.arm_q() - f.end()).amax();
    err < SETTLE_RAD || t - end >= SETTLE_MAX_S
}

fn person_done(person: &Person, t: f64) -> bool {
    t > person.done_time() + 2.5
}

fn state_of(phase: &Phase) -> TaskState {
    match phase {
        Phase::Background { .. } => TaskState::Background,
        Phase::Idle => TaskState::Idle,
        Phase::Following { state, .. } => *state,
        Phase::Closing { .. } => TaskState::Closing,
        Phase::Releasing { .. } => TaskState::Releasing,
    }
}

fn failure_text(f: &PlanFailure) -> String {
    match f {
        PlanFailure::Unreachable(r) => format!("unreachable ({r})"),
        PlanFailure::NoPath(r) => format!("no path ({r})"),
        PlanFailure::Blocked(r) => format!("blocked by a neighbour ({r})"),
    }
}

fn executed(kind: &str, target: Option<usize>, t: f64, traj: &dyn crate::control::JointTrajectory) -> ExecutedPlan {
    let d = traj.duration();
    let n = ((d / 0.02).ceil() as usize).max(1);
    let samples = (0..=n).map(|k| (d * k as f64 / n as f64, traj.sample(d * k as f64 / n as f64).0)).collect();
    ExecutedPlan { kind: kind.into(), target, start: t, samples }
}

/// Records `e` in the report, and prints it when `verbose`.
fn log_event(report: &mut RunReport, e: Event, verbose: bool) {
    if verbose {
        println!(
            "{:8.2} s  {:<10} {:<8} {}{}{}{}",
            e.t,
            format!("{:?}", e.state).to_lowercase(),
            e.target.map(|t| format!("target {t}")).unwrap_or_default(),
            e.what,
            e.detection_error_m.map(|d| format!("  detection error {:.1} mm", d * 1e3)).unwrap_or_default(),
            e.planning_ms
                .map(|d| {
                    let by = e.planner.as_ref().map(|k| format!(" ({k} tree)")).unwrap_or_default();
                    format!("  planning {d:.1} ms{by}")
                })
                .unwrap_or_default(),
            e.tcp_error_m.map(|d| format!("  tcp error {:.1} mm", d * 1e3)).unwrap_or_default(),
        );
    }
    report.events.push(e);
}

/// Puts the planning time of `m` and the planner that found it on its event `e`.
fn planned(e: &mut Event, m: &PlannedMotion) {
    e.planning_ms = Some(m.planning_ms);
    e.planner = m.planner.map(|k| k.as_str().to_string());
}

/// Plans the throw of `job`'s object, held in the hand, from `q` and starts it. With no path
/// the hand lets the object go where it is, and the target's outcome is a planning failure.
#[allow(clippy::too_many_arguments)]
fn start_throw(
    job: Job,
    q: &JointVector,
    t: f64,
    motion: &mut Motion,
    hand: &mut HandController,
    hs: &crate::sim::HandState,
    known: &[TargetInfo],
    current: &mut Option<Job>,
    carried: &mut Option<TargetInfo>,
    report: &mut RunReport,
    prof: &mut StageProfile,
    verbose: bool,
) -> Phase {
    let throw = Vec3::new(THROW_POINT[0], THROW_POINT[1], THROW_POINT[2]);
    let others = others_than(known, job.target.id);
    let t0 = Instant::now();
    let plan = motion.plan_throw(q, &job.target, &others, &throw);
    prof.plan_s += t0.elapsed().as_secs_f64();
    match plan {
        Ok(p) => {
            let mut e = Event::new(t, TaskState::ToThrow, Some(job.target.id), "to the throw point");
            planned(&mut e, &p);
            log_event(report, e, verbose);
            report.plans.push(executed("throw", Some(job.target.id), t, p.trajectory.as_ref()));
            *current = Some(job);
            Phase::Following { follower: Follower::new(p.trajectory), then: Next::Release, state: TaskState::ToThrow }
        }
        Err(f) => {
            let reason = failure_text(&f);
            let e = Event::new(
                t,
                TaskState::Lifting,
                Some(job.target.id),
                format!("no throw path: {reason}; putting it down"),
            );
            log_event(report, e, verbose);
            report.target_outcomes.push((job.target.id, Some((FailureStage::Planning, reason))));
            hand.open(hs);
            *carried = None;
            Phase::Releasing { since: t }
        }
    }
}

/// What the loop knows of the objects it has been told of.
#[derive(Default)]
struct Ledger {
    /// The targets standing on the table: the obstacles of every plan.
    known: Vec<TargetInfo>,
    /// Where a grasp failed once, by base centre, and how many attempts were made.
    failed_grasps: Vec<(Vec3, usize)>,
    /// Where a target was given up after its second failed grasp.
    given_up: Vec<Vec3>,
    /// Objects queued, in hand or given up, by their base centre (dropped when thrown).
    handled: Vec<(Vec3, usize)>,
}

impl Ledger {
    /// What a grasp that is let go of (it did not hold, or it cannot be lifted) changes: the
    /// object is forgotten, to be grasped once more from a re-detection; after the second
    /// failure it is left where it is. `job`'s target is let go of at `t` (the hand is opened by
    /// the caller). `what`: the event's words for the first failure and for the second;
    /// `failure`: the outcome recorded after the second.
    #[allow(clippy::too_many_arguments)]
    fn let_go(
        &mut self,
        perception: &mut Perception,
        job: Job,
        t: f64,
        what: [String; 2],
        failure: (FailureStage, String),
        report: &mut RunReport,
        verbose: bool,
    ) {
        let [first, second] = what;
        perception.forget(job.target.id);
        self.known.retain(|k| k.id != job.target.id);
        if job.attempts < 1 {
            let e = Event::new(
                t,
                TaskState::Lifting,
                Some(job.target.id),
                format!("{first}; will retry from a re-detection"),
            );
            log_event(report, e, verbose);
            self.failed_grasps.push((job.target.base_centre, job.attempts + 1));
            self.handled.retain(|(_, id)| *id != job.target.id);
        } else {
            let e = Event::new(t, TaskState::Lifting, Some(job.target.id), format!("{second}; giving up"));
            log_event(report, e, verbose);
            report.target_outcomes.push((job.target.id, Some(failure)));
            self.given_up.push(job.target.base_centre);
        }
    }
}

/// Plans the way back to the zero pose from `q` and starts it; when there is none, the run is
/// aborted (`report.aborted`, stage planning, with why) and `None` returned.
fn start_zero(
    q: &JointVector,
    t: f64,
    motion: &mut Motion,
    known: &[TargetInfo],
    report: &mut RunReport,
    prof: &mut StageProfile,
    verbose: bool,
) -> Option<Phase> {
    let t0 = Instant::now();
    let plan = motion.plan_zero(q, known);
    prof.plan_s += t0.elapsed().as_secs_f64();
    let p = match plan {
        Ok(p) => p,
        Err(f) => {
            let why = format!("no path back to the zero pose: {}", failure_text(&f));
            report.aborted = Some((FailureStage::Planning, why));
            return None;
        }
    };
    let mut e = Event::new(t, TaskState::ToZero, None, "nothing left; back to the zero pose");
    planned(&mut e, &p);
    log_event(report, e, verbose);
    report.plans.push(executed("zero", None, t, p.trajectory.as_ref()));
    Some(Phase::Following { follower: Follower::new(p.trajectory), then: Next::Idle, state: TaskState::ToZero })
}

#[allow(clippy::too_many_arguments)]
fn start_job(
    mut job: Job,
    q: &JointVector,
    t: f64,
    motion: &mut Motion,
    hand: &mut HandController,
    known: &[TargetInfo],
    current: &mut Option<Job>,
    queue: &mut VecDeque<Job>,
    report: &mut RunReport,
    prof: &mut StageProfile,
    verbose: bool,
) -> Phase {
    let others = others_than(known, job.target.id);
    let t0 = Instant::now();
    let plan = motion.plan_grasp(q, &job.target, &others);
    prof.plan_s += t0.elapsed().as_secs_f64();
    // the hand takes the shape the reach was planned with, on the way; open when none
    let open = hand.params().open_angle;
    hand.preshape(plan.as_ref().ok().and_then(|g| g.preshape).unwrap_or(open));
    match plan {
        Ok(super::pipeline::GraspMotion { to_pre, approach, preshape, grasp_point }) => {
            let what = match preshape {
                Some(a) => format!("to the grasp pose, the hand pre-shaped to {a:.2} rad"),
                None => "to the grasp pose".to_string(),
            };
            let mut e = Event::new(t, TaskState::ToGrasp, Some(job.target.id), what);
            planned(&mut e, &to_pre);
            e.grasp_point = Some([grasp_point.x, grasp_point.y, grasp_point.z]);
            log_event(report, e, verbose);
            report.plans.push(executed("grasp", Some(job.target.id), t, to_pre.trajectory.as_ref()));
            job.approach = Some(approach);
            job.grasp_point = Some(grasp_point);
            let follower = Follower::new(to_pre.trajectory);
            *current = Some(job);
            Phase::Following { follower, then: Next::Approach, state: TaskState::ToGrasp }
        }
        Err(PlanFailure::Blocked(r)) if job.deferred < MAX_DEFERRALS && !queue.is_empty() => {
            let e = Event::new(
                t,
                TaskState::Idle,
                Some(job.target.id),
                format!("blocked by a neighbour ({r}); taking the others first"),
            );
            log_event(report, e, verbose);
            job.deferred += 1;
            queue.push_back(job);
            Phase::Idle
        }
        Err(f) => {
            let (stage, reason) = match &f {
                PlanFailure::Unreachable(r) => (FailureStage::Unreachable, r.clone()),
                PlanFailure::Blocked(r) => (FailureStage::Unreachable, format!("blocked by a neighbour: {r}")),
                PlanFailure::NoPath(r) => (FailureStage::Planning, r.clone()),
            };
            let e = Event::new(t, TaskState::Idle, Some(job.target.id), format!("{}; skipping it", failure_text(&f)));
            log_event(report, e, verbose);
            report.target_outcomes.push((job.target.id, Some((stage, reason))));
            Phase::Idle
        }
    }
}
