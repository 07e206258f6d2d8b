//! Rendered depth against MuJoCo ray casts, determinism and the image conventions.

use super::common::*;
use kinect_grasp::math::JointVector;
use rand::Rng;

fn populated_sim() -> kinect_grasp::sim::Sim {
    let mut sim = sim();
    let place =
        [("chips_can", -0.62, -0.26, 0.115), ("cookie_box", -0.70, 0.05, 0.10), ("canned_jar", -0.50, -0.05, 0.055)];
    for (name, x, y, h) in place {
        let i = sim.object_index(name).expect("object");
        let pose = kinect_grasp::math::Pose::from_parts(
            nalgebra::Translation3::new(x, y, 0.53 + h),
            nalgebra::UnitQuaternion::from_euler_angles(0.0, 0.0, 0.5),
        );
        sim.set_object_pose(i, &pose);
    }
    sim.reset_arm(&JointVector::from_column_slice(&[0.3, 0.9, 0.0, 0.9, 0.0, 0.6, 0.0]));
    sim
}

/// Rendered depth against MuJoCo's ray casts of the exact shapes: within 1 mm on everything but
/// the robot (the objects, the table: what the detector reads), within 1 cm on the robot, whose
/// capsules' end caps are drawn with 4 stacks (scenes/table_clearing.xml): inscribed in the
/// sphere, up to 0.076·r = 5 mm inside it, more along a ray that grazes them.
#[test]
fn rendered_depth_equals_ray_casts_within_1mm_off_the_robot() {
    use kinect_grasp::sim::ContactSide;
    let mut sim = populated_sim();
    let depth = sim.render_depth().expect("render");
    let mut rng = rng(5);
    let (mut compared, mut on_robot) = (0, 0);
    let (mut worst, mut worst_robot) = (0.0f64, 0.0f64);
    let mut edge_skips = 0;
    for _ in 0..2000 {
        let u = rng.random_range(0..depth.width);
        let v = rng.random_range(0..depth.height);
        let d = depth.get(u, v) as f64;
        let Some(r) = sim.ray_depth(u as f64, v as f64) else { continue };
        if d <= 0.0 {
            continue;
        }
        // Silhouette pixels: the rasteriser and the ray may see different surfaces; skip pixels
        // whose 3x3 neighbourhood spans a depth jump.
        let mut lo = f64::INFINITY;
        let mut hi = 0.0f64;
        for dv in -1i64..=1 {
            for du in -1i64..=1 {
                let z = depth.get((u as i64 + du).max(0) as usize, (v as i64 + dv).max(0) as usize) as f64;
                lo = lo.min(z);
                hi = hi.max(z);
            }
        }
        if hi - lo > 0.02 {
            edge_skips += 1;
            continue;
        }
        if sim.ray_class(u as f64, v as f64).is_some_and(|c| c.side() == ContactSide::Robot) {
            worst_robot = worst_robot.max((d - r).abs());
            on_robot += 1;
        } else {
            worst = worst.max((d - r).abs());
            compared += 1;
        }
    }
    eprintln!(
        "render vs mj_ray: {compared} pixels off the robot, max |diff| {:.4} mm; {on_robot} on it, max {:.4} mm \
         ({edge_skips} silhouette pixels skipped)",
        worst * 1e3,
        worst_robot * 1e3
    );
    assert!(compared >= 500, "only {compared} pixels compared ({edge_skips} at edges)");
    assert!(on_robot >= 20, "only {on_robot} robot pixels compared");
    assert!(worst < 1e-3, "max |render - ray| = {worst} m over {compared} pixels off the robot");
    assert!(worst_robot < 1e-2, "max |render - ray| = {worst_robot} m over {on_robot} robot pixels");
}

#[test]
fn rendering_the_same_state_twice_is_identical() {
    let mut sim = populated_sim();
    let a = sim.render_depth().expect("render");
    let b = sim.render_depth().expect("render");
    assert_eq!(a, b);
    let c = sim.render_rgb().expect("rgb");
    let d = sim.render_rgb().expect("rgb");
    assert_eq!(c, d);
}

#[test]
fn depth_rows_start_at_the_top_and_are_planar() {
    // The camera looks down at the table with its image top towards the far side: the table
    // top's far edge (larger distance) is at small v. Planar depth: a pixel's depth equals the
    // ray's distance times cos of its angle to the optical axis (checked by the ray test); here
    // the convention of row 0 = top is pinned by comparing with a ray cast at a top and a
    // bottom pixel.
    let mut sim = populated_sim();
    let depth = sim.render_depth().expect("render");
    for (u, v) in [(160usize, 5usize), (160, 234), (10, 120), (310, 120)] {
        let r = sim.ray_depth(u as f64, v as f64).expect("hit");
        assert!((depth.get(u, v) as f64 - r).abs() < 1e-3, "pixel ({u},{v}): {} vs {r}", depth.get(u, v));
    }
}

