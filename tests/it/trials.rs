//! The CI regression gate: a fixed-seed batch of headless grasp trials (real MuJoCo, renderer,
//! Kinect noise, detector, planner and controller) compared trial by trial with the baseline
//! batch committed in `tests/baseline/` (`kinect-grasp compare`): it must not be significantly
//! worse, nor fall more than 5 points below the success rate measured over 500 trials, and a
//! failure prints the trials that changed and their replay commands. The same seeds must give
//! the same outcomes whatever the number of workers, and the batch's header must keep another
//! batch out of its file.

use super::common::*;
use std::path::{Path, PathBuf};

/// Success rate of `kinect-grasp trials --n 500 --seed 1 --jobs 2` at commit cf7f25d (throws
/// tried at up to 16 orientations): 496/500 = 0.992 (Wilson 95 %: 0.980..0.997), the same 4
/// failures; 20 trials changed a throw's path (a workspace throw whose first 4 attempts had
/// failed, which the joint planner used to plan, now planned by a later attempt), all 20 still
/// successes. At f7cd8e3 (noise and robot mask computed only where the detector reads) it was
/// 496/500, all 500 outcome lines the same as at 0499278 (eq. 5 against two frames,
/// 496/500), the same 4 failures as at 9971c2d (496/500; at 487dbac it was 494/500 = 0.988, at
/// 3be2779 493/500 = 0.986, at 668756d 492/500 = 0.984, at 1d455a5 491/500 = 0.982, at e4b14ba
/// 489/500 = 0.978, at 13a89f0 461/500 = 0.922). The gate's own 30 trials (that batch's first
/// 30) scored 30/30 at f7cd8e3 and at cf7f25d; the floor is 0.942, i.e. 29 of 30 (28 of 30 is
/// 0.933). At 41a749a (the depth window, reused frames, sleeping objects) it was 491/500 =
/// 0.982 (Wilson 95 %: 0.966..0.991; 4 trials worse and 2 better than 7c37188, McNemar p =
/// 0.69), the gate's 30 trials unchanged; the floor is now 0.932, i.e. 28 of 30. Since the
/// served region (scenes/served_region.toml, 55% of the table top instead of the 17% rectangle)
/// the draws are new: 490/500 = 0.980 (Wilson 95 %: 0.964..0.989), the gate's 30 all successes
/// (its baseline written again from them); the floor is 0.930, i.e. 28 of 30. At ecc367c (the
/// carried object checked where it slides in the hand, the lift zone's check by configuration,
/// regions watched past the hold, escapes away from a neighbour) 492/500 = 0.984 (Wilson 95 %:
/// 0.969..0.992; no trial worse than at 822a303, 2 better), the gate's 30 all successes; the
/// floor is 0.934, i.e. 29 of 30.
const RATE_500: f64 = 0.984;
/// Trials in the gate and its batch seed.
const N: usize = 30;
const SEED: &str = "1";
/// The gate's baseline batch, written by
/// `kinect-grasp trials --n 30 --seed 1 --jobs 2 --out tests/baseline/trials_seed1_n30.jsonl`
/// from the repository's root; written again when a change is meant to change outcomes.
const BASELINE: &str = "tests/baseline/trials_seed1_n30.jsonl";

fn kg(args: &[&str]) -> std::process::Output {
    std::process::Command::new(bin()).args(args).current_dir(root()).output().expect("runs")
}

fn text(o: &std::process::Output) -> String {
    format!("exit {:?}\n{}\n{}", o.status, String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr))
}

fn run_batch(out: &Path, n: usize, jobs: usize) -> Vec<serde_json::Value> {
    let o = kg(&["trials", "--n", &n.to_string(), "--seed", SEED, "--jobs", &jobs.to_string(), "--out", &s(out)]);
    assert!(o.status.success(), "{}", text(&o));
    trial_lines(out)
}

fn s(p: &Path) -> String {
    p.display().to_string()
}

