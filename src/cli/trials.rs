//! `kinect-grasp trials` and `kinect-grasp report`.
use super::{CannotRun, MISSED, OK};
use clap::Args;
use kinect_grasp::trials::{self, BatchPlan, TrialRecord, TrialSpec, batch, report, worker};
use std::io::IsTerminal;
use std::path::PathBuf;

#[derive(Debug, Args)]
pub struct TrialsArgs {
    /// Number of trials in the batch (indices 0..N).
    #[arg(long, default_value_t = 20)]
    pub n: u64,
    /// Batch seed (trial i's seed is derived from it and i).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Parallel workers (each a process of its own, with its own simulator and renderer).
    #[arg(long, default_value_t = 1)]
    pub jobs: usize,
    /// Trial distribution (TOML; see the README). Default: the paper's three objects.
    #[arg(long)]
    pub spec: Option<PathBuf>,
    /// Results file, one JSON line per trial.
    #[arg(long, default_value = "out/trials/results.jsonl")]
    pub out: PathBuf,
    /// Run only the trials not yet in --out.
    #[arg(long)]
    pub resume: bool,
    /// Run only trials with index ≡ I (mod N), as I/N (for job arrays).
    #[arg(long)]
    pub shard: Option<String>,
    /// Exit 1 when the success rate is below P (0..1).
    #[arg(long)]
    pub min_success: Option<f64>,
    /// Re-run one trial alone from its recorded seed and print its record.
    #[arg(long)]
    pub replay: Option<u64>,
    /// With --replay: print the trial's event log as it runs, before its record.
    #[arg(long, requires = "replay")]
    pub events: bool,
    /// Scene file.
    #[arg(long)]
    pub scene: Option<PathBuf>,
    /// Camera calibration file.
    #[arg(long)]
    pub calib: Option<PathBuf>,
    /// Run as a batch's worker process: trial requests on stdin, records on stdout (started by
    /// the batch itself).
    #[arg(long, hide = true)]
    pub worker: bool,
}

#[derive(Debug, Args)]
pub struct ReportArgs {
    /// Result files to merge (shards).
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// Output folder for summary.json, summary.md and the plots.
    #[arg(long, default_value = "out/report")]
    pub out: PathBuf,
}

fn parse_shard(s: &str) -> anyhow::Result<(u64, u64)> {
    let bad = || CannotRun(format!("--shard '{s}': expected I/N with 0 <= I < N, e.g. --shard 0/4"));
    let (i, n) = s.split_once('/').ok_or_else(bad)?;
    let i: u64 = i.trim().parse().map_err(|_| bad())?;
    let n: u64 = n.trim().parse().map_err(|_| bad())?;
    if n == 0 || i >= n {
        return Err(bad().into());
    }
    Ok((i, n))
}

fn print_summary(s: &report::Summary) {
    println!(
        "success {} / {} = {:.1}%  (Wilson 95%: {:.1}% .. {:.1}%)",
        s.successes,
        s.n,
        100.0 * s.success_rate,
        100.0 * s.wilson_low,
        100.0 * s.wilson_high
    );
    if !s.failures_by_stage.is_empty() {
        let f: Vec<String> = s.failures_by_stage.iter().map(|(k, v)| format!("{k} {v}")).collect();
        println!("failures by stage: {}", f.join(", "));
    }
    for (k, v) in &s.per_kind {
        println!("  {k:<9} {} / {} in the bin", v.in_bin, v.objects);
    }
    let mm = |p: &report::Percentiles| match (p.median, p.p95) {
        (Some(a), Some(b)) => format!("median {:.1} mm, p95 {:.1} mm", a * 1e3, b * 1e3),
        _ => "n/a".into(),
    };
    println!(
        "detection error: {}; tcp error grasp: {}; throw: {}",
        mm(&s.detection_error_m),
        mm(&s.tcp_error_grasp_m),
        mm(&s.tcp_error_throw_m)
    );
    println!("trials per minute: {:.2}; unexpected contacts: {}", s.trials_per_minute, s.unexpected_contacts);
    if !s.motions_by_planner.is_empty() {
        println!("motions planned by the workspace / joint tree: {}", report::planner_counts(s));
    }
    for f in s.failed.iter().take(10) {
        println!("  failed trial {} ({}): {}", f.trial, f.outcome, f.replay);
    }
}

