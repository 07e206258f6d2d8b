//! Scoring against the simulator's ground truth, kept apart from the pipeline it scores: the
//! [`Scorer`] watches a run through the [`Observer`] hooks and never feeds anything back.
//!
//! The true grasp point uses the pipeline's definition of the LEFT side face (base frame
//! "left" = +x, toward the arm): a cylinder's point on its surface at +x at half height; a box's
//! narrow vertical end face (an end of its long horizontal axis) whose outward normal n has
//! n·x ≥ 0 (ties: n·y > 0), at its centre.

use super::record::{Cause, CauseKind, ObjectRecord, Touched, UnexpectedContact};
use crate::math::ObjectShape;
use crate::math::{Pose, Vec3};
use crate::sim::{GeomClass, Sim};
use crate::task::outcome::{Event, Milestone, Observer};
use std::collections::{BTreeMap, BTreeSet};

/// The bin's inner opening in the base frame: x, y ranges and the rim height (m).
pub const BIN_INNER_X: (f64, f64) = (-0.905, -0.585);
/// See [`BIN_INNER_X`].
pub const BIN_INNER_Y: (f64, f64) = (0.425, 0.745);
/// See [`BIN_INNER_X`].
pub const BIN_RIM_Z: f64 = 0.10;

/// An object moved farther than this counts as moved (knocked, or moved by something else), m.
pub const MOVED_M: f64 = 0.005;
/// An object faster than this was flung by a contact blow-up in the simulation, not thrown or
/// carried, m/s. Measured: the fastest object of 40 default trials (seed 11) and of four
/// replayed throw misses moved at 2.66 m/s (falling into the bin after release); a free fall
/// of 1.8 m, three times the throw point's height above the floor, reaches 5.9 m/s.
pub const EJECTED_M_S: f64 = 6.0;
/// How long after a contact ends the object's motion is still put down to it, s.
pub const SETTLE_S: f64 = 1.0;
/// A lifted object is lost when it comes back down within this of the table, m.
const LOST_BELOW_M: f64 = 0.02;
/// The object in the hand counts as carried, and what it strikes as struck by the robot, once it
/// is this far above its resting height, m.
const CARRIED_LIFT_M: f64 = 0.01;
/// The robot part named for a contact of the carried object with another object.
const CARRIED: &str = "CarriedObject";

/// An unexpected touch of an object under way: where the object stood when it began.
#[derive(Debug, Clone, Copy)]
struct Touch {
    from: Vec3,
    last_t: f64,
    /// Index into [`Scorer::unexpected`].
    contact: usize,
}

/// What happened to one object, for its cause.
#[derive(Debug, Clone, Default)]
struct History {
    touch: Option<Touch>,
    /// The first touch that moved it: time, the robot part, and its entry in the unexpected
    /// contacts (which holds how far the touch moved it in the end).
    knocked: Option<(f64, String, usize)>,
    /// Where it stood when it was last detected still (the reference for [`Self::moved`]).
    still_at: Option<Vec3>,
    /// The first time it moved with nothing of the robot touching it, and how far.
    moved: Option<(f64, f64)>,
    /// When it was lost from the hand after a lift.
    lost_t: Option<f64>,
}

/// The true grasp point and outward face normal of an upright object at `pose`.
pub fn true_grasp_point(shape: &ObjectShape, pose: &Pose) -> (Vec3, Vec3) {
    let c = pose.translation.vector;
    match shape {
        ObjectShape::Cylinder { radius, .. } => (c + Vec3::x() * *radius, Vec3::x()),
        ObjectShape::Box { size } => {
            let (axis, half) = if size[0] >= size[1] { (Vec3::x(), size[0] / 2.0) } else { (Vec3::y(), size[1] / 2.0) };
            let mut n = pose.rotation * axis;
            n.z = 0.0;
            let n = n.try_normalize(1e-12).unwrap_or(Vec3::x());
            let n = if n.x > 1e-9 || (n.x.abs() <= 1e-9 && n.y > 0.0) { n } else { -n };
            (c + n * half, n)
        }
    }
}

