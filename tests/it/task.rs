//! Pieces of the closed loop on the real simulator: scenario objects, the person who brings
//! them, the robot mask the detector uses.

use super::common::*;
use kinect_grasp::camera::{CameraCalibration, kinect_depth_intrinsics};
use kinect_grasp::kinematics::HandConfig;
use kinect_grasp::math::JointVector;
use kinect_grasp::math::ObjectShape;
use kinect_grasp::sim::{ContactSide, ObjectBody, Sim};
use kinect_grasp::task::ScenarioFile;
use kinect_grasp::task::mask::{MaskView, RobotPose, robot_mask};
use kinect_grasp::task::person::{Delivery, Person};

#[test]
fn scenario_objects_of_any_shape_are_built_and_set_down_by_the_person() {
    let bodies = vec![ObjectBody {
        name: "tea_tin".into(),
        shape: ObjectShape::Cylinder { radius: 0.04, height: 0.16 },
        mass: 0.3,
        friction: 0.8,
        rgba: [0.2, 0.6, 0.3, 1.0],
    }];
    let mut sim = Sim::load_with_objects(scene_path(), &bodies).expect("builds");
    let i = sim.object_index("tea_tin").expect("exists");
    let target = kinect_grasp::task::scenario::table_pose(&bodies[0].shape, -0.6, -0.1, 0.0);
    let mut person = Person::new(vec![Delivery { object: i, pose: target, height: 0.16, start: 0.2 }]);
    while sim.time() < Person::duration() + 0.5 {
        let t = sim.time();
        person.update(&mut sim, t);
        sim.step(1).expect("stable");
    }
    let p = sim.object_pose_truth(i).translation.vector;
    assert!((p - target.translation.vector).norm() < 0.005, "set down at {p:?}");
    assert!(sim.object_speed(i) < 1e-3);
}

#[test]
fn robot_mask_covers_every_robot_pixel() {
    let arm = arm();
    let mut sim = sim();
    let q = JointVector::from_column_slice(&[-0.4, 0.9, 0.3, 1.1, -0.2, 0.8, 0.5]);
    sim.reset_arm(&q);
    sim.reset_hand(0.0, 0.3);
    // test-only calibration from the simulator's camera (the pipeline reads the calibrated file)
    let calib = CameraCalibration {
        intrinsics: kinect_depth_intrinsics(),
        base_from_camera: sim.camera_pose_truth(kinect_grasp::sim::CameraKind::Depth),
        reprojection_rms_px: 0.0,
        views: 0,
    };
    let hs = sim.hand_state();
    let robot = RobotPose {
        arm: &arm,
        q: sim.arm_q(),
        hand: HandConfig { spread: hs.spread, proximal: hs.proximal },
        extra: &[],
    };
    let mask = robot_mask(&robot, &MaskView { calib: &calib, dilate_px: 2.0, shadow: None, within: None });
    let (mut robot, mut covered, mut world, mut over) = (0, 0, 0, 0);
    for v in 0..240 {
        for u in 0..320 {
            let masked = mask.data[v * 320 + u];
            match sim.ray_class(u as f64, v as f64) {
                Some(c) if c.side() == ContactSide::Robot => {
                    robot += 1;
                    covered += masked as usize;
                }
                _ => {
                    world += 1;
                    over += masked as usize;
                }
            }
        }
    }
    assert!(robot > 500, "the arm is in view ({robot} px)");
    assert_eq!(covered, robot, "{} robot pixels not masked", robot - covered);
    assert!(
        (over as f64) < 0.5 * robot as f64,
        "mask spills over {over} of {world} world pixels for {robot} robot pixels"
    );
}

#[test]
fn paper_scenario_places_every_object() {
    let scn = ScenarioFile::paper_experiment(1).resolve();
    assert!(scn.objects.iter().all(|o| o.skip_reason.is_none()));
}

/// An object set down in the arm's path while it reaches for another: the reach stops before
/// it touches it and is planned again, and both objects end in the bin with no unexpected
/// contact (tests/scenes/object_in_the_path.toml).
#[test]
fn an_object_set_down_in_the_arms_path_stops_the_reach_before_contact_and_both_are_cleared() {
    let dir = std::env::temp_dir().join(format!("kg-in-path-{}", std::process::id()));
    let scenario = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/scenes/object_in_the_path.toml");
    let out = std::process::Command::new(bin())
        .args(["clean", "--json", "--no-gif", "--scenario"])
        .arg(&scenario)
        .arg("--out")
        .arg(&dir)
        .output()
        .expect("runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "exit {:?}: {stdout}{}", out.status, String::from_utf8_lossy(&out.stderr));
    let events = std::fs::read_to_string(dir.join("events.jsonl")).expect("events.jsonl");
    let events: Vec<serde_json::Value> = events.lines().filter_map(|l| serde_json::from_str(l).ok()).collect();
    let what = |e: &serde_json::Value| e["what"].as_str().unwrap_or_default().to_string();
    let t_of = |e: &serde_json::Value| e["t"].as_f64().unwrap_or(f64::NAN);
    // the first reach stops for the box before the hand gets to the can
    let stop = events.iter().find(|e| what(e).contains("stopping to plan again")).expect("the reach stops");
    let first_close = events.iter().find(|e| what(e).contains("closing")).expect("a grasp");
    assert!(
        t_of(stop) < t_of(first_close),
        "stopped at {} s, before the first grasp at {} s",
        t_of(stop),
        t_of(first_close)
    );
    let j: serde_json::Value = serde_json::from_str(stdout.lines().last().unwrap_or_default()).expect("json");
    assert_eq!((j["objects"].as_u64(), j["in_bin"].as_u64()), (Some(2), Some(2)), "{j}");
    assert_eq!(j["unexpected_contacts"], 0, "nothing touched that was not meant to be: {j}");
    let _ = std::fs::remove_dir_all(&dir);
}