pub fn run(a: TrialsArgs) -> anyhow::Result<u8> {
    let spec = match &a.spec {
        Some(p) => TrialSpec::load(p)?,
        None => TrialSpec::default(),
    };
    let mut opts = super::clean::options(a.scene.clone(), a.calib.clone());
    opts.verbose = a.events;
    if a.worker {
        // the batch that started this process checked the set-up
        worker::end_with_parent();
        worker::serve(std::io::stdin().lock(), std::io::stdout().lock(), |index, seed| {
            trials::run_trial(index, seed, &spec, &opts)
        })?;
        return Ok(OK);
    }
    // set-up problems are "cannot run" (exit 2), not trial failures: check them once
    kinect_grasp::kinematics::ArmModel::from_urdf_file(&opts.urdf)?;
    kinect_grasp::camera::CameraCalibration::load(&opts.calibration)?;
    kinect_grasp::sim::Sim::load(&opts.scene)?;
    let extra = a.spec.as_ref().map(|p| format!(" --spec {}", p.display())).unwrap_or_default();
    if let Some(seed) = a.replay {
        let rec = trials::run_trial(0, seed, &spec, &opts);
        println!("{}", serde_json::to_string(&rec)?);
        let s = report::summarise(std::slice::from_ref(&rec), &extra);
        print_summary(&s);
        return Ok(if rec.success { OK } else { MISSED });
    }
    if let Some(p) = a.min_success
        && !(0.0..=1.0).contains(&p)
    {
        return Err(CannotRun(format!("--min-success {p}: must be a fraction in [0, 1]")).into());
    }
    if a.jobs == 0 || a.jobs > 64 {
        return Err(CannotRun(format!("--jobs {}: must be in 1..=64", a.jobs)).into());
    }
    let shard = match &a.shard {
        Some(s) => parse_shard(s)?,
        None => (0, 1),
    };
    let plan = BatchPlan { n: a.n, seed: a.seed, jobs: a.jobs, out: a.out.clone(), resume: a.resume, shard };
    let tty = std::io::stdout().is_terminal();
    let bar = if tty {
        let b = indicatif::ProgressBar::new(0);
        b.set_style(
            indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} trials  ETA {eta}  {msg}")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        Some(b)
    } else {
        None
    };
    let mut ok = 0usize;
    let t0 = std::time::Instant::now();
    let mut progress = |done: usize, total: usize, rec: &TrialRecord| {
        if rec.success {
            ok += 1;
        }
        let rate = 100.0 * ok as f64 / done as f64;
        match &bar {
            Some(b) => {
                b.set_length(total as u64);
                b.set_position(done as u64);
                b.set_message(format!("success {rate:.1}%"));
            }
            None => println!(
                "trial {:>5} seed {:>20} {:<12} {:>6.1} s   [{done}/{total}, success {rate:.1}%, {:.0} s elapsed]",
                rec.trial,
                rec.seed,
                match rec.failure_stage {
                    _ if rec.success => "ok".to_string(),
                    Some(f) =>
                        serde_json::to_value(f).ok().and_then(|v| v.as_str().map(String::from)).unwrap_or_default(),
                    None => "failed".to_string(),
                },
                rec.wall_time_s,
                t0.elapsed().as_secs_f64()
            ),
        }
    };
    // each worker thread hands its trials to a worker process of this same program
    let mut args: Vec<std::ffi::OsString> = vec!["trials".into(), "--worker".into()];
    for (flag, path) in [("--spec", &a.spec), ("--scene", &a.scene), ("--calib", &a.calib)] {
        if let Some(p) = path {
            args.push(flag.into());
            args.push(p.clone().into_os_string());
        }
    }
    // on Linux the running image itself, so that a rebuild during the batch (cargo replaces the
    // file) cannot give its workers another program
    let proc_exe = PathBuf::from("/proc/self/exe");
    let program = if proc_exe.exists() { proc_exe } else { std::env::current_exe()? };
    let command = worker::WorkerCommand { program, args };
    // a trial's own wall-clock check comes between simulation steps; a worker still without an
    // answer a minute past that limit hangs inside one call, and is killed
    let limit = std::time::Duration::from_secs_f64(opts.wall_limit_s + 60.0);
    let new_runner = || -> batch::Runner<'_> {
        let mut w = worker::WorkerProcess::new(command.clone(), limit);
        Box::new(move |index, seed| w.run(index, seed))
    };
    let records = batch::run(&plan, &new_runner, &mut progress)?;
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let mut s = report::summarise(&records, &extra);
    let elapsed = t0.elapsed().as_secs_f64();
    let ran_now = records.len();
    if elapsed > 0.0 && !a.resume {
        s.trials_per_minute = ran_now as f64 / (elapsed / 60.0);
    }
    let dir = a
        .out
        .parent()
        .map(|p| p.to_path_buf())
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or_else(|| PathBuf::from("."));
    report::write_summary(&dir, &s)?;
    print_summary(&s);
    println!("wrote {}, {}", dir.join("summary.json").display(), dir.join("summary.md").display());
    if let Some(p) = a.min_success
        && s.success_rate < p
    {
        println!("success rate {:.3} is below --min-success {p}", s.success_rate);
        return Ok(MISSED);
    }
    Ok(OK)
}

pub fn run_report(a: ReportArgs) -> anyhow::Result<u8> {
    let mut all: Vec<TrialRecord> = Vec::new();
    let mut seen = std::collections::BTreeSet::new();
    let mut dups = 0;
    for f in &a.files {
        if !f.is_file() {
            return Err(CannotRun(format!("results file {} not found", f.display())).into());
        }
        let (recs, torn) = batch::read_records(f)?;
        if torn.is_some() {
            eprintln!("note: {} ends with a torn line (a batch killed mid-write); it is ignored", f.display());
        }
        for r in recs {
            if seen.insert((r.trial, r.seed)) {
                all.push(r);
            } else {
                dups += 1;
            }
        }
    }
    if dups > 0 {
        eprintln!("note: {dups} duplicate trial lines ignored");
    }
    all.sort_by_key(|r| r.trial);
    let s = report::summarise(&all, "");
    report::write_summary(&a.out, &s)?;
    let plots = report::write_plots(&a.out, &all, &s)?;
    print_summary(&s);
    println!("wrote {}/summary.json, summary.md and {}", a.out.display(), plots.join(", "));
    Ok(OK)
}
