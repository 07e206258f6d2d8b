//! The world loop of a closed-loop run: loads the scene, the arm, the calibration and the
//! planner; steps physics at the scene's rate (500 Hz); takes a camera frame at the scenario's
//! rate and moves the person; hands each step's [`Percept`] to the §4.4 [`Machine`] and carries
//! out its [`Command`]s; keeps the profile, the trajectory log, the GIF and the viewer. Planning
//! takes no simulated time (it is deterministic); its wall time is reported.

use super::error::RunError;
use super::log::{ExecutedPlan, TrajectoryRow};
use super::machine::{Command, Failure, HandAction, Machine, Percept};
use super::mask::RobotPose;
use super::motion::Motion;
use super::outcome::{Event, FailureStage, Observer, StageProfile};
use super::perceive::{FrameNews, Perception};
use super::person::{Delivery, Person};
use super::scenario::Scenario;
use super::video::ViewFrame;
use crate::camera::{CameraCalibration, DepthImage, Intrinsics};
use crate::control::{GraspParams, HandController};
use crate::kinematics::{ArmModel, HandConfig, fk};
use crate::math::{JointVector, Pose, quat_wxyz};
use crate::sim::{Sim, SimError};
use std::path::PathBuf;
use std::time::Instant;

pub use super::machine::THROW_POINT;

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
    /// Keep a frame of the people's camera (and the Kinect's depth frame of the same moment)
    /// every this many seconds for the run's video (None: no video).
    pub gif_every_s: Option<f64>,
    /// Keep the trajectory log (every this many physics steps).
    pub log_every_steps: Option<usize>,
    /// Print events as they happen.
    pub verbose: bool,
    /// Wall-clock limit, s (a hang guard).
    pub wall_limit_s: f64,
    /// Also draw every depth frame whole and afresh and check that the frame the detector read
    /// (a frame reused, a window) equals it bit for bit; the counts go to the profile. About
    /// twice the rendering time: a check, not a mode to run trials in.
    pub verify_frames: bool,
    /// Show the run in the viewer's window (feature `viewer`; see [`crate::sim::watch`]).
    #[cfg(feature = "viewer")]
    pub viewer: Option<crate::sim::ViewerLink>,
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
    /// Frames for the video.
    pub gif_frames: Vec<ViewFrame>,
    /// The pose and intrinsics of the camera of `gif_frames` (see [`Sim::view_camera`]).
    pub view_camera: Option<(Pose, Intrinsics)>,
    /// Outcome per detector target: None = cleared.
    pub target_outcomes: Vec<(usize, Option<Failure>)>,
    /// Why the run stopped early, if it did.
    pub aborted: Option<Failure>,
    /// Max tracking error of all executed plans, rad.
    pub max_tracking_error_rad: f64,
}

impl RunReport {
    /// Records `e`, and prints it when `verbose`.
    fn log(&mut self, e: Event, verbose: bool) {
        if verbose {
            println!("{}", event_line(&e));
        }
        self.events.push(e);
    }
}

/// An event as the run's console log prints it.
fn event_line(e: &Event) -> String {
    format!(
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
    )
}

/// Everything the loop drives but the machine: the simulator, the person, the hand's
/// controller, the detector's adapter, and what the run records.
struct World<'a> {
    sim: Sim,
    arm: ArmModel,
    perception: Perception,
    person: Person,
    hand: HandController,
    report: RunReport,
    prof: StageProfile,
    opts: &'a RunOptions,
    observer: &'a mut dyn Observer,
}

/// How a step ended the run.
enum Halt {
    /// The machine stopped it (`Some`: cut short, with why).
    Stopped(Option<Failure>),
    /// The simulation diverged.
    Unstable(f64),
}

impl<'a> World<'a> {
    /// Loads the scene with the scenario's objects, the arm and the calibration; the arm at the
    /// zero pose, the hand open. Returns the world and the planner.
    fn load(scn: &Scenario, opts: &'a RunOptions, observer: &'a mut dyn Observer) -> Result<(Self, Motion), RunError> {
        let bodies: Vec<_> = scn.objects.iter().map(|o| o.body.clone()).collect();
        let mut sim = Sim::load_with_objects(&opts.scene, &bodies)?;
        sim.verify_depth_frames(opts.verify_frames);
        let arm = ArmModel::from_urdf_file(&opts.urdf)?;
        let calib = CameraCalibration::load(&opts.calibration)?;
        let perception = Perception::new(calib, scn.noise, scn.seed);
        let motion = Motion::new(arm.clone(), &opts.workcell, scn.seed)?;
        let hand = HandController::new(GraspParams::default());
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
        sim.reset_arm(&JointVector::zeros());
        sim.reset_hand(0.0, hand.params().open_angle);
        observer.on_start(&sim);
        let report = RunReport { view_camera: opts.gif_every_s.map(|_| sim.view_camera()), ..RunReport::default() };
        #[cfg(feature = "viewer")]
        if let Some(link) = &opts.viewer {
            sim.open_viewer(link.clone())?;
        }
        let world = Self {
            sim,
            arm,
            perception,
            person: Person::new(deliveries),
            hand,
            report,
            prof: StageProfile::default(),
            opts,
            observer,
        };
        Ok((world, motion))
    }

