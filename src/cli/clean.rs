//! `kinect-grasp clean`: the paper's experiment (or a scenario file) in closed loop, headless.
use super::{CannotRun, DEFAULT_SCENE, DEFAULT_URDF, MISSED, OK, project_file};
use clap::Args;
use kinect_grasp::camera::CameraCalibration;
use kinect_grasp::kinematics::ArmModel;
use kinect_grasp::math::ARM_DOF;
use kinect_grasp::task::video::{self, Story};
use kinect_grasp::task::{self, RunOptions, RunReport, Scenario, ScenarioFile, log};
use kinect_grasp::trials::scoring::Scorer;
use std::path::PathBuf;

/// Default calibration file the pipeline reads.
pub const DEFAULT_CALIBRATION: &str = "scenes/kinect_calibration.toml";
/// Simulated seconds between the frames of run.gif, and its frames a second: 5x real time.
const GIF_EVERY_S: f64 = 0.5;
const GIF_FPS: u16 = 10;
/// Default workcell file the planner reads.
pub const DEFAULT_WORKCELL: &str = "scenes/table_clearing_workcell.toml";

#[derive(Debug, Args)]
pub struct CleanArgs {
    /// Scenario file (TOML; see the README). Default: the paper's experiment.
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// Seed (overrides the scenario's).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Camera noise (overrides the scenario's): kinect or none.
    #[arg(long, value_parser = ["kinect", "none"])]
    pub noise: Option<String>,
    /// Output folder for events.jsonl, trajectory.csv, the figures and run.gif.
    #[arg(long, default_value = "out/clean")]
    pub out: PathBuf,
    /// Do not write run.gif (faster).
    #[arg(long)]
    pub no_gif: bool,
    /// Scene file.
    #[arg(long)]
    pub scene: Option<PathBuf>,
    /// Camera calibration file the detector reads.
    #[arg(long)]
    pub calib: Option<PathBuf>,
    /// Print one JSON object as the last line.
    #[arg(long)]
    pub json: bool,
    /// Also render every depth frame whole and afresh and check that the frame the detector
    /// read (a frame reused while nothing in view moved, the window it reads) equals it bit for
    /// bit; the counts are in the profile (about twice the rendering time).
    #[arg(long)]
    pub verify_frames: bool,
    /// Watch the run in MuJoCo's viewer (needs the `viewer` cargo feature and a display); the
    /// Kinect's frames, and so the outcome, are those of a run without it.
    #[arg(long)]
    pub viewer: bool,
    /// The viewer's pace: simulated seconds per wall-clock second (1: real time), or `max`
    /// (as fast as the run goes).
    #[arg(long, requires = "viewer", default_value = "1", value_parser = parse_speed)]
    pub viewer_speed: f64,
}

/// A positive real-time factor, or `max` (infinite).
fn parse_speed(s: &str) -> Result<f64, String> {
    if s == "max" {
        return Ok(f64::INFINITY);
    }
    match s.parse::<f64>() {
        Ok(v) if v > 0.0 => Ok(v),
        _ => Err(format!("'{s}' is not a positive number or 'max'")),
    }
}

pub fn options(scene: Option<PathBuf>, calib: Option<PathBuf>) -> RunOptions {
    RunOptions {
        scene: scene.unwrap_or_else(|| project_file(DEFAULT_SCENE)),
        urdf: project_file(DEFAULT_URDF),
        calibration: calib.unwrap_or_else(|| project_file(DEFAULT_CALIBRATION)),
        workcell: project_file(DEFAULT_WORKCELL),
        gif_every_s: None,
        log_every_steps: None,
        verbose: false,
        wall_limit_s: 1800.0,
        verify_frames: false,
        #[cfg(feature = "viewer")]
        viewer: None,
    }
}

/// Runs the trial; with the viewer (`Some(speed)`), on a thread of its own while this one (the
/// main thread, which the window's event loop needs) shows it.
fn run_watched(
    viewer_speed: Option<f64>,
    scn: &Scenario,
    opts: RunOptions,
    scorer: &mut Scorer,
) -> anyhow::Result<RunReport> {
    #[cfg(feature = "viewer")]
    if let Some(speed) = viewer_speed {
        let watched = kinect_grasp::sim::watch(speed, |link| {
            let opts = RunOptions { viewer: Some(link), ..opts };
            task::run(scn, &opts, scorer)
        });
        return Ok(watched??);
    }
    // `run` refuses --viewer in a build without the feature
    #[cfg(not(feature = "viewer"))]
    let _ = viewer_speed;
    Ok(task::run(scn, &opts, scorer)?)
}

