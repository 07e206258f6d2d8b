//! The machine driven without a simulator: the arm follows every reference exactly, the
//! hand's controller runs on a made-up hand that stalls on an object when one is in it, and
//! the frames' news is written by the test.

use super::*;
use crate::control::GraspParams;
use crate::task::grasps::tests::can_at;

const DT: f64 = 0.002;
const FRAME_EVERY: usize = 17; // about 30 Hz

struct Rig {
    machine: Machine,
    hand: HandController,
    hand_state: HandState,
    /// The fingers close on an object (they stall) rather than on air.
    object_in_hand: bool,
    q: JointVector,
    t: f64,
    steps: usize,
    events: Vec<Event>,
    outcomes: Vec<(usize, Option<Failure>)>,
    forgotten: Vec<usize>,
    stopped: bool,
    reference: Option<JointVector>,
    /// What every frame shows besides the robot and the background.
    regions: Vec<SeenRegion>,
}

impl Rig {
    fn new() -> Self {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let arm =
            crate::kinematics::ArmModel::from_urdf_file(root.join("models/powercube_lwa3_bh8.urdf")).expect("urdf");
        let motion = Motion::new(arm, &root.join("scenes/table_clearing_workcell.toml"), 1).expect("workcell");
        let hand = HandController::new(GraspParams::default());
        let mut rig = Self {
            machine: Machine::new(motion, hand.params().open_angle),
            hand,
            hand_state: HandState::default(),
            object_in_hand: false,
            q: JointVector::zeros(),
            t: 0.0,
            steps: 0,
            events: Vec::new(),
            outcomes: Vec::new(),
            forgotten: Vec::new(),
            stopped: false,
            reference: None,
            regions: Vec::new(),
        };
        rig.step(Some(FrameNews::BackgroundLearnt));
        assert_eq!(rig.machine.state(), TaskState::Idle);
        rig
    }

    /// One step with `news` as the frame's; the commands carried out as the world would.
    fn step(&mut self, news: Option<FrameNews>) {
        let p = Percept {
            t: self.t,
            dt: DT,
            q: self.q,
            hand_state: self.hand_state,
            hand: &self.hand,
            frame: news,
            person_done_s: 0.0,
        };
        self.reference = None;
        for c in self.machine.step(&p) {
            match c {
                Command::ArmReference(q, _) => self.reference = Some(q),
                Command::Hand(HandAction::Close) => self.hand.close(),
                Command::Hand(HandAction::Open) => self.hand.open(&self.hand_state),
                Command::Hand(HandAction::Preshape(a)) => self.hand.preshape(a),
                Command::Log(e, _) => self.events.push(e),
                Command::Forget(id) => self.forgotten.push(id),
                Command::Outcome(id, f) => self.outcomes.push((id, f)),
                Command::Executed(_) => {}
                Command::Stop(_) => self.stopped = true,
            }
        }
        // the hand: on an object the fingers stall part way, on air they run to their stop
        let cmd = self.hand.update(&self.hand_state, DT);
        let closing = matches!(self.hand.phase(), HandPhase::Closing | HandPhase::Holding);
        let on_object = closing && self.object_in_hand;
        let stall = GraspParams::default().stall_torque;
        self.hand_state.proximal = cmd.fingers.map(|f| if on_object { f.min(1.2) } else { f });
        self.hand_state.finger_torque = [if on_object && cmd.fingers[0] >= 1.2 { 1.1 * stall } else { 0.0 }; 3];
        // the arm: exactly where it was told
        if let Some(q) = self.reference {
            self.q = q;
        }
        self.t += DT;
        self.steps += 1;
        self.machine.record_step(self.t, &self.q);
    }

    /// Steps with quiet frames (nothing new, nothing moving) until `done` or `max_s` pass.
    fn run_until(&mut self, max_s: f64, done: impl FnMut(&Self) -> bool) -> bool {
        self.run_frames(max_s, false, done)
    }

    /// Steps with frames in which something moves (nothing new) until `done` or `max_s` pass.
    fn run_moving_until(&mut self, max_s: f64, done: impl FnMut(&Self) -> bool) -> bool {
        self.run_frames(max_s, true, done)
    }

    /// Steps with frames that bring nothing new, `moving` or not, until `done` or `max_s` pass.
    fn run_frames(&mut self, max_s: f64, moving: bool, mut done: impl FnMut(&Self) -> bool) -> bool {
        let end = self.t + max_s;
        while self.t < end && !self.stopped {
            if done(self) {
                return true;
            }
            let frame = self.steps.is_multiple_of(FRAME_EVERY).then(|| FrameNews::Seen {
                fresh: vec![],
                moving,
                regions: self.regions.clone(),
            });
            self.step(frame);
        }
        done(self)
    }

    fn see(&mut self, target: &TargetInfo) {
        self.step(Some(FrameNews::Seen { fresh: vec![target.clone()], moving: false, regions: self.regions.clone() }));
    }

