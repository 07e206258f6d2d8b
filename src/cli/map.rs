//! `kinect-grasp map`: the served region, measured. For each cell of a grid over the table top,
//! each object and each yaw, whether the closed loop's planner finds a sound grasp plan for the
//! object standing there alone (see `task::served`); the share of the table top served, per
//! object and for all of them together, printed and drawn as maps.

use super::{CannotRun, DEFAULT_URDF, OK, project_file};
use clap::Args;
use kinect_grasp::collision::DEFAULT_WORKCELL;
use kinect_grasp::kinematics::ArmModel;
use kinect_grasp::math::ObjectShape;
use kinect_grasp::task::objects::Preset;
use kinect_grasp::task::scenario::{TABLE_X, TABLE_Y};
use kinect_grasp::task::served::{Served, ServedRegion, TableGrid, served};
use rayon::prelude::*;
use serde::Deserialize;
use std::io::Write;
use std::path::PathBuf;

#[derive(Debug, Args)]
pub struct MapArgs {
    /// Cell size of the grid over the table top, m.
    #[arg(long, default_value_t = 0.05)]
    pub step: f64,
    /// Objects (presets), comma-separated.
    #[arg(long, default_value = "chips_can,cookie_box,canned_jar")]
    pub objects: String,
    /// Yaws of boxes, degrees, comma-separated (a box turned by 180° is the same box; a
    /// cylinder is mapped at one yaw).
    #[arg(long, default_value = "0,30,60,90,120,150", allow_hyphen_values = true)]
    pub yaws_deg: String,
    /// Output folder: map.json (every placement) and one PNG per object plus all.png.
    #[arg(long, default_value = "out/map")]
    pub out: PathBuf,
    /// Planner seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Worker threads.
    #[arg(long, default_value_t = 2)]
    pub jobs: usize,
    /// Also write the served region derived from the map (cells where every object is served at
    /// every yaw it fits at, and `--margin-cells` clear of any failure) to this file, e.g.
    /// scenes/served_region.toml.
    #[arg(long)]
    pub write_region: Option<PathBuf>,
    /// Cells kept between the served region and any cell with a failed placement.
    #[arg(long, default_value_t = 0)]
    pub margin_cells: usize,
}

/// One placement of the map and what the planner made of it.
#[derive(Debug, serde::Serialize)]
struct Placement {
    /// The grid cell it stands in.
    #[serde(skip)]
    cell: usize,
    object: &'static str,
    x: f64,
    y: f64,
    yaw_deg: f64,
    served: bool,
    off_table: bool,
    #[serde(skip_serializing_if = "Option::is_none")]
    grasp: Option<kinect_grasp::task::GraspChoice>,
    #[serde(skip_serializing_if = "Option::is_none")]
    reason: Option<String>,
}

fn parse_presets(s: &str) -> anyhow::Result<Vec<Preset>> {
    s.split(',')
        .map(|name| {
            let name = name.trim();
            Preset::deserialize(serde::de::value::StrDeserializer::<serde::de::value::Error>::new(name)).map_err(|_| {
                CannotRun(format!("--objects: '{name}' is not a preset (chips_can, cookie_box, canned_jar, ycb_…)"))
                    .into()
            })
        })
        .collect()
}

fn parse_yaws(s: &str) -> anyhow::Result<Vec<f64>> {
    let v: Result<Vec<f64>, _> = s.split(',').map(|x| x.trim().parse::<f64>()).collect();
    match v {
        Ok(v) if !v.is_empty() && v.iter().all(|x| x.is_finite()) => Ok(v),
        _ => Err(CannotRun(format!("--yaws-deg: '{s}' is not a comma-separated list of degrees")).into()),
    }
}