/// The trial records of a results file (its header line left out), by index.
pub(super) fn trial_lines(path: &Path) -> Vec<serde_json::Value> {
    let text = std::fs::read_to_string(path).expect("results written");
    let mut lines: Vec<serde_json::Value> =
        text.lines().map(|l| serde_json::from_str(l).expect("every line is JSON")).collect();
    let header = lines.remove(0);
    assert_eq!(header["kinect_grasp_batch"], 1, "the first line is the batch header");
    assert!(lines.iter().all(|l| l["trial"].is_u64()));
    lines.sort_by_key(|l| l["trial"].as_u64());
    lines
}

/// An outcome line without what depends on the machine's speed (wall times, planning times).
pub(super) fn outcome(line: &serde_json::Value) -> serde_json::Value {
    let mut l = line.clone();
    if let Some(m) = l.as_object_mut() {
        for k in ["wall_time_s", "profile", "started_unix_s", "finished_unix_s"] {
            m.remove(k);
        }
        if let Some(objs) = m.get_mut("objects").and_then(|o| o.as_array_mut()) {
            for o in objs {
                if let Some(o) = o.as_object_mut() {
                    o.remove("planning_ms");
                }
            }
        }
    }
    l
}

/// `compare BASE NEW --fail-if-worse`: its output and compare.json.
fn compare(base: &Path, new: &Path, out: &Path) -> (std::process::Output, serde_json::Value) {
    let o = kg(&["compare", &s(base), &s(new), "--fail-if-worse", "--out", &s(out)]);
    let json = std::fs::read_to_string(out.join("compare.json")).unwrap_or_default();
    (o, serde_json::from_str(&json).unwrap_or_default())
}