/// `p` (base frame) in the frame of the hand's tcp now.
fn in_tcp_frame(sim: &Sim, p: &Vec3) -> Vec3 {
    sim.tcp_pose_truth().inverse_transform_point(&nalgebra::Point3::from(*p)).coords
}

/// True when the point is inside the bin, below its rim.
pub fn in_bin(p: &Vec3) -> bool {
    p.x > BIN_INNER_X.0 && p.x < BIN_INNER_X.1 && p.y > BIN_INNER_Y.0 && p.y < BIN_INNER_Y.1 && p.z < BIN_RIM_Z
}

/// What the scorer knows about one scenario object.
#[derive(Debug, Clone, PartialEq)]
pub struct ScoredObject {
    /// Index in the sim's objects.
    pub sim_index: usize,
    /// Shape.
    pub shape: ObjectShape,
    /// Detector target ids matched to it.
    pub targets: Vec<usize>,
    /// Detection error of the first matching detection, m.
    pub detection_error_m: Option<f64>,
    /// tcp error at the grasp point, m.
    pub tcp_error_grasp_m: Option<f64>,
    /// tcp error at the throw point, m.
    pub tcp_error_throw_m: Option<f64>,
    /// Highest the object ever was above the table while not in the person's hand, m.
    pub max_lift_m: f64,
    /// Where it sat in the tcp's frame when the hand first carried it clear of its support
    /// (the start of [`Self::carry_slip_m`]).
    pub carried_from: Option<Vec3>,
    /// How far it moved in the tcp's frame from then to the throw point, m.
    pub carry_slip_m: Option<f64>,
    /// Where it sat in the tcp's frame at the grasp point, before closing.
    pub at_grasp_point: Option<Vec3>,
    /// How far it moved in the tcp's frame from the grasp point to `carried_from`, m.
    pub lift_shift_m: Option<f64>,
    /// Released over the bin at least once.
    pub released_over_bin: bool,
    /// In the bin at the last step.
    pub in_bin_now: bool,
    /// Where it is now (base frame, m).
    pub position_now: Vec3,
    /// The highest speed it reached, m/s.
    pub peak_speed_m_s: f64,
    /// When it first moved faster than anything in the cell can send it: its speed (m/s) and
    /// the time (s). See [`EJECTED_M_S`].
    pub ejected: Option<(f64, f64)>,
}

impl ScoredObject {
    /// Height of its centre standing upright on the table, m.
    fn rest_z(&self) -> f64 {
        crate::task::scenario::TABLE_TOP_Z + self.shape.height() / 2.0
    }

    /// True when it is now more than [`CARRIED_LIFT_M`] above its resting height.
    fn lifted_clear(&self) -> bool {
        self.position_now.z - self.rest_z() > CARRIED_LIFT_M
    }
}

/// The scorer of one run.
#[derive(Debug, Clone)]
pub struct Scorer {
    names: Vec<String>,
    objects: Vec<ScoredObject>,
    target_object: BTreeMap<usize, usize>,
    /// Object the hand is allowed to touch now (approach .. release + grace).
    touch_allowed: Option<usize>,
    touch_allowed_until: f64,
    previous_pairs: BTreeSet<(usize, usize)>,
    /// The object being handled (from the start of its reach to its release), by index.
    handling: Option<usize>,
    history: Vec<History>,
    /// Unexpected contacts, one entry per pair of robot part class and what it touched.
    pub unexpected: Vec<UnexpectedContact>,
    /// Number of unexpected contact episodes.
    pub unexpected_count: usize,
}

impl Scorer {
    /// Scores the objects of a scenario that are not skipped (resolved in the sim at start).
    pub fn for_scenario(scn: &crate::task::Scenario) -> Self {
        let objs: Vec<(String, ObjectShape)> = scn
            .objects
            .iter()
            .filter(|o| o.skip_reason.is_none())
            .map(|o| (o.body.name.clone(), o.body.shape))
            .collect();
        let mut s = Self::new(&objs.iter().map(|(_, sh)| (usize::MAX, *sh)).collect::<Vec<_>>());
        s.names = objs.into_iter().map(|(n, _)| n).collect();
        s
    }

