//! The detector's adapter: each camera frame goes through the simulated Kinect's noise, the
//! robot's pixels (its shapes posed by forward kinematics of the measured joints, the carried
//! object, and their projector shadow) are masked, and the detector reports the objects that
//! became stable. It reads the calibration file and the URDF, never the simulator's truth.

use super::error::RunError;
use super::mask::{MaskView, ProjectorShadow, RobotPose, robot_mask};
use super::outcome::StageProfile;
use crate::camera::{CameraCalibration, DepthImage};
use crate::math::Vec3;
use std::time::Instant;

/// Frames of the empty table the background model is learnt from.
pub const BACKGROUND_FRAMES: usize = 10;
/// How far the robot's projected shapes are grown in the mask, px.
pub const ROBOT_MASK_DILATE_PX: f64 = 4.0;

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
    pub shape: crate::math::ObjectShape,
    /// Estimated centre of the object's base footprint on the table, m, and yaw (rad).
    pub base_centre: Vec3,
    /// See `base_centre`.
    pub yaw: f64,
}
/// Something the camera sees standing on the table, other than the robot: an object not yet
/// stable or partly hidden, a target, a person's hand. The planner keeps clear of it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SeenRegion {
    /// Its visible points as an upright solid on the table.
    pub footprint: crate::perception::Footprint,
    /// The detector's track, when it is a stable target.
    pub track: Option<u64>,
    /// Changing against the reference frame (eq. 5).
    pub moving: bool,
    /// When it was last seen (not hidden by the robot), s.
    pub seen_s: f64,
}

/// A region lower than this above the table is not an obstacle (the detector's own lower
/// bound for an object's top is twice as high), m.
const MIN_REGION_HEIGHT_M: f64 = 0.015;
/// Two regions whose rectangles come within this of each other are of the same thing, m.
const SAME_REGION_M: f64 = 0.01;

/// What one camera frame told.
#[derive(Debug, Clone, PartialEq)]
pub enum FrameNews {
    /// A frame of the empty table went into the background model.
    Learning,
    /// The background model is complete: from the next frame on, the detector watches.
    BackgroundLearnt,
    /// A watched frame: the targets that just became stable, and whether something other than
    /// the robot still moves in view (nothing is reported then).
    Seen {
        /// Newly stable targets (each track once, until forgotten).
        fresh: Vec<TargetInfo>,
        /// Something other than the robot moves in view.
        moving: bool,
        /// Everything in view other than the robot and the background, with what the robot
        /// hides now of what it saw before ([`Perception::regions`]).
        regions: Vec<SeenRegion>,
    },
}

/// Kinect noise + background model + detector.
pub struct Perception {
    /// Calibration the detector uses.
    pub calib: CameraCalibration,
    sensor: crate::sim::KinectSensor,
    background_frames: Vec<DepthImage>,
    detector: Option<crate::perception::Detector>,
    reported: std::collections::BTreeSet<u64>,
    moving: bool,
    background_frames_seen: usize,
    regions: Vec<SeenRegion>,
    /// The part of the clean frame the sensor reads for the detector's read region.
    window: Option<crate::sim::DepthWindow>,
}

impl Perception {
    /// A detector reading `calib`, with the scenario's noise (seeded).
    pub fn new(calib: CameraCalibration, noise: crate::task::NoiseKind, seed: u64) -> Self {
        Self {
            calib,
            sensor: crate::sim::KinectSensor::new(noise, seed ^ 0x4b1e_c7a0),
            background_frames: Vec::new(),
            detector: None,
            reported: Default::default(),
            moving: false,
            background_frames_seen: 0,
            regions: Vec::new(),
            window: None,
        }
    }

    /// One camera frame at time `t`: learnt into the background while it is being learnt
    /// ([`BACKGROUND_FRAMES`] frames), then read by the detector with the robot's pixels
    /// masked. The noise's time goes to `prof.noise_s`, the rest to `prof.detect_s`.
    pub fn take(
        &mut self,
        frame: &DepthImage,
        t: f64,
        robot: &RobotPose,
        prof: &mut StageProfile,
    ) -> Result<FrameNews, RunError> {
        let t0 = Instant::now();
        let noise_before = prof.noise_s;
        let news = if self.detector.is_none() {
            self.add_background(frame, prof);
            self.background_frames_seen += 1;
            if self.background_frames_seen >= BACKGROUND_FRAMES {
                self.finish_background()?;
                FrameNews::BackgroundLearnt
            } else {
                FrameNews::Learning
            }
        } else {
            let shadow = self.projector_shadow();
            let view = MaskView {
                calib: &self.calib,
                dilate_px: ROBOT_MASK_DILATE_PX,
                shadow: shadow.as_ref(),
                within: self.read_region(),
            };
            let mask = robot_mask(robot, &view);
            let fresh = self.observe(frame, t, &mask, prof);
            FrameNews::Seen { fresh, moving: self.moving, regions: self.regions.clone() }
        };
        prof.detect_s += t0.elapsed().as_secs_f64() - (prof.noise_s - noise_before);
        Ok(news)
    }

