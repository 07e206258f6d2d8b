//! The planner's collision world against the simulator, and the `plan` command's contract.
//!
//! - The workcell file (the planner's only source of static obstacles) matches the MJCF geom of
//!   the same name: type, size and pose; and every static geom of the table, bin, floor and
//!   pedestal is in it.
//! - The collision checker agrees with MuJoCo's own contacts between the robot and the static
//!   cell at random configurations (3 mm guard band either way).
//! - `plan`: malformed vectors exit 2; NaN targets, targets out of reach and targets inside an
//!   obstacle are Unreachable with a reason (exit 1) within the budget.

use super::common::*;
use kinect_grasp::collision::{CheckConfig, CollisionWorld, DEFAULT_WORKCELL, load_workcell};
use kinect_grasp::kinematics::{HandConfig, ShapeKind};
use kinect_grasp::sim::{ContactSide, GeomClass, GeomKind};
use std::time::Instant;

#[test]
fn workcell_file_matches_the_simulators_geoms() {
    let sim = sim();
    let geoms = sim.geoms();
    let cell = load_workcell(root().join(DEFAULT_WORKCELL)).expect("workcell");
    for o in &cell {
        let g = geoms.iter().find(|g| g.name == o.name).unwrap_or_else(|| panic!("no geom named {}", o.name));
        let t = o.pose.translation.vector;
        match (o.kind, g.kind) {
            (ShapeKind::Box { half }, GeomKind::Box) => {
                for i in 0..3 {
                    assert!((half[i] - g.size[i]).abs() < 1e-9, "{}: half {i}: {} vs {}", o.name, half[i], g.size[i]);
                }
                assert!((t - g.pose.translation.vector).norm() < 1e-9, "{}: centre", o.name);
                assert!(o.pose.rotation.angle_to(&g.pose.rotation) < 1e-9, "{}: rotation", o.name);
            }
            (ShapeKind::Cylinder { radius, half_length }, GeomKind::Cylinder) => {
                assert!((radius - g.size[0]).abs() < 1e-9 && (half_length - g.size[1]).abs() < 1e-9, "{}", o.name);
                assert!((t - g.pose.translation.vector).norm() < 1e-9, "{}: centre", o.name);
                let za = o.pose.rotation * nalgebra::Vector3::z();
                let zb = g.pose.rotation * nalgebra::Vector3::z();
                assert!((za - zb).norm() < 1e-9, "{}: axis", o.name);
            }
            // the floor plane: the slab's top face is the plane and it covers the plane's patch
            (ShapeKind::Box { half }, GeomKind::Plane) => {
                let top = t.z + half[2];
                assert!((top - g.pose.translation.vector.z).abs() < 1e-9, "floor top {top}");
                assert!(half[0] >= g.size[0] && half[1] >= g.size[1]);
                assert!((g.pose.rotation * nalgebra::Vector3::z() - nalgebra::Vector3::z()).norm() < 1e-12);
            }
            (a, b) => panic!("{}: workcell {a:?} vs geom {b:?}", o.name),
        }
    }
    // nothing static is missing
    for g in &geoms {
        let static_part =
            g.name.starts_with("table_") || g.name.starts_with("bin_") || g.name == "floor" || g.name == "pedestal";
        if static_part {
            assert!(cell.iter().any(|o| o.name == g.name), "geom {} is not in the workcell file", g.name);
        }
    }
}

#[test]
fn collision_checker_agrees_with_mujoco_contacts() {
    let mut sim = sim();
    let arm = arm();
    let cell = load_workcell(root().join(DEFAULT_WORKCELL)).expect("workcell");
    let world = CollisionWorld::new(&arm, &cell).expect("world");
    let hand = HandConfig::open();
    sim.reset_hand(hand.spread, hand.proximal[0]);
    let mut rng = rng(17);
    let (mut both, mut neither, mut checked) = (0, 0, 0);
    for _ in 0..600 {
        let q = random_q(&arm, &mut rng);
        sim.reset_arm(&q);
        sim.reset_hand(hand.spread, hand.proximal[0]);
        let penetrating = sim.contacts().into_iter().filter(|c| {
            let robot_world = (c.a.side() == ContactSide::Robot) != (c.b.side() == ContactSide::Robot);
            let statics = [c.a, c.b]
                .iter()
                .any(|k| matches!(k, GeomClass::Table | GeomClass::Bin | GeomClass::Floor | GeomClass::Pedestal));
            let mount = [&c.geom_a, &c.geom_b].iter().any(|n| n.as_str() == "pedestal")
                && [&c.geom_a, &c.geom_b].iter().any(|n| n.starts_with("arm_base") || n.as_str() == "arm_1_link");
            robot_world && statics && !mount
        });
        let deepest = penetrating.map(|c| c.dist).fold(f64::INFINITY, f64::min);
        let ours_touch = world.check(&q, &CheckConfig::new(hand).with_margin(0.0));
        let ours_clear = world.check(&q, &CheckConfig::new(hand).with_margin(0.003));
        // self-collisions are ours only (MuJoCo's model may not check them): judge robot-world
        let world_pair = |c: &kinect_grasp::collision::Collision| cell.iter().any(|o| o.name == c.b.as_ref());
        if deepest < -0.003 {
            checked += 1;
            assert!(ours_touch.as_ref().is_some(), "MuJoCo penetration {deepest:.4} m at {q:?}, we see none");
        }
        if ours_clear.is_none() {
            checked += 1;
            assert!(
                deepest >= -1e-9 || deepest == f64::INFINITY,
                "we clear 3 mm but MuJoCo penetrates {deepest} at {q:?}"
            );
        }
        if deepest < -0.003 && ours_touch.as_ref().is_some_and(world_pair) {
            both += 1;
        }
        if deepest == f64::INFINITY && ours_clear.is_none() {
            neither += 1;
        }
    }
    assert!(both > 20 && neither > 20 && checked > 100, "both {both} neither {neither} checked {checked}");
}