    /// Scores objects at `sim` indices with their shapes.
    pub fn new(objects: &[(usize, ObjectShape)]) -> Self {
        Self {
            names: Vec::new(),
            objects: objects
                .iter()
                .map(|(i, s)| ScoredObject {
                    sim_index: *i,
                    shape: *s,
                    targets: vec![],
                    detection_error_m: None,
                    tcp_error_grasp_m: None,
                    tcp_error_throw_m: None,
                    carried_from: None,
                    carry_slip_m: None,
                    at_grasp_point: None,
                    lift_shift_m: None,
                    max_lift_m: 0.0,
                    released_over_bin: false,
                    in_bin_now: false,
                    position_now: Vec3::zeros(),
                    peak_speed_m_s: 0.0,
                    ejected: None,
                })
                .collect(),
            target_object: BTreeMap::new(),
            touch_allowed: None,
            touch_allowed_until: f64::NEG_INFINITY,
            previous_pairs: BTreeSet::new(),
            handling: None,
            history: vec![History::default(); objects.len()],
            unexpected: vec![],
            unexpected_count: 0,
        }
    }

    /// Per-object scores.
    pub fn objects(&self) -> &[ScoredObject] {
        &self.objects
    }

    /// The scenario object (index into [`Self::objects`]) a detector target was matched to.
    pub fn object_of_target(&self, target: usize) -> Option<usize> {
        self.target_object.get(&target).copied()
    }

    fn nearest_object(&self, sim: &Sim, p: &Vec3) -> Option<(usize, f64)> {
        self.objects
            .iter()
            .enumerate()
            .map(|(k, o)| {
                let pose = sim.object_pose_truth(o.sim_index);
                let (g, _) = true_grasp_point(&o.shape, &pose);
                (k, (g - p).norm())
            })
            .min_by(|a, b| a.1.total_cmp(&b.1))
    }

    /// True when object `k` is in the bin now.
    pub fn object_in_bin(&self, sim: &Sim, k: usize) -> bool {
        in_bin(&sim.object_pose_truth(self.objects[k].sim_index).translation.vector)
    }

    /// True when object `k` stands on the table now.
    pub fn object_on_table(&self, sim: &Sim, k: usize) -> bool {
        let o = &self.objects[k];
        let p = sim.object_pose_truth(o.sim_index).translation.vector;
        (p.z - o.rest_z()).abs() < 0.02
            && p.x > crate::task::scenario::TABLE_X.0
            && p.x < crate::task::scenario::TABLE_X.1
            && p.y > crate::task::scenario::TABLE_Y.0
            && p.y < crate::task::scenario::TABLE_Y.1
    }
}

impl Scorer {
    /// The detector targets matched to scenario object `name` (none when it was never seen).
    pub fn targets_of(&self, name: &str) -> &[usize] {
        self.names.iter().position(|n| n == name).and_then(|k| self.objects.get(k)).map_or(&[], |o| &o.targets)
    }