    fn read(&mut self, clean: &DepthImage, prof: &mut StageProfile) -> DepthImage {
        let t0 = std::time::Instant::now();
        // once the detector exists, only the pixels it reads are made noisy
        let out = match &self.detector {
            Some(d) => self.sensor.read_within(clean, d.read_region()),
            None => self.sensor.read(clean),
        };
        prof.noise_s += t0.elapsed().as_secs_f64();
        out
    }

    /// Feeds a frame of the empty table into the background model.
    pub fn add_background(&mut self, frame: &DepthImage, prof: &mut StageProfile) {
        let f = self.read(frame, prof);
        self.background_frames.push(f);
    }

    /// Ends background learning (per-pixel median of the frames, table plane).
    pub fn finish_background(&mut self) -> Result<(), RunError> {
        let bg = crate::perception::Background::from_frames(&self.background_frames).map_err(RunError::Background)?;
        let det = crate::perception::Detector::new(crate::perception::DetectorParams::default(), self.calib, bg)
            .map_err(RunError::Detector)?;
        let k = self.calib.intrinsics;
        self.window = self.sensor.window_for(det.read_region(), k.width, k.height);
        self.detector = Some(det);
        self.background_frames.clear();
        Ok(())
    }

    /// One frame at time `t` with the robot's pixels ignored: returns the targets that just
    /// became stable (each track once, until [`Self::forget`]).
    ///
    /// Nothing is reported on a frame where something else in view is still moving
    /// ([`Self::scene_moving`]: a person's hand, an object being set down): its arm can split a
    /// standing object's outline for a moment into a still "object" that is not there (a trial
    /// saw a 1.4 cm sliver of a box, 11 cm tall, reported while the person's hand passed over it,
    /// and it blocked the box's own grasp). A target that is stable while the scene moves is
    /// reported on the first still frame.
    pub fn observe(
        &mut self,
        frame: &DepthImage,
        t: f64,
        ignore: &crate::perception::Mask,
        prof: &mut StageProfile,
    ) -> Vec<TargetInfo> {
        let noisy = self.read(frame, prof);
        let Some(det) = self.detector.as_mut() else { return Vec::new() };
        self.moving = false;
        let Ok(d) = det.process(&noisy, t, Some(ignore)) else { return Vec::new() };
        self.moving = d.components.iter().any(|c| c.status == crate::perception::ComponentStatus::Moving);
        self.regions = remember_regions(&self.regions, &d.components, t, |p| hidden(&self.calib, ignore, p));
        let mut out = Vec::new();
        if self.moving {
            return out;
        }
        for tg in d.targets {
            if tg.occluded || !self.reported.insert(tg.track_id) {
                continue;
            }
            out.push(target_info(&tg));
        }
        out
    }

    /// The robot's shadow as the detector must allow for it: the Kinect's projector (at
    /// [`crate::camera::KinectNoiseParams`]'s baseline, the sensor's) lighting the table plane the
    /// background fit found; `None` before the background is learnt.
    pub fn projector_shadow(&self) -> Option<ProjectorShadow> {
        let t = self.detector.as_ref()?.table();
        let b = crate::camera::KinectNoiseParams::default().baseline_m;
        Some(ProjectorShadow { projector_cam: Vec3::new(b, 0.0, 0.0), plane_normal: t.normal, plane_offset: t.offset })
    }

    /// The pixels the detector reads ([`crate::perception::Detector::read_region`]); `None`
    /// before the background is learnt.
    pub fn read_region(&self) -> Option<&[(usize, usize)]> {
        self.detector.as_ref().map(|d| d.read_region())
    }

    /// The part of the clean frame the next frame is read from: once the background is learnt,
    /// what the sensor reads for the detector's read region; `None` (the whole frame) before.
    pub fn clean_window(&self) -> Option<crate::sim::DepthWindow> {
        self.window
    }

    /// True when the last frame held a foreground component of object size that is still
    /// changing (eq. 5): a person's hand reaching in, an object being set down or rolling. The
    /// robot's own pixels are ignored, so its motion alone does not count.
    pub fn scene_moving(&self) -> bool {
        self.moving
    }

    /// Everything in view other than the robot and the background, as of the last frame: each
    /// foreground component of object size at least [`MIN_REGION_HEIGHT_M`] high, and each one
    /// seen before that the robot now hides (kept until its place is seen empty). A component
    /// that touches the robot's pixels is taken as it was last seen clear of the robot, and
    /// not at all when it never was: alone it may be a fringe of the robot's own outline.
    pub fn regions(&self) -> &[SeenRegion] {
        &self.regions
    }

    /// Forgets a target, so the object is reported again once it is still.
    pub fn forget(&mut self, id: usize) {
        self.reported.remove(&(id as u64));
    }
}

