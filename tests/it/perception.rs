//! The detector on rendered Kinect frames of the real scene: empty-table false positives under
//! noise, two objects at once, and a person's hand setting an object down (eq. 5: no target
//! until the hand has left and the object is still). The calibration here is made from the
//! simulator's true camera pose (a test helper: the pipeline itself reads a calibration file).

use super::common::*;
use kinect_grasp::camera::{CameraCalibration, DepthImage, KinectNoise, KinectNoiseParams, kinect_depth_intrinsics};
use kinect_grasp::math::{Pose, Vec3};
use kinect_grasp::perception::{Background, ComponentStatus, Detector, DetectorParams, ObjectKind};
use kinect_grasp::sim::{CameraKind, Sim};

fn truth_calibration(sim: &Sim) -> CameraCalibration {
    CameraCalibration {
        intrinsics: kinect_depth_intrinsics(),
        base_from_camera: sim.camera_pose_truth(CameraKind::Depth),
        reprojection_rms_px: 0.0,
        views: 0,
    }
}

fn kinect() -> KinectNoise {
    KinectNoise::new(KinectNoiseParams::default(), kinect_depth_intrinsics())
}

fn detector(sim: &mut Sim, noise: Option<&KinectNoise>, rng: &mut impl rand::Rng) -> Detector {
    let clean = sim.render_depth().expect("render");
    let frames: Vec<DepthImage> =
        (0..30).map(|_| noise.map_or_else(|| clean.clone(), |n| n.apply(&clean, rng))).collect();
    let bg = Background::from_frames(&frames).expect("background");
    Detector::new(DetectorParams::default(), truth_calibration(sim), bg).expect("detector")
}

fn standing(x: f64, y: f64, half_h: f64, yaw: f64) -> Pose {
    Pose::from_parts(
        nalgebra::Translation3::new(x, y, 0.530 + half_h),
        nalgebra::UnitQuaternion::from_euler_angles(0.0, 0.0, yaw),
    )
}

#[test]
fn a_thousand_noisy_frames_of_the_empty_table_give_no_target() {
    let mut sim = sim();
    let n = kinect();
    let mut rng = rng(11);
    let mut det = detector(&mut sim, Some(&n), &mut rng);
    let clean = sim.render_depth().expect("render");
    let mut targets = 0;
    let mut components = 0;
    for i in 0..1000 {
        let d = det.process(&n.apply(&clean, &mut rng), i as f64 / 30.0, None).expect("frame");
        targets += d.targets.len();
        components += d.components.len();
    }
    assert_eq!(targets, 0, "false positives on the empty table ({components} noise components in all)");
}

#[test]
fn two_objects_at_once_are_found_separately() {
    let mut sim = sim();
    let mut rng = rng(12);
    let n = kinect();
    let mut det = detector(&mut sim, Some(&n), &mut rng);
    let can = sim.object_index("chips_can").expect("chips_can");
    let bx = sim.object_index("cookie_box").expect("cookie_box");
    sim.set_object_pose(can, &standing(-0.70, -0.25, 0.115, 0.0));
    sim.set_object_pose(bx, &standing(-0.52, 0.02, 0.10, 0.9));
    sim.step(50).expect("step");
    det.process(&n.apply(&sim.render_depth().expect("render"), &mut rng), 0.0, None).expect("frame");
    sim.step(1000).expect("step");
    let d = det.process(&n.apply(&sim.render_depth().expect("render"), &mut rng), 2.0, None).expect("frame");
    assert_eq!(d.targets.len(), 2, "{:?}", d.components);
    let can_gp = sim.object_pose_truth(can).translation.vector + Vec3::new(0.0375, 0.0, 0.0);
    let bpose = sim.object_pose_truth(bx);
    let a = bpose.rotation * Vec3::x();
    let nrm = if a.x > 0.0 { a } else { -a };
    let box_gp = bpose.translation.vector + nrm * 0.08;
    for (want, kind) in [(can_gp, ObjectKind::Cylinder), (box_gp, ObjectKind::Box)] {
        let t = d.targets.iter().find(|t| t.kind == kind).expect("both kinds");
        assert!((t.grasp_point - want).norm() < 0.005, "{kind:?}: {:?} vs {want:?}", t.grasp_point);
    }
}