    /// Per-object records at the end of a run: in the bin or the stage that failed.
    pub fn object_records(&self, scn: &crate::task::Scenario, report: &crate::task::RunReport) -> Vec<ObjectRecord> {
        use crate::task::FailureStage as F;
        let mut out = Vec::new();
        let mut k = 0;
        for so in &scn.objects {
            let (x, y) = (so.pose.translation.vector.x, so.pose.translation.vector.y);
            let yaw_deg = so.pose.rotation.euler_angles().2.to_degrees();
            let kind = match so.body.shape {
                ObjectShape::Box { .. } => "box",
                ObjectShape::Cylinder { .. } => "cylinder",
            };
            let mut rec = ObjectRecord {
                name: so.body.name.clone(),
                kind: kind.into(),
                x,
                y,
                yaw_deg,
                in_bin: false,
                failure_stage: None,
                reason: None,
                detection_error_m: None,
                tcp_error_grasp_m: None,
                tcp_error_throw_m: None,
                carry_slip_m: None,
                lift_shift_m: None,
                planning_ms: vec![],
                planners: vec![],
                grasps: vec![],
                rejected: vec![],
                cause: None,
            };
            if let Some(r) = &so.skip_reason {
                rec.failure_stage = Some(F::Skipped);
                rec.reason = Some(r.clone());
                out.push(rec);
                continue;
            }
            let Some(o) = self.objects.get(k) else { break };
            k += 1;
            rec.in_bin = o.in_bin_now;
            rec.detection_error_m = o.detection_error_m;
            rec.tcp_error_grasp_m = o.tcp_error_grasp_m;
            rec.tcp_error_throw_m = o.tcp_error_throw_m;
            rec.carry_slip_m = o.carry_slip_m;
            rec.lift_shift_m = o.lift_shift_m;
            for e in report.events.iter().filter(|e| e.target.is_some_and(|t| o.targets.contains(&t))) {
                rec.planning_ms.extend(e.planning_ms);
                rec.planners.extend(e.planner.clone());
                rec.grasps.extend(e.grasp);
                if !o.in_bin_now && !e.rejected.is_empty() {
                    rec.rejected.clone_from(&e.rejected);
                }
            }
            if !rec.in_bin {
                let pipeline = report
                    .target_outcomes
                    .iter()
                    .rev()
                    .find(|(t, _)| o.targets.contains(t))
                    .and_then(|(_, f)| f.clone());
                let (stage, reason) = if let Some((v, t)) = o.ejected {
                    let p = o.position_now;
                    (
                        F::SimulationUnstable,
                        format!(
                            "flung at {v:.1} m/s at {t:.1} s, faster than anything in the cell moves an object \
                             (a contact blow-up in the simulation); ended at {:.2}, {:.2}, {:.2} m",
                            p.x, p.y, p.z
                        ),
                    )
                } else if o.targets.is_empty() {
                    (F::Detection, "never became a stable target".to_string())
                } else if let Some((F::SimulationUnstable, r)) = &report.aborted {
                    (F::SimulationUnstable, r.clone())
                } else if o.released_over_bin {
                    {
                        let p = o.position_now;
                        (
                            F::ThrowMiss,
                            format!(
                                "released above the bin but did not land in it (ended at {:.3}, {:.3}, {:.3} m)",
                                p.x, p.y, p.z
                            ),
                        )
                    }
                } else if let Some((stage, reason)) = pipeline {
                    if stage == F::Timeout && o.max_lift_m > 0.05 {
                        (F::Slip, "lifted, then lost before the throw point".into())
                    } else {
                        (stage, reason)
                    }
                } else if o.max_lift_m > 0.05 {
                    (F::Slip, "lifted, then lost before the throw point".into())
                } else {
                    (F::Timeout, "still on the table at the end".into())
                };
                rec.cause = Some(self.cause_of(k - 1, stage, &reason, report));
                rec.failure_stage = Some(stage);
                rec.reason = Some(reason);
            }
            out.push(rec);
        }
        out
    }
}

impl Scorer {
    /// The cause of object `k`'s failure at `stage` (for `reason`): the first knock or move
    /// in its history, else a slip, else the stage's own reason.
    fn cause_of(
        &self,
        k: usize,
        stage: crate::task::FailureStage,
        reason: &str,
        report: &crate::task::RunReport,
    ) -> Cause {
        use crate::task::FailureStage as F;
        let h = &self.history[k];
        let doing = |t: f64| self.doing_at(t, report);
        let knock = h.knocked.as_ref().map(|(t, robot, contact)| {
            // how far that touch moved it in the end, not only past the threshold
            let d = self.unexpected.get(*contact).map_or(MOVED_M, |u| u.moved_m);
            let part = match robot.as_str() {
                "Finger" => "the fingers",
                "Palm" => "the palm",
                CARRIED => "the object in the hand",
                _ => "the arm",
            };
            let what = format!("knocked by {part} at {t:.1} s (moved {:.0} mm){}", d * 1e3, doing(*t));
            (*t, Cause { kind: CauseKind::Knocked, what })
        });
        let moved = h.moved.map(|(t, _)| {
            let what = format!(
                "moved over {:.0} mm at {t:.1} s with nothing of the robot touching it (set down against, or it rolled){}",
                MOVED_M * 1e3,
                doing(t)
            );
            (t, Cause { kind: CauseKind::Moved, what })
        });
        let first = match (knock, moved) {
            (Some(a), Some(b)) => Some(if a.0 <= b.0 { a } else { b }),
            (a, b) => a.or(b),
        };
        if let Some((_, c)) = first {
            return c;
        }
        let (kind, what) = match stage {
            F::Slip => {
                let when = h.lost_t.map_or(String::new(), |t| format!(" at {t:.1} s{}", doing(t)));
                (CauseKind::Slipped, format!("slipped from the hand{when}"))
            }
            F::ThrowMiss => (CauseKind::ThrowMissed, reason.to_string()),
            F::Detection => (CauseKind::NotDetected, reason.to_string()),
            F::Unreachable => (CauseKind::NoGrasp, format!("no candidate grasp: {reason}")),
            F::Planning => (CauseKind::NoPath, reason.to_string()),
            F::Grasp => (CauseKind::GraspFailed, reason.to_string()),
            F::SimulationUnstable => (CauseKind::Unstable, reason.to_string()),
            F::Timeout | F::Skipped | F::Crash => (CauseKind::Timeout, reason.to_string()),
        };
        Cause { kind, what }
    }