fn plan_cmd(args: &[&str]) -> (Option<i32>, String, f64) {
    let t = Instant::now();
    let out = std::process::Command::new(bin()).arg("plan").args(args).output().expect("runs");
    let s = String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
    (out.status.code(), s, t.elapsed().as_secs_f64())
}

#[test]
fn plan_rejects_malformed_vectors_with_exit_2() {
    for args in [
        vec!["--to", "1,2"],
        vec!["--to", "a,b,c"],
        vec!["--to", "-0.5,0,0.6", "--from", "0,0,0"],
        vec!["--to", "-0.5,0,0.6", "--approach", "0,0,0"],
        vec!["--to", "-0.5,0,0.6", "--obstacle", "cone:1,2,3"],
    ] {
        let (code, out, _) = plan_cmd(&args);
        assert_eq!(code, Some(2), "{args:?}: {out}");
        assert!(!out.contains("panicked"), "{out}");
    }
}

#[test]
fn plan_reports_unreachable_targets_with_a_reason_and_exit_1() {
    for (to, reason) in
        [("nan,0,0.6", "invalid_input"), ("2.0,2.0,2.0", "outside_workspace"), ("-0.65,-0.1,0.52", "inside_obstacle")]
    {
        let (code, out, secs) = plan_cmd(&["--to", to, "--json", "--out", "/tmp/kg-test-plan/path.csv"]);
        assert_eq!(code, Some(1), "{to}: {out}");
        let j: serde_json::Value = serde_json::from_str(out.lines().next().unwrap_or("")).expect("one JSON object");
        assert_eq!(j["found"], false);
        assert_eq!(j["reason"], reason, "{out}");
        assert!(j["time_ms"].as_f64().is_some());
        assert!(secs < 5.0, "{to} took {secs} s");
    }
}

/// `bench plan --deterministic` plans with the closed loop's parameters (no wall-clock budget):
/// two runs give the same counts and path ratios, whatever the machine's load.
#[test]
fn bench_plan_deterministic_repeats_its_counts_and_paths() {
    let once = || {
        let out = std::process::Command::new(bin())
            .args(["bench", "plan", "--n", "24", "--deterministic", "--json"])
            .output()
            .expect("runs");
        let text = String::from_utf8_lossy(&out.stdout).into_owned();
        let v: serde_json::Value = serde_json::from_str(text.trim().lines().last().unwrap_or("")).expect("JSON");
        let mut kept = Vec::new();
        for planner in ["workspace", "joint"] {
            for (phase, t) in [("grasp", &v[planner]), ("throw", &v[planner]["throw"])] {
                for key in ["feasible", "found", "recheck_collision_free", "path_ratio_median", "path_ratio_p95"] {
                    assert!(t[key].is_number(), "{planner} {phase} {key} missing: {text}");
                    kept.push(format!("{planner} {phase} {key} {}", t[key]));
                }
            }
        }
        kept
    };
    let a = once();
    assert!(a.iter().any(|l| l.starts_with("workspace grasp found") && !l.ends_with(" 0")), "{a:?}");
    assert_eq!(a, once());
}

/// `map`: a coarse map of the chips can prints its share and writes every placement, a map
/// image and the served region (which reads back); bad arguments exit 2 and name the argument.
#[test]
fn map_writes_the_served_share_placements_and_a_region_that_reads_back() {
    let dir = std::env::temp_dir().join(format!("kg_map_{}", std::process::id()));
    let region = dir.join("region.toml");
    let out = std::process::Command::new(bin())
        .args(["map", "--step", "0.1", "--objects", "chips_can", "--out"])
        .arg(&dir)
        .arg("--write-region")
        .arg(&region)
        .output()
        .expect("runs");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}\n{}", String::from_utf8_lossy(&out.stderr));
    assert!(text.contains("chips_can") && text.contains("served region"), "{text}");
    let lines = std::fs::read_to_string(dir.join("map.json")).expect("map.json");
    assert_eq!(lines.lines().count(), 48, "one line per cell of the 6 x 8 grid");
    assert!(lines.lines().any(|l| l.contains("\"served\":true")), "something is served");
    assert!(dir.join("chips_can.png").exists() && dir.join("region.png").exists());
    let r = kinect_grasp::task::served::ServedRegion::load(&region).expect("reads back");
    assert_eq!((r.nx, r.ny), (6, 8));
    assert!(r.area() > 0.0);
    for (args, field) in [
        (vec!["map", "--step", "0"], "--step"),
        (vec!["map", "--objects", "teapot"], "teapot"),
        (vec!["map", "--yaws-deg", "a,b"], "--yaws-deg"),
    ] {
        let out = std::process::Command::new(bin()).args(&args).output().expect("runs");
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        assert!(String::from_utf8_lossy(&out.stderr).contains(field), "{args:?}");
    }
    std::fs::remove_dir_all(&dir).ok();
}
