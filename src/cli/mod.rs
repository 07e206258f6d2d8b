//! Command-line arguments (clap) and the runners behind each subcommand. Raw arguments are
//! validated into typed run plans before anything runs; `anyhow` is used only here.

mod bench;
mod calibrate;
mod clean;
mod compare;
mod detect;
mod kin;
mod map;
mod plan;
mod render;
mod report;
mod trials;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// Exit code: ran and met its thresholds.
pub const OK: u8 = 0;
/// Exit code: ran, but missed a threshold (or the target is unreachable).
#[allow(dead_code)]
pub const MISSED: u8 = 1;
/// Exit code: could not run (bad input or set-up).
pub const CANNOT_RUN: u8 = 2;

#[derive(Debug, Parser)]
#[command(
    name = "kinect-grasp",
    version,
    about = "MuJoCo testbed for Kinect-guided grasping with a PowerCube arm and a BarrettHand"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Render one Kinect frame of the scene (depth, colour-mapped depth, RGB).
    Render(render::RenderArgs),
    /// Zhang calibration of the Kinect depth camera with a board on the hand.
    Calibrate(calibrate::CalibrateArgs),
    /// Place random objects one at a time, detect them and score the grasp points.
    Detect(detect::DetectArgs),
    /// Forward kinematics of the arm from its URDF.
    Fk(kin::FkArgs),
    /// Inverse kinematics (gradient projection) to a tcp target.
    Ik(kin::IkArgs),
    /// Plan a collision-free path for the tcp.
    Plan(plan::PlanArgs),
    /// Map where on the table each object is served (a sound grasp plan at each yaw).
    Map(map::MapArgs),
    /// Run the paper's table-clearing experiment in closed loop.
    Clean(clean::CleanArgs),
    /// Run many seeded grasp trials and score the success rate.
    Trials(trials::TrialsArgs),
    /// Merge trial result files and write the summary and plots.
    Report(report::ReportArgs),
    /// Compare two batches trial by trial: is NEW worse than BASE?
    Compare(compare::CompareArgs),
    /// Benchmarks that print figures.
    #[command(subcommand)]
    Bench(bench::BenchCommand),
}

/// An error that means "could not run" (exit 2).
#[derive(Debug)]
pub struct CannotRun(pub String);

impl std::fmt::Display for CannotRun {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for CannotRun {}

pub fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Render(a) => render::run(a),
        Command::Calibrate(a) => calibrate::run(a),
        Command::Detect(a) => detect::run(a),
        Command::Fk(a) => kin::run_fk(a),
        Command::Ik(a) => kin::run_ik(a),
        Command::Plan(a) => plan::run(a),
        Command::Map(a) => map::run(a),
        Command::Clean(a) => clean::run(a),
        Command::Trials(a) => trials::run(a),
        Command::Report(a) => report::run(a),
        Command::Compare(a) => compare::run(a),
        Command::Bench(b) => bench::run(b),
    };
    match result {
        Ok(code) => ExitCode::from(code),
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(CANNOT_RUN)
        }
    }
}

/// Parses "a,b,c" into exactly `n` finite numbers.
pub fn parse_vec(s: &str, n: usize, what: &str) -> anyhow::Result<Vec<f64>> {
    let v: Result<Vec<f64>, _> = s.split(',').map(|x| x.trim().parse::<f64>()).collect();
    let v = v.map_err(|_| CannotRun(format!("{what}: '{s}' is not a comma-separated list of numbers")))?;
    if v.len() != n {
        return Err(CannotRun(format!("{what}: expected {n} comma-separated numbers, got {} in '{s}'", v.len())).into());
    }
    if v.iter().any(|x| !x.is_finite()) {
        return Err(CannotRun(format!("{what}: '{s}' holds a non-finite number")).into());
    }
    Ok(v)
}

/// Path of a file shipped with the project (models/, scenes/), relative to the crate root
/// when run from elsewhere.
pub fn project_file(rel: &str) -> std::path::PathBuf {
    let p = std::path::PathBuf::from(rel);
    if p.exists() {
        return p;
    }
    std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(rel)
}

/// Default scene file.
pub const DEFAULT_SCENE: &str = "scenes/table_clearing.xml";
/// Default URDF.
pub const DEFAULT_URDF: &str = "models/powercube_lwa3_bh8.urdf";