    /// What the robot was doing at time `t`, by the run's last event before it about a target:
    /// ` while reaching for cookie_box_0`; empty when nothing was under way.
    fn doing_at(&self, t: f64, report: &crate::task::RunReport) -> String {
        use crate::task::TaskState as S;
        let Some(e) = report.events.iter().take_while(|e| e.t <= t).filter(|e| e.target.is_some()).last() else {
            return String::new();
        };
        let verb = match e.state {
            S::ToGrasp => "reaching for",
            S::Approach => "approaching",
            S::Closing => "closing on",
            S::Lifting => "lifting",
            S::ToThrow => "carrying",
            S::Releasing => "releasing",
            S::Idle | S::Background | S::ToZero => return String::new(),
        };
        let name = e
            .target
            .and_then(|id| self.target_object.get(&id))
            .and_then(|&k| self.names.get(k).cloned())
            .unwrap_or_else(|| format!("target {}", e.target.unwrap_or(0)));
        format!(" while {verb} {name}")
    }

    /// How far each object was moved by what touched it, or with nothing touching it; when a
    /// lifted object in hand was lost.
    fn follow_objects(&mut self, sim: &Sim, touching: &BTreeSet<usize>) {
        let t = sim.time();
        for k in 0..self.objects.len() {
            let p = self.objects[k].position_now;
            let lift = self.objects[k].max_lift_m;
            let handled = Some(k) == self.handling;
            let released = self.objects[k].released_over_bin;
            let table_z = self.objects[k].rest_z();
            let h = &mut self.history[k];
            if handled && lift > 0.05 && !released && h.lost_t.is_none() && p.z - table_z < LOST_BELOW_M {
                h.lost_t = Some(t);
            }
            if let Some(tc) = h.touch {
                let d = (p - tc.from).norm();
                let u = &mut self.unexpected[tc.contact];
                u.moved_m = u.moved_m.max(d);
                if d > MOVED_M && h.knocked.is_none() && !handled {
                    h.knocked = Some((tc.last_t, u.robot.clone(), tc.contact));
                }
                if t - tc.last_t > SETTLE_S && !touching.contains(&k) {
                    h.touch = None;
                    h.still_at = Some(p); // where the touch left it
                }
                continue;
            }
            if handled {
                // the hand is meant to move it; it is followed again from its next detection
                h.still_at = None;
                continue;
            }
            if let Some(at) = h.still_at
                && h.moved.is_none()
            {
                // across the table only: settling into the table is not a move
                let d = (p - at).xy().norm();
                if d > MOVED_M {
                    h.moved = Some((t, d));
                }
            }
        }
    }
}

impl Observer for Scorer {
    fn on_start(&mut self, sim: &Sim) {
        for (k, n) in self.names.iter().enumerate() {
            if let (Some(i), Some(o)) = (sim.object_index(n), self.objects.get_mut(k)) {
                o.sim_index = i;
            }
        }
    }