    fn hand_config(&self) -> HandConfig {
        let hs = self.sim.hand_state();
        HandConfig { spread: hs.spread, proximal: hs.proximal }
    }

    /// Renders a depth frame at `t` and lets the detector read it; a copy of the frame too
    /// when `keep` (for the video). Only the pixels the detector's reading is made from are
    /// rendered, except for a frame kept (the video shows it whole).
    fn camera(&mut self, t: f64, machine: &Machine, keep: bool) -> Result<(FrameNews, Option<DepthImage>), RunError> {
        let t0 = Instant::now();
        let frame = match self.perception.clean_window() {
            Some(w) if !keep => self.sim.render_depth_within(w)?,
            _ => self.sim.render_depth()?,
        };
        self.prof.render_s += t0.elapsed().as_secs_f64();
        let kept = keep.then(|| frame.clone());
        let q = self.sim.arm_q();
        let carried = machine.carried_shape(&q);
        let robot = RobotPose { arm: &self.arm, q, hand: self.hand_config(), extra: carried.as_slice() };
        Ok((self.perception.take(&frame, t, &robot, &mut self.prof)?, kept))
    }

    /// Carries out the machine's commands in order; a stop ends them.
    fn apply(&mut self, commands: Vec<Command>) -> Option<Halt> {
        for c in commands {
            match c {
                Command::ArmReference(q, qd) => self.sim.set_arm_reference(&q, &qd),
                Command::Hand(HandAction::Close) => self.hand.close(),
                Command::Hand(HandAction::Open) => self.hand.open(&self.sim.hand_state()),
                Command::Hand(HandAction::Preshape(a)) => self.hand.preshape(a),
                Command::Log(mut e, milestone) => {
                    if let Some(m) = milestone {
                        self.observer.on_milestone(&self.sim, &m, &mut e);
                    }
                    self.report.log(e, self.opts.verbose);
                }
                Command::Forget(id) => self.perception.forget(id),
                Command::Outcome(id, failure) => self.report.target_outcomes.push((id, failure)),
                Command::Executed(p) => self.report.plans.push(p),
                Command::Stop(why) => return Some(Halt::Stopped(why)),
            }
        }
        None
    }

    /// One physics step, the hand's controller first.
    fn physics(&mut self) -> Result<Option<Halt>, RunError> {
        let dt = self.sim.timestep();
        let command = self.hand.update(&self.sim.hand_state(), dt);
        self.sim.set_hand(&command);
        let t0 = Instant::now();
        let r = self.sim.step(1);
        self.prof.physics_s += t0.elapsed().as_secs_f64();
        match r {
            Ok(()) => {
                self.observer.on_step(&self.sim);
                Ok(None)
            }
            Err(SimError::Unstable { time }) => Ok(Some(Halt::Unstable(time))),
            Err(e) => Err(e.into()),
        }
    }

    /// A row of the trajectory log.
    fn log_row(&mut self, machine: &Machine) {
        let q = self.sim.arm_q();
        let q_ref = machine.arm_reference_now().map_or(q, |r| r.0);
        let tcp = fk(&self.arm, &q);
        let hs = self.sim.hand_state();
        let p = tcp.translation.vector;
        self.report.trajectory.push(TrajectoryRow {
            t: self.sim.time(),
            q,
            q_ref,
            tcp: [p.x, p.y, p.z],
            tcp_quat: quat_wxyz(&tcp.rotation),
            hand: [hs.spread, hs.proximal[0], hs.proximal[1], hs.proximal[2]],
        });
    }

    /// Shows every 8th step (16 ms) in the viewer, at its speed; false when the viewer was closed.
    #[cfg(feature = "viewer")]
    fn view(&mut self, step: usize) -> bool {
        !step.is_multiple_of(8) || self.sim.sync_viewer()
    }
}