    fn said(&self, id: usize, what: &str) -> bool {
        self.events.iter().any(|e| e.target == Some(id) && e.what.contains(what))
    }
}

#[test]
fn a_target_seen_while_the_arm_is_busy_is_queued_and_taken_next() {
    let mut rig = Rig::new();
    rig.object_in_hand = true;
    let a = can_at(1, Vec3::new(-0.65, 0.0, 0.59));
    let b = can_at(2, Vec3::new(-0.70, -0.25, 0.59));
    rig.see(&a);
    assert_eq!(rig.machine.state(), TaskState::ToGrasp, "{:?}", rig.events.last());
    rig.run_until(0.5, |_| false);
    // the second object arrives while the arm reaches for the first: it waits its turn
    rig.see(&b);
    assert!(rig.said(2, "new stable target"));
    assert!(!rig.events.iter().any(|e| e.what.contains("plan again")), "b is not in a's way");
    assert_eq!(rig.machine.state(), TaskState::ToGrasp);
    assert!(!rig.said(2, "to the grasp pose"));
    // a is grasped, thrown, released; then b is taken
    assert!(rig.run_until(60.0, |r| r.said(2, "to the grasp pose")), "events: {:#?}", rig.events);
    assert_eq!(rig.outcomes.first(), Some(&(1, None)), "a was released over the bin first");
    let order: Vec<_> =
        rig.events.iter().filter(|e| e.what.starts_with("to the grasp pose")).map(|e| e.target).collect();
    assert_eq!(order, vec![Some(1), Some(2)]);
}

#[test]
fn a_motion_holds_while_the_view_moves_and_goes_on_once_it_is_still() {
    let mut rig = Rig::new();
    rig.see(&can_at(1, Vec3::new(-0.65, 0.0, 0.59)));
    assert_eq!(rig.machine.state(), TaskState::ToGrasp);
    rig.run_until(0.3, |_| false);
    // a person's hand moves in view for 2 s
    let until = rig.t + 2.0;
    while rig.t < until {
        let moving = rig.steps.is_multiple_of(FRAME_EVERY).then(|| FrameNews::Seen {
            fresh: vec![],
            moving: true,
            regions: vec![],
        });
        rig.step(moving);
    }
    assert!(rig.said(1, "something moves in the workspace: holding"));
    // by now the reference has ramped down to a stop: it no longer changes
    let held = rig.reference.expect("a reference");
    rig.step(Some(FrameNews::Seen { fresh: vec![], moving: true, regions: vec![] }));
    assert_eq!(rig.reference, Some(held), "the arm holds while the view moves");
    assert_eq!(rig.machine.state(), TaskState::ToGrasp);
    // still again: after QUIET_S the motion goes on
    assert!(rig.run_until(QUIET_S + 0.1, |r| r.said(1, "the workspace is still: going on")));
    rig.run_until(0.2, |_| false);
    assert_ne!(rig.reference, Some(held), "moving again");
}

#[test]
fn a_failed_grasp_is_retried_once_from_a_re_detection_then_given_up() {
    let mut rig = Rig::new();
    // the fingers close on air: the grasp check fails
    rig.object_in_hand = false;
    let can = can_at(1, Vec3::new(-0.65, 0.0, 0.59));
    rig.see(&can);
    assert!(rig.run_until(40.0, |r| r.said(1, "will retry from a re-detection")), "{:#?}", rig.events);
    assert_eq!(rig.forgotten, vec![1], "the detector is told to report it again");
    assert!(rig.outcomes.is_empty(), "not yet an outcome");
    // the detector reports it again once it is still: a second attempt
    rig.run_until(1.0, |_| false);
    rig.see(&can);
    assert!(rig.run_until(40.0, |r| r.said(1, "giving up")), "{:#?}", rig.events);
    assert_eq!(rig.outcomes.len(), 1);
    let (id, failure) = &rig.outcomes[0];
    assert_eq!((*id, failure.as_ref().map(|f| f.0)), (1, Some(FailureStage::Grasp)));
    let reaches = rig.events.iter().filter(|e| e.what.starts_with("to the grasp pose")).count();
    assert_eq!(reaches, 2, "tried twice");
    // seen once more, it is left where it is
    rig.run_until(1.0, |_| false);
    let before = rig.events.len();
    rig.see(&can);
    assert_eq!(rig.events.len(), before, "a given-up object is not queued again");
}

/// Something seen standing on the table at (x, y): a 6 cm square, `height` high.
fn region_at(x: f64, y: f64, height: f64) -> SeenRegion {
    let footprint = crate::perception::Footprint { centre: [x, y, 0.59], half: [0.03, 0.03], yaw: 0.0, height };
    SeenRegion { footprint, track: None, moving: false, seen_s: 0.0 }
}