    fn on_step(&mut self, sim: &Sim) {
        let t = sim.time();
        let handling = self.handling;
        for (k, o) in self.objects.iter_mut().enumerate() {
            let p = sim.object_pose_truth(o.sim_index).translation.vector;
            o.in_bin_now = in_bin(&p);
            o.position_now = p;
            let speed = sim.object_speed(o.sim_index);
            o.peak_speed_m_s = o.peak_speed_m_s.max(speed);
            if speed > EJECTED_M_S && o.ejected.is_none() {
                o.ejected = Some((speed, t));
            }
            let lift = p.z - o.rest_z();
            // lifted by the robot, not carried in by the person
            if lift > o.max_lift_m && p.x > -1.0 && Some(k) == handling {
                o.max_lift_m = lift;
            }
        }
        let allowed = self.touch_allowed.filter(|_| t <= self.touch_allowed_until);
        let allowed_sim = allowed.map(|k| self.objects[k].sim_index);
        // the object in the hand once it is off its support: what it strikes, the robot strikes
        let carried_sim = allowed.filter(|&k| self.objects[k].lifted_clear()).map(|k| self.objects[k].sim_index);
        if let Some(k) = handling
            && let Some(o) = self.objects.get_mut(k)
            && o.carried_from.is_none()
            && !o.released_over_bin
            && o.lifted_clear()
        {
            let from = in_tcp_frame(sim, &o.position_now);
            o.carried_from = Some(from);
            o.lift_shift_m = o.at_grasp_point.map(|g| (from - g).norm());
        }
        let mut pairs = BTreeSet::new();
        let mut touching: BTreeSet<usize> = BTreeSet::new();
        for c in sim.contact_classes() {
            use crate::sim::ContactSide::{Robot, World};
            let is_carried = |g: GeomClass| matches!(g, GeomClass::Object(i) if Some(i) == carried_sim);
            let is_object = |g: GeomClass| matches!(g, GeomClass::Object(_));
            let (r, w) = match (c.0.side(), c.1.side()) {
                (Robot, World) => (Some(c.0), c.1),
                (World, Robot) => (Some(c.1), c.0),
                (World, World) if is_carried(c.0) && is_object(c.1) => (None, c.1),
                (World, World) if is_carried(c.1) && is_object(c.0) => (None, c.0),
                _ => continue,
            };
            let hand = matches!(r, Some(GeomClass::Finger | GeomClass::Palm));
            if let GeomClass::Object(i) = w
                && hand
                && Some(i) == allowed_sim
            {
                continue;
            }
            if w == GeomClass::Other {
                continue; // the person's hand has no collisions; the camera housing is out of reach
            }
            let object = match w {
                GeomClass::Object(i) => self.objects.iter().position(|o| o.sim_index == i),
                _ => None,
            };
            let touched = match (w, object) {
                (_, Some(k)) if Some(k) == self.handling => Touched::Target,
                (_, Some(_)) => Touched::Neighbour,
                (GeomClass::Table, _) => Touched::Table,
                (GeomClass::Bin, _) => Touched::Bin,
                _ => Touched::Other,
            };
            let key = (c.2, c.3);
            pairs.insert(key);
            let robot = match r {
                Some(r) => format!("{r:?}"),
                None => CARRIED.to_string(),
            };
            let other = match object {
                Some(k) => self.names.get(k).cloned().unwrap_or_else(|| format!("{w:?}")),
                None => format!("{w:?}"),
            };
            let entry = match self.unexpected.iter().position(|u| u.robot == robot && u.other == other) {
                Some(e) => e,
                None => {
                    let u = UnexpectedContact { t, robot, other, episodes: 0, touched, moved_m: 0.0 };
                    self.unexpected.push(u);
                    self.unexpected.len() - 1
                }
            };
            if !self.previous_pairs.contains(&key) {
                self.unexpected_count += 1;
                self.unexpected[entry].episodes += 1;
            }
            if let Some(k) = object {
                touching.insert(k);
                let h = &mut self.history[k];
                let from = match h.touch {
                    Some(tc) if t - tc.last_t <= SETTLE_S => tc.from,
                    _ => sim.object_pose_truth(self.objects[k].sim_index).translation.vector,
                };
                h.touch = Some(Touch { from, last_t: t, contact: entry });
            }
        }
        self.previous_pairs = pairs;
        self.follow_objects(sim, &touching);
    }