pub fn run(a: MapArgs) -> anyhow::Result<u8> {
    if !(a.step >= 0.01 && a.step <= 0.3) {
        return Err(CannotRun(format!("--step: {} m is outside 0.01..0.3", a.step)).into());
    }
    if a.jobs == 0 {
        return Err(CannotRun("--jobs: must be at least 1".into()).into());
    }
    let presets = parse_presets(&a.objects)?;
    let yaws = parse_yaws(&a.yaws_deg)?;
    let arm = ArmModel::from_urdf_file(project_file(DEFAULT_URDF))?;
    // read once for every placement's planner; a bad workcell fails before the workers start
    let statics = kinect_grasp::collision::load_workcell(project_file(DEFAULT_WORKCELL))?;
    let grid = TableGrid::new(a.step);
    let centres = grid.centres();
    let mut jobs = Vec::new();
    for (pi, p) in presets.iter().enumerate() {
        let (shape, _, _) = p.body();
        let yaws: Vec<f64> = if matches!(shape, ObjectShape::Cylinder { .. }) { vec![0.0] } else { yaws.clone() };
        for (ci, &(x, y)) in centres.iter().enumerate() {
            for &yaw in &yaws {
                jobs.push((pi, ci, x, y, yaw));
            }
        }
    }
    let pool = rayon::ThreadPoolBuilder::new().num_threads(a.jobs).build()?;
    let bar = indicatif::ProgressBar::new(jobs.len() as u64);
    let results: Vec<Placement> = pool.install(|| {
        jobs.par_iter()
            .map(|&(pi, ci, x, y, yaw)| {
                let (shape, _, _) = presets[pi].body();
                // each placement plans with its own seed: the map is the same on any number of workers
                let seed = a.seed ^ ((ci as u64) << 20) ^ ((pi as u64) << 40) ^ (yaw.to_bits() >> 12);
                let mut motion = kinect_grasp::task::motion::Motion::with_statics(arm.clone(), statics.clone(), seed);
                let out = served(&mut motion, shape, x, y, yaw.to_radians());
                bar.inc(1);
                let (grasp, reason) = match &out {
                    Served::Yes(g) => (Some(*g), None),
                    Served::No(r) => (None, Some(r.clone())),
                    Served::OffTable => (None, None),
                };
                Placement {
                    cell: ci,
                    object: presets[pi].name(),
                    x,
                    y,
                    yaw_deg: yaw,
                    served: out.is_served(),
                    off_table: out == Served::OffTable,
                    grasp,
                    reason,
                }
            })
            .collect()
    });
    bar.finish_and_clear();
    std::fs::create_dir_all(&a.out).map_err(|e| CannotRun(format!("cannot create {}: {e}", a.out.display())))?;
    let json = a.out.join("map.json");
    let mut f = std::io::BufWriter::new(
        std::fs::File::create(&json).map_err(|e| CannotRun(format!("cannot write {}: {e}", json.display())))?,
    );
    for r in &results {
        writeln!(f, "{}", serde_json::to_string(r)?)?;
    }
    f.flush()?;

    let n_cells = centres.len();
    // the placements of each cell
    let mut by_cell: Vec<Vec<&Placement>> = vec![Vec::new(); n_cells];
    for r in &results {
        by_cell[r.cell].push(r);
    }
    // the paper's side-grasp region, which random placements used before the map
    const OLD: [f64; 4] = [-0.78, -0.30, -0.60, 0.15];
    let outlines = [[TABLE_X.0, TABLE_Y.0, TABLE_X.1, TABLE_Y.1], OLD];
    let in_old = |x: f64, y: f64| (OLD[0]..=OLD[2]).contains(&x) && (OLD[1]..=OLD[3]).contains(&y);
    // per cell: for each object, the share of its yaws served (None: it fits nowhere there)
    let share_of = |ci: usize, object: &str| -> Option<f64> {
        let here: Vec<&&Placement> = by_cell[ci].iter().filter(|r| r.object == object && !r.off_table).collect();
        (!here.is_empty()).then(|| here.iter().filter(|r| r.served).count() as f64 / here.len() as f64)
    };
    println!(
        "served region map: {} cells of {:.3} × {:.3} m over the table top; {} placements; planner seed {}",
        n_cells,
        grid.step.0,
        grid.step.1,
        results.len(),
        a.seed
    );
    println!("share of the table top (cell centres) where the object is served at every yaw (at some yaw):");
    // per cell: the smallest share over the objects (None: some object fits there at no yaw)
    let mut every: Vec<Option<f64>> = vec![Some(1.0); n_cells];
    for p in &presets {
        let shares: Vec<Option<f64>> = (0..n_cells).map(|ci| share_of(ci, p.name())).collect();
        let all = shares.iter().filter(|s| **s == Some(1.0)).count();
        let some = shares.iter().filter(|s| s.is_some_and(|v| v > 0.0)).count();
        println!(
            "  {:<22} {:5.1}% ({:5.1}%)",
            p.name(),
            100.0 * all as f64 / n_cells as f64,
            100.0 * some as f64 / n_cells as f64
        );
        for (ci, s) in shares.iter().enumerate() {
            every[ci] = every[ci].zip(*s).map(|(a, b)| a.min(b));
        }
        let cells: Vec<_> = shares.iter().enumerate().map(|(ci, s)| (grid.rect(ci), *s)).collect();
        let png = a.out.join(format!("{}.png", p.name()));
        kinect_grasp::viz::plot::cell_map(
            &png,
            &format!("{}: share of yaws served (outlines: table, the old region)", p.name()),
            &outlines,
            &cells,
        )?;
    }
    let served_all = every.iter().filter(|v| **v == Some(1.0)).count();
    let old_cells = centres.iter().filter(|&&(x, y)| in_old(x, y)).count();
    let old_served = centres.iter().zip(&every).filter(|&(&(x, y), v)| in_old(x, y) && *v == Some(1.0)).count();
    println!(
        "  {:<22} {:5.1}% of the table top ({served_all} of {} cells); the old region holds {old_cells} cells, {old_served} of them served",
        "every object",
        100.0 * served_all as f64 / n_cells as f64,
        n_cells
    );
    let cells: Vec<_> = every.iter().enumerate().map(|(ci, v)| (grid.rect(ci), *v)).collect();
    kinect_grasp::viz::plot::cell_map(
        &a.out.join("all.png"),
        "every object: smallest share of yaws served (grey: one does not fit)",
        &outlines,
        &cells,
    )?;
    // the region: per cell, None where a placement failed, else whether anything fits
    let outcome: Vec<Option<bool>> = by_cell
        .iter()
        .map(|here| {
            let mut fits = false;
            for r in here {
                if !r.off_table && !r.served {
                    return None;
                }
                fits |= r.served;
            }
            Some(fits)
        })
        .collect();
    let region = ServedRegion::from_map(&grid, &outcome, a.margin_cells);
    let table = (TABLE_X.1 - TABLE_X.0) * (TABLE_Y.1 - TABLE_Y.0);
    println!(
        "served region (every object served at every yaw it fits at, {} cells clear of failures): {:.1}% of the table top ({:.3} m²; the old region {:.1}%)",
        a.margin_cells,
        100.0 * region.area() / table,
        region.area(),
        100.0 * (OLD[2] - OLD[0]) * (OLD[3] - OLD[1]) / table
    );
    let cells: Vec<_> = centres
        .iter()
        .zip(&outcome)
        .enumerate()
        .map(|(ci, (&(x, y), o))| {
            (grid.rect(ci), (*o != Some(false)).then_some(if region.contains(x, y) { 1.0 } else { 0.0 }))
        })
        .collect();
    kinect_grasp::viz::plot::cell_map(
        &a.out.join("region.png"),
        &format!("served region: {:.1}% of the table top (green; grey: nothing fits)", 100.0 * region.area() / table),
        &outlines,
        &cells,
    )?;
    if let Some(path) = &a.write_region {
        let names: Vec<&str> = presets.iter().map(|p| p.name()).collect();
        let header = format!(
            "The served region of the default scene: where random placements put object centres.\n\
             Written by `kinect-grasp map --step {} --objects {} --yaws-deg {} --seed {} --margin-cells {}\n\
             --write-region FILE`: a cell is served when each of those objects, standing alone at the\n\
             cell's centre at each of those yaws that fits on the table there, gets a sound grasp plan\n\
             from the zero pose (a candidate grasp with a collision-free IK solution, a path, a clean\n\
             closing, a straight lift), and no cell within the margin has a placement that does not.\n\
             {:.1}% of the 0.6 x 0.8 m table top.",
            a.step,
            names.join(","),
            yaws.iter().map(|y| format!("{y}")).collect::<Vec<_>>().join(","),
            a.seed,
            a.margin_cells,
            100.0 * region.area() / table
        );
        std::fs::write(path, region.to_toml(&header))
            .map_err(|e| CannotRun(format!("cannot write {}: {e}", path.display())))?;
        println!("wrote the served region to {}", path.display());
    }
    let mut reasons: std::collections::BTreeMap<String, usize> = std::collections::BTreeMap::new();
    for r in results.iter().filter_map(|r| r.reason.as_ref()) {
        let key: String = r.split(':').next().unwrap_or(r).chars().take(60).collect();
        *reasons.entry(key).or_default() += 1;
    }
    println!("placements not served, by reason:");
    for (k, n) in &reasons {
        println!("  {n:5}  {k}");
    }
    println!("wrote {} and the maps in {}", json.display(), a.out.display());
    Ok(OK)
}