/// Runs a scenario in closed loop; `observer` (a scorer) watches, never steers.
pub fn run(scn: &Scenario, opts: &RunOptions, observer: &mut dyn Observer) -> Result<RunReport, RunError> {
    let wall0 = Instant::now();
    let (mut w, motion) = World::load(scn, opts, observer)?;
    let mut machine = Machine::new(motion, w.hand.params().open_angle);
    let dt = w.sim.timestep();
    let frame_period = 1.0 / scn.camera_hz;
    let (mut next_frame, mut next_gif) = (0.0, 0.0);
    let mut step: usize = 0;
    loop {
        let t = w.sim.time();
        if t >= scn.max_time_s {
            w.report.log(Event::new(t, machine.state(), None, "time limit reached"), opts.verbose);
            break;
        }
        if wall0.elapsed().as_secs_f64() > opts.wall_limit_s {
            w.report.aborted = Some((FailureStage::Timeout, format!("wall-clock limit of {} s", opts.wall_limit_s)));
            break;
        }
        let t_other = Instant::now();
        w.person.update(&mut w.sim, t);
        w.prof.other_s += t_other.elapsed().as_secs_f64();
        let mut frame = None;
        if t + 1e-9 >= next_frame {
            next_frame += frame_period;
            let video = opts.gif_every_s.filter(|_| t + 1e-9 >= next_gif);
            let (news, depth) = w.camera(t, &machine, video.is_some())?;
            frame = Some(news);
            if let Some(every) = video {
                next_gif += every;
                let t2 = Instant::now();
                let image = w.sim.render_view()?;
                w.report.gif_frames.push(ViewFrame { t, image, depth });
                w.prof.gif_s += t2.elapsed().as_secs_f64();
            }
        }
        let t_other = Instant::now();
        let percept = Percept {
            t,
            dt,
            q: w.sim.arm_q(),
            hand_state: w.sim.hand_state(),
            hand: &w.hand,
            frame,
            person_done_s: w.person.done_time(),
        };
        let commands = machine.step(&percept);
        let mut halt = w.apply(commands);
        w.prof.other_s += t_other.elapsed().as_secs_f64();
        if halt.is_none() {
            halt = w.physics()?;
        }
        match halt {
            Some(Halt::Stopped(why)) => {
                w.report.aborted = w.report.aborted.take().or(why);
                break;
            }
            Some(Halt::Unstable(time)) => {
                let why = format!("non-finite state at t = {time:.3} s");
                w.report.aborted = Some((FailureStage::SimulationUnstable, why));
                break;
            }
            None => {}
        }
        machine.record_step(w.sim.time(), &w.sim.arm_q());
        step += 1;
        #[cfg(feature = "viewer")]
        if !w.view(step) {
            w.report.aborted = Some((FailureStage::Timeout, "viewer closed".into()));
            break;
        }
        if let Some(every) = opts.log_every_steps
            && step.is_multiple_of(every.max(1))
        {
            w.log_row(&machine);
        }
    }
    Ok(finish(w, &machine, wall0))
}

/// The report of a run that ended: why it stopped, the targets it left unfinished, the times.
fn finish(mut w: World, machine: &Machine, wall0: Instant) -> RunReport {
    // a run cut short says why in its log
    if let Some((stage, why)) = w.report.aborted.clone() {
        let e = Event::new(w.sim.time(), machine.state(), None, format!("run stopped ({}): {why}", stage.as_str()));
        w.report.log(e, w.opts.verbose);
    }
    // targets still waiting or in hand when the run ended
    for (id, failure) in machine.unfinished() {
        w.report.target_outcomes.push((id, Some(failure)));
    }
    let mut report = w.report;
    report.sim_time_s = w.sim.time();
    report.wall_time_s = wall0.elapsed().as_secs_f64();
    let mut prof = w.prof;
    prof.plan_s = machine.planning_s();
    let counts = w.sim.depth_frame_counts();
    (prof.depth_frames, prof.depth_frames_drawn) = (counts.frames, counts.drawn);
    if w.opts.verify_frames {
        prof.depth_frames_verified = Some(crate::task::outcome::FrameCheck {
            checked: counts.verified,
            // a checked frame's own draw is not counted: the frames not drawn were reused
            reused: counts.frames - counts.drawn,
            mismatched: counts.mismatched,
        });
    }
    prof.physics_stages = Some(w.sim.physics_stages());
    let accounted = prof.physics_s + prof.render_s + prof.noise_s + prof.detect_s + prof.plan_s + prof.gif_s;
    prof.other_s = (report.wall_time_s - accounted).max(0.0);
    report.profile = prof;
    report.max_tracking_error_rad = machine.max_tracking_error_rad();
    report
}
