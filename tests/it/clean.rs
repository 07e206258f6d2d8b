//! The product's main job end to end: `kinect-grasp clean` runs the paper's experiment (three
//! objects, Kinect noise, the real detector, planner, controller and MuJoCo) and the scorer
//! finds every object in the bin with no unexpected contact.

use super::common::*;

fn json_of_last_line(out: &std::process::Output) -> serde_json::Value {
    let stdout = String::from_utf8_lossy(&out.stdout);
    let last = stdout.lines().last().unwrap_or_default();
    serde_json::from_str(last).unwrap_or_else(|e| panic!("last line is not JSON ({e}): {stdout}"))
}

#[test]
fn paper_experiment_clears_the_table_into_the_bin() {
    let dir = std::env::temp_dir().join(format!("kg-clean-{}", std::process::id()));
    let out = std::process::Command::new(bin())
        .args(["clean", "--json", "--no-gif", "--seed", "1", "--out"])
        .arg(&dir)
        .output()
        .expect("runs");
    assert!(out.status.success(), "exit {:?}: {}", out.status, String::from_utf8_lossy(&out.stderr));
    let j = json_of_last_line(&out);
    assert_eq!(j["objects"], 3);
    assert_eq!(j["in_bin"], 3, "{j}");
    assert_eq!(j["unexpected_contacts"], 0, "{j}");
    // the goals: detection and tcp errors at most 5 mm
    for key in ["detection_error_m", "tcp_error_grasp_m", "tcp_error_throw_m"] {
        let v = j[key].as_array().unwrap_or_else(|| panic!("{key} is an array"));
        assert_eq!(v.len(), 3, "{key}");
        for e in v {
            let e = e.as_f64().unwrap_or(f64::NAN);
            assert!(e <= 0.005, "{key} {e} m");
        }
    }
    for f in ["events.jsonl", "trajectory.csv", "tcp_paths.png", "joints_grasp.png", "joints_throw.png"] {
        let p = dir.join(f);
        assert!(std::fs::metadata(&p).map(|m| m.len() > 0).unwrap_or(false), "{} written", p.display());
    }
    let _ = std::fs::remove_dir_all(&dir);
}