/// The scene draws cylinders and capsules with 4 stacks, not MuJoCo's 16 (scenes/table_clearing.xml):
/// a cylinder's side and end disks are the same planar facets either way, and only the capsules'
/// end caps (the arm's links) change shape. Over random arm poses above the objects, every pixel
/// whose depth changes by more than 0.1 mm is one the detector never reads: under the robot mask.
#[test]
fn fewer_stacks_change_the_depth_only_under_the_robot_mask() {
    use kinect_grasp::camera::{CameraCalibration, kinect_depth_intrinsics};
    use kinect_grasp::kinematics::HandConfig;
    use kinect_grasp::task::mask::{MaskView, RobotPose, robot_mask};
    let text = std::fs::read_to_string(scene_path()).expect("scene");
    assert!(text.contains(r#"numstacks="4""#), "the scene no longer sets numstacks 4");
    let models = root().join("models");
    let text16 = text
        .replace(r#"numstacks="4""#, r#"numstacks="16""#)
        .replace(r#"file="../models/"#, &format!(r#"file="{}/"#, models.display()));
    let dir = std::env::temp_dir().join(format!("kg-stacks-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path16 = dir.join("table_clearing_16.xml");
    std::fs::write(&path16, text16).expect("write");
    let base = populated_sim();
    let mut sim16 = kinect_grasp::sim::Sim::load(&path16).expect("the 16-stack scene loads");
    for i in 0..base.objects().len() {
        sim16.set_object_pose(i, &base.object_pose_truth(i));
    }
    let mut sims = [base, sim16];
    let arm = arm();
    let calib = CameraCalibration {
        intrinsics: kinect_depth_intrinsics(),
        base_from_camera: sims[0].camera_pose_truth(kinect_grasp::sim::CameraKind::Depth),
        reprojection_rms_px: 0.0,
        views: 0,
    };
    let (lo, hi) = sims[0].arm_limits();
    let mut rng = rng(17);
    let (mut changed_robot, mut outside, mut compared) = (0usize, 0usize, 0usize);
    for _ in 0..30 {
        // reaching over the table: the shoulder turned towards it, the elbow bent
        let mut q = JointVector::from_fn(|i, _| rng.random_range(lo[i]..hi[i]) * 0.5);
        q[0] = rng.random_range(2.6..3.1) * if rng.random_bool(0.5) { 1.0 } else { -1.0 };
        q[1] = rng.random_range(0.1..0.8);
        q[3] = rng.random_range(0.2..1.4);
        let (spread, proximal) = (rng.random_range(0.0..3.0), rng.random_range(0.0..2.0));
        let frames: Vec<_> = sims
            .iter_mut()
            .map(|s| {
                s.reset_arm(&q);
                s.reset_hand(spread, proximal);
                s.forward();
                s.render_depth().expect("depth")
            })
            .collect();
        let hs = sims[0].hand_state();
        let robot =
            RobotPose { arm: &arm, q, hand: HandConfig { spread: hs.spread, proximal: hs.proximal }, extra: &[] };
        let mask = robot_mask(&robot, &MaskView { calib: &calib, dilate_px: 2.0, shadow: None, within: None });
        for (i, (a, b)) in frames[0].data.iter().zip(&frames[1].data).enumerate() {
            compared += 1;
            if (a - b).abs() > 1e-4 {
                if mask.data[i] {
                    changed_robot += 1;
                } else {
                    outside += 1;
                }
            }
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    eprintln!("{compared} pixels: {changed_robot} changed under the robot mask, {outside} outside it");
    assert!(changed_robot > 100, "the caps changed only {changed_robot} pixels: the arm was not in view");
    assert_eq!(outside, 0, "{outside} pixels outside the robot mask changed by more than 0.1 mm");
}

/// Over a whole run of the paper's experiment, every depth frame the detector read (the last frame
/// again while nothing in view moved, or only the window it reads) equals a fresh whole render of
/// the same state, bit for bit (`clean --verify-frames`).
#[test]
fn every_reused_or_windowed_frame_of_a_run_equals_a_fresh_render() {
    let dir = std::env::temp_dir().join(format!("kg-verify-frames-{}", std::process::id()));
    let out = std::process::Command::new(bin())
        .args(["clean", "--seed", "1", "--no-gif", "--json", "--verify-frames", "--out"])
        .arg(&dir)
        .output()
        .expect("runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "exit {:?}: {stdout}{}", out.status, String::from_utf8_lossy(&out.stderr));
    let last: serde_json::Value = serde_json::from_str(stdout.lines().last().unwrap_or_default()).expect("json");
    let p = &last["profile"];
    let frames = p["depth_frames"].as_u64().expect("frames");
    let check = &p["depth_frames_verified"];
    let _ = std::fs::remove_dir_all(&dir);
    eprintln!("{frames} frames, drawn {}, check {check}", p["depth_frames_drawn"]);
    assert!(frames > 1000, "{frames} frames");
    assert_eq!(check["checked"].as_u64(), Some(frames), "every frame checked");
    assert_eq!(check["mismatched"].as_u64(), Some(0), "frames differing from a fresh render: {check}");
    assert!(check["reused"].as_u64().unwrap_or(0) > 20, "hardly any frame reused: {check}");
    assert!(p["depth_frames_drawn"].as_u64().unwrap_or(frames) < frames);
}