/// The person's hand (the scene's mocap body) carries the jar in from off the table, sets it
/// down, lets go and leaves; the Kinect runs at 30 Hz with noise throughout.
#[test]
fn a_hand_setting_an_object_down_gives_no_target_until_it_has_left_and_the_object_is_still() {
    let mut sim = sim();
    let mut rng = rng(13);
    let n = kinect();
    let mut det = detector(&mut sim, Some(&n), &mut rng);
    let jar = sim.object_index("canned_jar").expect("canned_jar");
    let half_h = 0.055;
    let (gx, gy) = (-0.60, -0.12);
    // hand poses: the palm (0.015 half-thick) rests on the jar's top
    let palm_over = |x: f64, y: f64, bottom_z: f64| {
        Pose::from_parts(
            nalgebra::Translation3::new(x, y, bottom_z + 2.0 * half_h + 0.016),
            nalgebra::UnitQuaternion::identity(),
        )
    };
    let start = (-0.60, -1.20, 0.95);
    let hand_at = |t: f64| -> (f64, f64, f64) {
        let lerp = |a: (f64, f64, f64), b: (f64, f64, f64), s: f64| {
            let s = s.clamp(0.0, 1.0);
            let s = s * s * (3.0 - 2.0 * s);
            (a.0 + (b.0 - a.0) * s, a.1 + (b.1 - a.1) * s, a.2 + (b.2 - a.2) * s)
        };
        let above = (gx, gy, 0.70);
        let down = (gx, gy, 0.5305);
        if t < 1.5 {
            lerp(start, above, t / 1.5)
        } else if t < 2.3 {
            lerp(above, down, (t - 1.5) / 0.8)
        } else if t < 2.6 {
            lerp(down, (gx, gy, 0.62), (t - 2.3) / 0.3)
        } else {
            lerp((gx, gy, 0.62), start, (t - 2.6) / 1.0)
        }
    };
    let (t_release, t_left) = (2.3, 3.6);
    let s0 = hand_at(0.0);
    sim.set_human_hand(&palm_over(s0.0, s0.1, s0.2));
    sim.set_object_pose(
        jar,
        &Pose::from_parts(nalgebra::Translation3::new(s0.0, s0.1, s0.2 + half_h), nalgebra::UnitQuaternion::identity()),
    );
    sim.set_carried(jar, true);
    let dt = sim.timestep();
    let steps = (1.0 / 30.0 / dt).round() as usize;
    let mut carried = true;
    let mut first_target: Option<f64> = None;
    let mut seen_moving = 0;
    let mut t_still: Option<f64> = None;
    let t0 = sim.time();
    while sim.time() - t0 < 8.0 {
        for _ in 0..steps {
            let t = sim.time() - t0;
            let p = hand_at(t);
            sim.set_human_hand(&palm_over(p.0, p.1, p.2));
            if carried && t >= t_release {
                sim.set_carried(jar, false);
                carried = false;
            }
            sim.step(1).expect("step");
        }
        let t = sim.time() - t0;
        if t > t_release && sim.object_speed(jar) < 1e-3 {
            t_still.get_or_insert(t);
        } else if t > t_release {
            t_still = None;
        }
        let frame = n.apply(&sim.render_depth().expect("render"), &mut rng);
        let d = det.process(&frame, t, None).expect("frame");
        seen_moving += d.components.iter().filter(|c| c.status == ComponentStatus::Moving).count();
        if !d.targets.is_empty() {
            assert!(t >= t_left, "a target at t = {t:.2} s while the hand is still in view");
            let ts = t_still.expect("the object is still");
            assert!(t >= ts + 1.9, "a target at t = {t:.2} s, only {:.2} s after the object came to rest", t - ts);
            first_target.get_or_insert(t);
            let pose = sim.object_pose_truth(jar);
            let want = pose.translation.vector + Vec3::new(0.0425, 0.0, 0.0);
            let got = d.targets[0].grasp_point;
            assert!((got - want).norm() < 0.005, "grasp point {got:?} vs truth {want:?}");
            assert_eq!(d.targets[0].kind, ObjectKind::Cylinder);
        }
    }
    assert!(seen_moving > 10, "the hand and the carried jar were seen moving ({seen_moving} component-frames)");
    let ft = first_target.expect("the jar becomes a target once the hand has left");
    assert!(ft <= t_left + 2.0 + 0.5, "first target only at {ft:.2} s");
}

/// The detector reads only its read region: Kinect noise computed there alone (the rest of the
/// frame invalid, as the pipeline makes it) gives the detections of the whole noisy frame, frame
/// for frame, while objects stand, are moved, and stand near the table's edges.
#[test]
fn noise_computed_only_where_the_detector_reads_gives_the_same_detections() {
    use kinect_grasp::camera::NoiseBuffers;
    let mut sim = sim();
    let n = kinect();
    let mut rng = rng(14);
    let whole_det = detector(&mut sim, Some(&n), &mut rng);
    let mut part_det =
        Detector::new(*whole_det.params(), *whole_det.calibration(), whole_det.background().clone()).expect("detector");
    let mut whole_det = whole_det;
    let region = part_det.read_region().to_vec();
    let w = region.len();
    let read: usize = region.iter().map(|&(a, b)| b.saturating_sub(a)).sum();
    assert!(read > 0 && read < 320 * w / 2, "{read} pixels read of {}", 320 * w);
    let can = sim.object_index("chips_can").expect("chips_can");
    let bx = sim.object_index("cookie_box").expect("cookie_box");
    let jar = sim.object_index("canned_jar").expect("canned_jar");
    let (mut a, mut b) = (rng.clone(), rng);
    let (mut ba, mut bb) = (NoiseBuffers::default(), NoiseBuffers::default());
    let mut targets = 0;
    let placements = [
        [(-0.70, -0.25, 0.0), (-0.52, 0.02, 0.9), (-0.45, -0.10, 0.0)],
        [(-0.95, -0.40, 0.0), (-0.40, 0.30, 0.3), (-0.80, 0.15, 0.0)],
        [(-0.30, -0.35, 0.0), (-0.90, 0.35, 1.3), (-0.60, -0.45, 0.0)],
    ];
    for (i, p) in placements.iter().enumerate() {
        sim.set_object_pose(can, &standing(p[0].0, p[0].1, 0.115, p[0].2));
        sim.set_object_pose(bx, &standing(p[1].0, p[1].1, 0.10, p[1].2));
        sim.set_object_pose(jar, &standing(p[2].0, p[2].1, 0.055, p[2].2));
        sim.step(50).expect("step");
        let clean = sim.render_depth().expect("render");
        for f in 0..75 {
            let t = i as f64 * 2.5 + f as f64 / 30.0;
            let whole = n.apply_with(&clean, &mut a, &mut ba);
            let part = n.apply_within(&clean, &mut b, &mut bb, &region);
            let dw = whole_det.process(&whole, t, None).expect("frame");
            let dp = part_det.process(&part, t, None).expect("frame");
            assert_eq!(dw, dp, "placement {i}, frame {f}");
            targets += dw.targets.len();
        }
    }
    assert!(targets > 0, "the objects were found");
}