pub fn run(a: CleanArgs) -> anyhow::Result<u8> {
    if a.viewer && !cfg!(feature = "viewer") {
        return Err(CannotRun(
            "--viewer needs a build with the viewer feature: cargo run --release --features viewer -- clean --viewer"
                .into(),
        )
        .into());
    }
    let mut file = match &a.scenario {
        Some(p) => ScenarioFile::load(p)?,
        None => ScenarioFile::paper_experiment(1),
    };
    if let Some(s) = a.seed {
        file.seed = s;
    }
    if let Some(n) = &a.noise {
        file.noise = if n == "none" { task::NoiseKind::None } else { task::NoiseKind::Kinect };
    }
    let scn = file.resolve();
    let mut opts = options(a.scene.clone(), a.calib.clone());
    opts.verbose = !a.json;
    opts.gif_every_s = if a.no_gif { None } else { Some(GIF_EVERY_S) };
    opts.log_every_steps = Some(10);
    opts.verify_frames = a.verify_frames;
    let (urdf, calibration) = (opts.urdf.clone(), opts.calibration.clone());
    for o in scn.objects.iter().filter(|o| o.skip_reason.is_some()) {
        if !a.json {
            println!("skipping {}: {}", o.body.name, o.skip_reason.as_deref().unwrap_or(""));
        }
    }
    let mut scorer = Scorer::for_scenario(&scn);
    let report = run_watched(a.viewer.then_some(a.viewer_speed), &scn, opts, &mut scorer)?;
    let records = scorer.object_records(&scn, &report);
    // annotate the log with the scorer's matches (already in the events) and write outputs
    std::fs::create_dir_all(&a.out).map_err(|e| CannotRun(format!("cannot create {}: {e}", a.out.display())))?;
    log::write_events(&a.out.join("events.jsonl"), &report.events)?;
    log::write_trajectory(&a.out.join("trajectory.csv"), &report.trajectory)?;
    log::write_tcp_paths(&a.out.join("tcp_paths.png"), &report.trajectory, &report.plans)?;
    let arm = ArmModel::from_urdf_file(&urdf)?;
    let limits: [(f64, f64); ARM_DOF] = std::array::from_fn(|i| (arm.joints[i].lower, arm.joints[i].upper));
    for kind in ["grasp", "throw", "zero"] {
        let path = a.out.join(format!("joints_{kind}.png"));
        log::write_joint_plot(&path, kind, &report.plans, &report.events, &limits)?;
    }
    if let Some(view) = report.view_camera.filter(|_| !a.no_gif) {
        let kinect = CameraCalibration::load(&calibration)?;
        let story = Story { events: &report.events, plans: &report.plans, view, kinect: Some(&kinect), focus: None };
        video::write_video(&a.out.join("run.gif"), &story, &report.gif_frames, GIF_FPS)?;
    }
    let in_bin = records.iter().filter(|r| r.in_bin).count();
    let rtf = if report.wall_time_s > 0.0 { report.sim_time_s / report.wall_time_s } else { 0.0 };
    if a.json {
        let j = serde_json::json!({
            "objects": records.len(),
            "in_bin": in_bin,
            "seed": scn.seed,
            "per_object": records,
            "detection_error_m": records.iter().map(|r| r.detection_error_m).collect::<Vec<_>>(),
            "tcp_error_grasp_m": records.iter().map(|r| r.tcp_error_grasp_m).collect::<Vec<_>>(),
            "tcp_error_throw_m": records.iter().map(|r| r.tcp_error_throw_m).collect::<Vec<_>>(),
            "unexpected_contacts": scorer.unexpected_count,
            "unexpected_contact_list": scorer.unexpected,
            "max_tracking_error_rad": report.max_tracking_error_rad,
            "sim_time_s": report.sim_time_s,
            "wall_time_s": report.wall_time_s,
            "real_time_factor": rtf,
            "profile": report.profile,
            "out": a.out.display().to_string(),
        });
        println!("{j}");
    } else {
        for r in &records {
            let fmt = |x: Option<f64>| x.map(|v| format!("{:.1} mm", v * 1e3)).unwrap_or_else(|| "-".into());
            println!(
                "{:<14} {:<9} detection error {:>8}  tcp error grasp {:>8} throw {:>8}  {}",
                r.name,
                if r.in_bin { "in bin" } else { "NOT" },
                fmt(r.detection_error_m),
                fmt(r.tcp_error_grasp_m),
                fmt(r.tcp_error_throw_m),
                r.reason.clone().unwrap_or_default()
            );
        }
        println!(
            "unexpected contacts: {}; simulated {:.1} s in {:.1} s wall ({:.1}x real time); outputs in {}",
            scorer.unexpected_count,
            report.sim_time_s,
            report.wall_time_s,
            rtf,
            a.out.display()
        );
        println!("{in_bin} of {} objects ended in the bin", records.len());
    }
    Ok(if in_bin == records.len() { OK } else { MISSED })
}