/// A reach that goes on after its longest hold while the view still moves checks what moves
/// against the path ahead on every frame: something being set down in its way stops it. (Checked
/// on still frames only, the fingers ran into cans being set down beside the target on a busy
/// table.)
#[test]
fn a_reach_going_on_past_its_hold_while_the_view_moves_stops_for_what_moves_into_its_way() {
    let mut rig = Rig::new();
    rig.object_in_hand = true;
    rig.see(&can_at(1, Vec3::new(-0.65, 0.0, 0.59)));
    assert_eq!(rig.machine.state(), TaskState::ToGrasp);
    rig.run_until(0.3, |_| false);
    assert!(rig.run_moving_until(super::MAX_HOLD_S + 1.0, |r| r.said(1, "kept moving: going on")), "{:#?}", rig.events);
    // something being set down where the hand comes in to the can's left face
    rig.regions = vec![SeenRegion { moving: true, ..region_at(-0.52, 0.0, 0.25) }];
    assert!(rig.run_moving_until(0.3, |r| r.said(1, "meets something not yet recognised")), "{:#?}", rig.events);
}

#[test]
fn something_set_down_in_the_path_ahead_stops_the_reach_which_is_planned_around_it() {
    let mut rig = Rig::new();
    rig.object_in_hand = true;
    rig.see(&can_at(1, Vec3::new(-0.65, 0.0, 0.59)));
    assert_eq!(rig.machine.state(), TaskState::ToGrasp);
    rig.run_until(0.3, |_| false);
    // something not yet recognised now stands where the hand comes in to the can's left face
    rig.regions = vec![region_at(-0.52, 0.0, 0.25)];
    assert!(rig.run_until(0.2, |r| r.said(1, "meets something not yet recognised")), "{:#?}", rig.events);
    // the arm stops, and the reach is planned again with it in the world: around it or, where
    // no grasp keeps clear of it, waiting for it to be recognised or to go
    assert!(
        rig.run_until(5.0, |r| r.events.iter().filter(|e| e.what.starts_with("to the grasp pose")).count() == 2
            || r.said(1, "waiting")),
        "{:#?}",
        rig.events
    );
}

#[test]
fn a_region_that_is_a_known_target_is_not_an_obstacle_and_one_beside_it_is() {
    let mut rig = Rig::new();
    let can = can_at(1, Vec3::new(-0.65, 0.0, 0.59));
    rig.see(&can);
    let own = SeenRegion { track: Some(1), ..region_at(-0.65, 0.0, 0.23) };
    let untracked_on_it = region_at(-0.655, 0.005, 0.22);
    let beside = region_at(-0.65, 0.20, 0.20);
    rig.regions = vec![own, untracked_on_it, beside];
    rig.run_until(0.1, |_| false);
    let unexplained: Vec<usize> = rig.machine.unexplained().map(|(k, _)| k).collect();
    assert_eq!(unexplained, vec![2], "only the region beside the can is unrecognised");
}

/// Something seen within the planner's margin of the arm (closer than 1 cm, not touching) in
/// the middle of a reach: the reach is stopped and re-planned once, not again on every still
/// frame. (The re-planned motion starts within the margin and first escapes out of it; the
/// path ahead is then checked for touching alone. Checked with the margin, its first sample met
/// the region every time, and a stress trial re-planned one reach 322 times.)
#[test]
fn something_seen_within_the_margin_of_the_arm_stops_the_reach_once_not_on_every_frame() {
    let mut rig = Rig::new();
    rig.object_in_hand = true;
    rig.see(&can_at(1, Vec3::new(-0.65, 0.0, 0.59)));
    rig.run_until(0.6, |_| false);
    assert_eq!(rig.machine.state(), TaskState::ToGrasp);
    // a tall region beside the hand, moved in from +y until it is within the margin
    let tcp = crate::kinematics::fk(&rig.machine.motion.arm, &rig.q).translation.vector;
    let hand = HandConfig { spread: rig.hand_state.spread, proximal: rig.hand_state.proximal };
    let at = |d: f64| {
        let r = region_at(tcp.x, tcp.y + d, 0.5);
        SeenRegion { footprint: crate::perception::Footprint { centre: [tcp.x, tcp.y + d, 0.53], ..r.footprint }, ..r }
    };
    let meets = |d: f64, margin: f64| {
        let r = super::regions::region_target_for_test(&at(d));
        rig.machine.motion.path_meets(&[rig.q], hand, &r, None, margin).is_some()
    };
    let d = (0..400).map(|k| 0.40 - 0.001 * k as f64).find(|&d| meets(d, 0.01)).expect("the region comes near");
    assert!(!meets(d, 0.0), "within the margin, not touching");
    rig.regions = vec![at(d)];
    rig.run_until(3.0, |_| false);
    let stops = rig.events.iter().filter(|e| e.what.contains("stopping to plan again")).count();
    assert!(stops <= 1, "{stops} stops: {:#?}", rig.events);
    assert!(
        rig.run_until(10.0, |r| r.said(1, "final approach")),
        "the reach goes on to the final approach: {:#?}",
        rig.events
    );
}