/// The regions of a frame at time `t` with components `comps`, from those of the frame before
/// (`before`); `hidden` tells whether the robot hides a base-frame point from the camera.
fn remember_regions(
    before: &[SeenRegion],
    comps: &[crate::perception::Component],
    t: f64,
    hidden: impl Fn(&Vec3) -> bool,
) -> Vec<SeenRegion> {
    use crate::perception::{ComponentStatus, Footprint};
    let meets = |a: &Footprint, b: &Footprint| {
        a.samples(4).iter().any(|p| b.contains_xy(p[0], p[1], SAME_REGION_M))
            || b.samples(4).iter().any(|p| a.contains_xy(p[0], p[1], SAME_REGION_M))
    };
    let mut out: Vec<SeenRegion> = Vec::new();
    let mut kept = vec![false; before.len()];
    for c in comps {
        let Some(f) = c.footprint.filter(|f| f.height >= MIN_REGION_HEIGHT_M) else { continue };
        let moving = c.status == ComponentStatus::Moving;
        let earlier: Vec<usize> = (0..before.len()).filter(|&i| meets(&before[i].footprint, &f)).collect();
        if !c.occluded {
            earlier.iter().for_each(|&i| kept[i] = true);
            out.push(SeenRegion { footprint: f, track: c.track_id, moving, seen_s: t });
            continue;
        }
        // touching the robot: what was seen of it clear of the robot stands for it (the robot
        // hides part of it, and its fringe may join it); never seen clear: ignored
        for &i in &earlier {
            if !kept[i] {
                kept[i] = true;
                out.push(SeenRegion { moving, ..before[i] });
            }
        }
    }
    // what was seen before and is not seen now: kept while the robot hides its place
    for (r, _) in before.iter().zip(&kept).filter(|(_, k)| !**k) {
        let f = r.footprint;
        let top = |p: &[f64; 2]| Vec3::new(p[0], p[1], f.centre[2] + f.height);
        if f.samples(3).iter().any(|p| hidden(&top(p))) {
            out.push(*r);
        }
    }
    out
}

/// True when the robot's pixels in `mask` hide the base-frame point `p` from the camera.
fn hidden(calib: &CameraCalibration, mask: &crate::perception::Mask, p: &Vec3) -> bool {
    let Some((u, v)) = calib.intrinsics.project(&calib.to_camera(p)) else {
        return false;
    };
    let (u, v) = (u.round(), v.round());
    if u < 0.0 || v < 0.0 || u as usize >= mask.width || v as usize >= mask.height {
        return false;
    }
    mask.data[v as usize * mask.width + u as usize]
}

fn target_info(t: &crate::perception::Target) -> TargetInfo {
    let shape = t.shape();
    let h = shape.height();
    TargetInfo {
        id: t.track_id as usize,
        grasp_point: t.grasp_point,
        normal: t.normal,
        shape,
        base_centre: t.centre - Vec3::new(0.0, 0.0, h / 2.0),
        yaw: t.yaw_rad,
    }
}
#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn no_target_is_reported_while_something_else_in_view_moves() {
        use crate::perception::tests::{Solid, oblique_camera, render};
        let calib = oblique_camera();
        let mut p = Perception::new(calib, crate::task::NoiseKind::None, 1);
        let mut prof = crate::task::StageProfile::default();
        let empty = render(&calib, &[]);
        for _ in 0..10 {
            p.add_background(&empty, &mut prof);
        }
        p.finish_background().expect("background");
        let ignore = crate::perception::Mask::new(empty.width, empty.height);
        let cookie_box = Solid::Box { x: -0.70, y: -0.15, yaw: 0.3, hl: 0.08, hw: 0.03, h: 0.20 };
        // a person's forearm (a column here) sweeping slowly across the far side of the table
        let arm_at = |t: f64| Solid::Box { x: -0.45, y: -0.30 + 0.10 * t, yaw: 0.0, hl: 0.05, hw: 0.04, h: 0.30 };
        let mut t = 0.0;
        // eq. 5 compares each frame with the one 2 s before: from then on the arm is moving
        let (mut late_frames, mut seen_moving) = (0, 0);
        // the box stands still for 4 s while the arm keeps moving: no report
        while t < 4.0 {
            let frame = render(&calib, &[cookie_box, arm_at(t)]);
            let fresh = p.observe(&frame, t, &ignore, &mut prof);
            if t > 2.1 {
                late_frames += 1;
                seen_moving += p.scene_moving() as usize;
            }
            assert!(fresh.is_empty(), "reported {} target(s) at {t:.2} s with the arm moving", fresh.len());
            t += 1.0 / 30.0;
        }
        assert!(late_frames > 50 && seen_moving == late_frames, "moving in {seen_moving} of {late_frames} frames");
        // the arm leaves: the box is reported once the view is still, where it stands
        let mut reported = Vec::new();
        while t < 8.0 && reported.is_empty() {
            let frame = render(&calib, &[cookie_box]);
            reported = p.observe(&frame, t, &ignore, &mut prof);
            t += 1.0 / 30.0;
        }
        assert_eq!(reported.len(), 1, "the box is reported after the arm has left");
        let c = reported[0].base_centre;
        assert!((c.xy() - Vec3::new(-0.70, -0.15, 0.0).xy()).norm() < 0.01, "at {c:?}");
    }
}