#[test]
fn fixed_seed_trials_are_not_worse_than_the_committed_baseline_and_are_deterministic() {
    let dir = std::env::temp_dir().join(format!("kg-trials-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let a_path = dir.join("a.jsonl");
    let a = run_batch(&a_path, N, 2);
    assert_eq!(a.len(), N, "one line per trial");
    let (o, c) = compare(&root().join(BASELINE), &a_path, &dir.join("gate"));
    let report = text(&o);
    println!("{report}");
    assert_eq!(c["design"], "paired", "the baseline's trials are this batch's: {report}");
    assert!(o.status.success(), "significantly worse than the baseline {BASELINE}:\n{report}");
    let successes = c["new"]["successes"].as_u64().unwrap_or(0) as usize;
    let rate = successes as f64 / N as f64;
    assert!(
        rate >= RATE_500 - 0.05,
        "success {successes}/{N} = {rate:.3} is more than 5 points below the 500-trial rate {RATE_500}:\n{report}"
    );
    // every planned motion of an object (its reach, its throw) names the tree that found it
    let mut by: std::collections::BTreeMap<String, usize> = Default::default();
    for o in a.iter().flat_map(|l| l["objects"].as_array().cloned().unwrap_or_default()) {
        let planners = o["planners"].as_array().cloned().unwrap_or_default();
        assert_eq!(planners.len(), o["planning_ms"].as_array().map_or(0, |p| p.len()), "one planner a plan: {o}");
        if o["in_bin"] == true {
            assert!(planners.len() >= 2, "a reach and a throw: {o}");
            // the grasp held it through the lift and the carry: over 80 carried objects of 40
            // default trials (seed 21) it moved 0.75 mm in the hand at the median, 4.3 mm at most
            let slip = o["carry_slip_m"].as_f64().expect("a carried object's slip is recorded");
            assert!((0.0..0.010).contains(&slip), "moved {slip} m in the hand: {o}");
            // closing and lifting move it more (12-25 mm for the cylinders, 32.5 mm at most
            // over 40 default trials at seed 77): the planner allows for 35 mm of slide
            let shift = o["lift_shift_m"].as_f64().expect("the shift at the lift is recorded");
            assert!((0.0..0.050).contains(&shift), "moved {shift} m in the hand at the lift: {o}");
        }
        for k in planners {
            let k = k.as_str().unwrap_or_default().to_string();
            assert!(k == "workspace" || k == "joint", "{k}");
            *by.entry(k).or_default() += 1;
        }
    }
    println!("motions by planner: {by:?}");
    assert!(by.get("workspace").copied().unwrap_or(0) > 0, "the workspace tree planned nothing: {by:?}");
    // the same seeds again on one worker: identical outcome lines
    let k = 5;
    let b_path = dir.join("b.jsonl");
    let b = run_batch(&b_path, k, 1);
    for (x, y) in a.iter().take(k).zip(&b) {
        assert_eq!(outcome(x), outcome(y), "trial {} differs between --jobs 2 and --jobs 1", x["trial"]);
    }
    // a batch compared with itself: no discordant pair, p = 1
    let (o, c) = compare(&a_path, &a_path, &dir.join("self"));
    assert!(
        o.status.success() && c["p_two_sided"] == 1.0 && c["changed"].as_array().is_some_and(|v| v.is_empty()),
        "{}",
        text(&o)
    );
    batch_identity_is_kept(&dir, &a_path);
    let _ = std::fs::remove_dir_all(&dir);
}

/// Success rate of `kinect-grasp trials --n 200 --seed 1 --jobs 2 --spec scenes/stress.toml`
/// with the served region and the re-plan fix for regions within the margin: 164/200 = 0.820
/// (Wilson 95 %: 0.761..0.867). Measured over 200 trials, not 500: a stress trial takes about
/// three times a default one. The gate's 30 stress trials are that batch's first 30 (26 of them
/// succeeded); the floor is 0.770, i.e. 24 of 30. At ecc367c: 166/200 = 0.830 (Wilson 95 %:
/// 0.772..0.876), 25 of the first 30; the floor is 0.780, i.e. 24 of 30.
const STRESS_RATE: f64 = 0.830;
/// Trials the stress rate was measured over.
const STRESS_N: usize = 200;

/// The stress distribution (scenes/stress.toml: the paper's and YCB objects at any yaw, 1-5 a
/// trial, short gaps) in the gate: 30 trials at seed 1 within 5 points of the rate measured over
/// the whole batch, and the candidate grasps at work (some object taken by a face other than the
/// paper's).
#[test]
fn stress_trials_stay_within_five_points_of_their_measured_rate() {
    let dir = std::env::temp_dir().join(format!("kg-stress-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let out = dir.join("stress.jsonl");
    let o =
        kg(&["trials", "--n", "30", "--seed", SEED, "--jobs", "2", "--spec", "scenes/stress.toml", "--out", &s(&out)]);
    let report = text(&o);
    println!("{report}");
    let lines = trial_lines(&out);
    assert_eq!(lines.len(), 30, "one line per trial: {report}");
    let successes = lines.iter().filter(|l| l["success"] == true).count();
    let rate = successes as f64 / 30.0;
    assert!(
        rate >= STRESS_RATE - 0.05,
        "stress success {successes}/30 = {rate:.3} is more than 5 points below its {STRESS_N}-trial rate {STRESS_RATE}:\n{report}"
    );
    let faces: std::collections::BTreeSet<String> = lines
        .iter()
        .flat_map(|l| l["objects"].as_array().cloned().unwrap_or_default())
        .flat_map(|o| o["grasps"].as_array().cloned().unwrap_or_default())
        .filter_map(|g| g["face"].as_str().map(String::from))
        .collect();
    assert!(faces.iter().any(|f| f == "long" || f == "far_end"), "only the paper's faces taken: {faces:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// The batch header at work, on the gate's file `a` (seed 1, 30 trials): resuming it as
/// another batch exits 2 naming the seed; `report` refuses shards of different specs; a file
/// cut mid-line resumes to every trial exactly once (one trial run again).
fn batch_identity_is_kept(dir: &Path, a: &Path) {
    let before = std::fs::read_to_string(a).expect("results");
    let o = kg(&["trials", "--n", "30", "--seed", "2", "--resume", "--out", &s(a)]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(String::from_utf8_lossy(&o.stderr).contains("seed differs (the file's 1, this run's 2)"), "{}", text(&o));
    assert_eq!(std::fs::read_to_string(a).expect("results"), before, "the file is left alone");
    // two shards whose headers name different specs
    let mut lines: Vec<String> = before.lines().map(String::from).collect();
    let mut header: serde_json::Value = serde_json::from_str(&lines[0]).expect("header");
    let shard = |i: u64, spec: &str, header: &mut serde_json::Value| -> PathBuf {
        header["shard"] = serde_json::json!([i, 2]);
        header["spec_sha256"] = serde_json::Value::from(spec.repeat(64));
        let trial = |l: &str| serde_json::from_str::<serde_json::Value>(l).ok().and_then(|v| v["trial"].as_u64());
        let body: Vec<&String> = lines[1..].iter().filter(|l| trial(l).is_some_and(|t| t % 2 == i)).collect();
        let p = dir.join(format!("shard{i}.jsonl"));
        let text: String =
            std::iter::once(header.to_string()).chain(body.into_iter().cloned()).map(|l| l + "\n").collect();
        std::fs::write(&p, text).expect("write");
        p
    };
    let (s0, s1) = (shard(0, "a", &mut header), shard(1, "b", &mut header));
    let o = kg(&["report", &s(&s0), &s(&s1), "--out", &s(&dir.join("report"))]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(String::from_utf8_lossy(&o.stderr).contains("spec differs"), "{}", text(&o));
    // killed while writing its last trial's line: 29 trials and half a line
    let torn = lines[30].len() / 2;
    lines[30].truncate(torn);
    let cut: String = lines[..30].iter().map(|l| format!("{l}\n")).collect::<String>() + &lines[30];
    std::fs::write(a, cut).expect("write");
    let o = kg(&["trials", "--n", "30", "--seed", SEED, "--jobs", "2", "--resume", "--out", &s(a)]);
    assert!(o.status.success(), "{}", text(&o));
    let after = trial_lines(a);
    let idx: Vec<u64> = after.iter().filter_map(|l| l["trial"].as_u64()).collect();
    assert_eq!(idx, (0..30).collect::<Vec<u64>>(), "every trial exactly once");
}

/// A grasp whose lift cannot be planned is let go and tried once more from a re-detection, as
/// a grasp that did not hold. In trial 337563711021718535 (batch seed 1, trial 81) the hand
/// closes on a box at the table's far corner, where the planned grasp leaves the base joint
/// 0.04 rad from its stop and no straight lift exists; the box is let go, seen again, taken with
/// a pre-shaped hand and thrown. Until the retry, this trial failed with "no lift path". (On
/// another CPU the rendered frames may differ in their last bits and the trial take another
/// course; then it must still succeed, and any failed lift must still be retried. Since the
/// closing fingers are checked against objects seen after the grasp was planned, this trial's
/// first reach is stopped for the box set down beside the jar and re-planned, and it succeeds
/// without a failed lift.)
#[test]
fn a_grasp_that_cannot_be_lifted_is_retried_from_a_re_detection() {
    let o = std::process::Command::new(bin())
        .args(["trials", "--replay", "337563711021718535", "--events"])
        .output()
        .expect("runs");
    let out = String::from_utf8_lossy(&o.stdout);
    let record: serde_json::Value =
        serde_json::from_str(out.lines().find(|l| l.starts_with('{')).expect("the trial's record")).expect("JSON");
    assert_eq!(record["success"], true, "{out}");
    assert!(o.status.success(), "exit {:?}", o.status);
    let lift_failed: Vec<&str> = out.lines().filter(|l| l.contains("no lift path")).collect();
    assert!(
        lift_failed.iter().all(|l| l.contains("will retry from a re-detection")),
        "a failed lift must be retried: {lift_failed:?}"
    );
    println!("failed lifts in the trial: {}", lift_failed.len());
}

/// The worker processes (`trials --worker`) that `parent` started.
fn workers_of(parent: u32) -> Vec<u32> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir("/proc").into_iter().flatten().flatten() {
        let Ok(pid) = entry.file_name().to_string_lossy().parse::<u32>() else { continue };
        let stat = std::fs::read_to_string(entry.path().join("stat")).unwrap_or_default();
        // fields after the command name in parentheses: state, ppid, ...
        let ppid = stat.rsplit_once(')').and_then(|(_, rest)| rest.split_whitespace().nth(1)?.parse::<u32>().ok());
        let cmd = std::fs::read(entry.path().join("cmdline")).unwrap_or_default();
        if ppid == Some(parent) && String::from_utf8_lossy(&cmd).contains("--worker") {
            out.push(pid);
        }
    }
    out
}

/// A worker process killed by a signal in the middle of a trial (what a crash inside MuJoCo or
/// the GL driver looks like) costs that trial only: it is recorded as a crash with its seed and
/// the reason, a new worker takes the next trials, and every trial is in the file once.
#[test]
fn a_worker_killed_mid_trial_is_recorded_and_the_batch_goes_on() {
    let dir = std::env::temp_dir().join(format!("kg-worker-kill-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let out = dir.join("r.jsonl");
    let mut batch = std::process::Command::new(bin())
        .args(["trials", "--n", "4", "--seed", SEED, "--jobs", "2", "--out"])
        .arg(&out)
        .stdout(std::process::Stdio::null())
        .spawn()
        .expect("starts");
    let t0 = std::time::Instant::now();
    let mut workers = Vec::new();
    while workers.len() < 2 && t0.elapsed().as_secs() < 30 {
        std::thread::sleep(std::time::Duration::from_millis(100));
        workers = workers_of(batch.id());
    }
    assert_eq!(workers.len(), 2, "two worker processes");
    // well inside the first trials (each takes seconds)
    std::thread::sleep(std::time::Duration::from_millis(1500));
    // SAFETY: kill has no memory preconditions; the pid is a live child of the batch
    let killed = unsafe { libc::kill(workers[0] as libc::pid_t, libc::SIGKILL) };
    assert_eq!(killed, 0, "kill");
    let status = batch.wait().expect("batch ends");
    assert!(status.success(), "exit {status:?}");
    let text = std::fs::read_to_string(&out).expect("results");
    let lines = trial_lines(&out);
    let mut idx: Vec<u64> = lines.iter().filter_map(|l| l["trial"].as_u64()).collect();
    idx.sort();
    assert_eq!(idx, vec![0, 1, 2, 3], "every trial once");
    let crashed: Vec<&serde_json::Value> = lines.iter().filter(|l| l["failure_stage"] == "crash").collect();
    assert_eq!(crashed.len(), 1, "{text}");
    let why = crashed[0]["error"].as_str().unwrap_or_default();
    assert!(why.contains("worker process") && why.contains("signal"), "{why}");
    assert!(crashed[0]["seed"].as_u64().is_some());
    // the other three ran to their own outcomes
    assert!(
        lines.iter().filter(|l| l["failure_stage"] != "crash").all(|l| l["sim_time_s"].as_f64() > Some(0.0)),
        "{text}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// A scheduler's cancel or pre-emption (Slurm's scancel) sends SIGTERM to every process of the
/// job. A worker that died of it before its batch did had its trial in flight recorded as a
/// crash, which `--resume` then kept: the batch lost that trial's real outcome. Workers leave
/// these signals to the batch, so here, with the workers signalled well before the batch, the
/// file holds no crash, the workers end with the batch, and the resumed file has every trial once.
#[test]
fn a_batch_stopped_by_sigterm_records_no_crash_and_resumes_every_trial() {
    let dir = std::env::temp_dir().join(format!("kg-sigterm-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let out = dir.join("r.jsonl");
    let args = ["trials", "--n", "4", "--seed", SEED, "--jobs", "2", "--resume", "--out"];
    let mut batch = std::process::Command::new(bin())
        .args(args)
        .arg(&out)
        .stdout(std::process::Stdio::null())
        .spawn()
        .expect("starts");
    let t0 = std::time::Instant::now();
    let mut workers = Vec::new();
    while workers.len() < 2 && t0.elapsed().as_secs() < 30 {
        std::thread::sleep(std::time::Duration::from_millis(100));
        workers = workers_of(batch.id());
    }
    assert_eq!(workers.len(), 2, "two worker processes");
    std::thread::sleep(std::time::Duration::from_millis(1500));
    let term = |pid: u32| {
        // SAFETY: kill has no memory preconditions; the pid is the batch's or one of its workers
        assert_eq!(unsafe { libc::kill(pid as libc::pid_t, libc::SIGTERM) }, 0, "kill {pid}");
    };
    for &w in &workers {
        term(w);
    }
    std::thread::sleep(std::time::Duration::from_millis(500));
    term(batch.id());
    let status = batch.wait().expect("batch ends");
    assert!(!status.success(), "the batch was stopped: {status:?}");
    // a process that has ended may stay a zombie until it is reaped
    let alive = |pid: &u32| {
        let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
        stat.rsplit_once(')').is_some_and(|(_, rest)| rest.split_whitespace().next() != Some("Z"))
    };
    let t1 = std::time::Instant::now();
    while workers.iter().any(alive) && t1.elapsed().as_secs() < 10 {
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    assert!(!workers.iter().any(alive), "the workers end with their batch");
    let crashes = |lines: &[serde_json::Value]| lines.iter().filter(|l| l["failure_stage"] == "crash").count();
    let stopped = if out.exists() { trial_lines(&out) } else { Vec::new() };
    assert_eq!(crashes(&stopped), 0, "a stopped batch records no crash: {stopped:?}");
    let o = kg(&["trials", "--n", "4", "--seed", SEED, "--jobs", "2", "--resume", "--out", &s(&out)]);
    assert!(o.status.success(), "{}", text(&o));
    let lines = trial_lines(&out);
    let idx: Vec<u64> = lines.iter().filter_map(|l| l["trial"].as_u64()).collect();
    assert_eq!(idx, vec![0, 1, 2, 3], "every trial once");
    assert_eq!(crashes(&lines), 0);
    let _ = std::fs::remove_dir_all(&dir);
}

/// An object flung faster than anything in the cell moves one (a contact blow-up) is scored as
/// the simulation's failure, with its speed, not as a missed throw or a lost detection.
#[test]
fn an_object_flung_by_a_blow_up_is_scored_unstable_with_its_speed() {
    use kinect_grasp::math::Vec3;
    use kinect_grasp::sim::Sim;
    use kinect_grasp::task::outcome::Observer;
    use kinect_grasp::task::{FailureStage, RunReport, ScenarioFile};
    use kinect_grasp::trials::record::CauseKind;
    use kinect_grasp::trials::scoring::{EJECTED_M_S, Scorer};

    let scn = ScenarioFile::paper_experiment(1).resolve();
    let bodies: Vec<_> = scn.objects.iter().map(|o| o.body.clone()).collect();
    let mut sim = Sim::load_with_objects(scene_path(), &bodies).expect("builds");
    let mut scorer = Scorer::for_scenario(&scn);
    scorer.on_start(&sim);
    let (fast, slow) = (0, 1);
    let index = |k: usize| sim.object_index(&bodies[k].name).expect("built");
    let (fast_i, slow_i) = (index(fast), index(slow));
    for (k, i, x) in [(fast, fast_i, -0.62), (slow, slow_i, -0.70)] {
        let pose = kinect_grasp::task::scenario::table_pose(&bodies[k].shape, x, 0.0, 0.0);
        sim.set_object_pose(i, &pose);
    }
    // the first flung at 9 m/s, the second pushed at 2 m/s (a throw's speed)
    sim.set_object_velocity(fast_i, &Vec3::new(6.0, 0.0, 6.7));
    sim.set_object_velocity(slow_i, &Vec3::new(0.0, 2.0, 0.0));
    for _ in 0..50 {
        sim.step(1).expect("stable");
        scorer.on_step(&sim);
    }
    let objs = scorer.objects();
    let (v, t) = objs[fast].ejected.expect("the flung object is seen as ejected");
    assert!(v > EJECTED_M_S && t < 0.01, "ejected at {v} m/s at {t} s");
    assert!(objs[slow].ejected.is_none() && objs[slow].peak_speed_m_s > 1.5, "{:?}", objs[slow]);
    let records = scorer.object_records(&scn, &RunReport::default());
    let r = &records[fast];
    assert_eq!(r.failure_stage, Some(FailureStage::SimulationUnstable));
    let why = r.reason.as_deref().unwrap_or_default();
    assert!(why.starts_with("flung at 8.") || why.starts_with("flung at 9."), "{why}");
    assert_eq!(r.cause.as_ref().map(|c| c.kind), Some(CauseKind::Unstable));
    assert_eq!(records[slow].failure_stage, Some(FailureStage::Detection), "{:?}", records[slow]);
}