    fn on_milestone(&mut self, sim: &Sim, m: &Milestone, event: &mut Event) {
        match *m {
            Milestone::Detected { target, grasp_point } => {
                if let Some((k, d)) = self.nearest_object(sim, &grasp_point) {
                    self.target_object.insert(target, k);
                    let o = &mut self.objects[k];
                    o.targets.push(target);
                    if o.detection_error_m.is_none() {
                        o.detection_error_m = Some(d);
                    }
                    event.detection_error_m = Some(d);
                    event.object = Some(sim.objects()[o.sim_index].name.clone());
                    let h = &mut self.history[k];
                    if h.touch.is_none() {
                        h.still_at = Some(sim.object_pose_truth(self.objects[k].sim_index).translation.vector);
                    }
                }
            }
            Milestone::StartReach { target } => {
                self.handling = self.target_object.get(&target).copied();
            }
            Milestone::StartApproach { target, .. } => {
                self.touch_allowed = self.target_object.get(&target).copied();
                self.touch_allowed_until = f64::INFINITY;
            }
            Milestone::AtGraspPoint { target, grasp_point } => {
                let tcp = sim.tcp_pose_truth().translation.vector;
                let e = (tcp - grasp_point).norm();
                event.tcp_error_m = Some(e);
                if let Some(&k) = self.target_object.get(&target) {
                    self.objects[k].tcp_error_grasp_m.get_or_insert(e);
                    let here = in_tcp_frame(sim, &self.objects[k].position_now);
                    self.objects[k].at_grasp_point = Some(here);
                    event.object = Some(sim.objects()[self.objects[k].sim_index].name.clone());
                }
            }
            Milestone::AtThrowPoint { target, throw_point } => {
                let tcp = sim.tcp_pose_truth().translation.vector;
                let e = (tcp - throw_point).norm();
                event.tcp_error_m = Some(e);
                if let Some(&k) = self.target_object.get(&target) {
                    let o = &mut self.objects[k];
                    o.tcp_error_throw_m.get_or_insert(e);
                    if let Some(from) = o.carried_from
                        && !o.released_over_bin
                    {
                        o.carry_slip_m = Some((in_tcp_frame(sim, &o.position_now) - from).norm());
                    }
                    o.released_over_bin = true;
                    event.object = Some(sim.objects()[o.sim_index].name.clone());
                }
                // the hand may still touch the released object for a moment
                self.touch_allowed_until = sim.time() + 1.5;
                self.handling = None;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn left_face_of_a_box_faces_plus_x() {
        let shape = ObjectShape::Box { size: [0.16, 0.06, 0.20] };
        for deg in [-170.0f64, -95.0, -30.0, 0.0, 45.0, 89.0, 135.0, 179.0] {
            let pose = Pose::from_parts(
                nalgebra::Translation3::new(-0.6, -0.1, 0.63),
                nalgebra::UnitQuaternion::from_euler_angles(0.0, 0.0, deg.to_radians()),
            );
            let (p, n) = true_grasp_point(&shape, &pose);
            assert!(n.x >= -1e-9, "yaw {deg}: normal {n:?}");
            assert!(((p - pose.translation.vector).norm() - 0.08).abs() < 1e-12);
            assert!((p.z - 0.63).abs() < 1e-12);
        }
    }

    #[test]
    fn cylinder_grasp_point_is_at_plus_x() {
        let shape = ObjectShape::Cylinder { radius: 0.0375, height: 0.23 };
        let pose =
            Pose::from_parts(nalgebra::Translation3::new(-0.6245, -0.26, 0.645), nalgebra::UnitQuaternion::identity());
        let (p, _) = true_grasp_point(&shape, &pose);
        assert!((p - Vec3::new(-0.587, -0.26, 0.645)).norm() < 1e-9);
    }
}
