//! `kinect-grasp trials`.
use super::{CannotRun, MISSED, OK};
use clap::Args;
use kinect_grasp::trials::identity::{BatchHeader, Setup};
use kinect_grasp::trials::sequential::{PairedTest, Rule, Stopper};
use kinect_grasp::trials::{self, BatchPlan, TrialRecord, TrialSpec, batch, html, report, worker};
use std::io::IsTerminal;
use std::ops::ControlFlow;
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
    /// Stop once the Wilson 95% interval's half-width is at most H (a fraction, e.g. 0.02);
    /// --n is the cap.
    #[arg(long, conflicts_with_all = ["until_decided", "shard"])]
    pub until_halfwidth: Option<f64>,
    /// Baseline results file of the same batch seed and spec, for --until-decided.
    #[arg(long, requires = "until_decided")]
    pub baseline: Option<PathBuf>,
    /// Stop once a sequential test on the pairs with --baseline decides "worse" or "not
    /// worse" (see the README); --n is the cap. Exits 1 on "worse".
    #[arg(long, requires = "baseline", conflicts_with = "shard")]
    pub until_decided: bool,
    /// With --until-decided: each test's error level.
    #[arg(long, default_value_t = 0.05, requires = "until_decided")]
    pub alpha: f64,
    /// With --until-decided: "not worse" means not this much or more below the baseline's
    /// rate (a fraction: 0.05 is 5 points).
    #[arg(long, default_value_t = 0.05, requires = "until_decided")]
    pub margin: f64,
    /// Re-run one trial alone from its recorded seed and print its record.
    #[arg(long)]
    pub replay: Option<u64>,
    /// With --replay: print the trial's event log as it runs, before its record.
    #[arg(long, requires = "replay")]
    pub events: bool,
    /// With --replay: also write the trial's drawn scenario to this TOML file, which
    /// `clean --scenario F` runs with its trajectory, event log and GIF (the same outcome).
    #[arg(long, requires = "replay")]
    pub write_scenario: Option<PathBuf>,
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

pub(super) fn print_summary(s: &report::Summary) {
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
        "detection error: {}; tcp error grasp: {}; throw: {}; shift in the hand at the lift: {}; slip in the hand: {}",
        mm(&s.detection_error_m),
        mm(&s.tcp_error_grasp_m),
        mm(&s.tcp_error_throw_m),
        mm(&s.lift_shift_m),
        mm(&s.carry_slip_m)
    );
    println!("trials per minute: {:.2}; unexpected contacts: {}", s.trials_per_minute, s.unexpected_contacts);
    let c = &s.contacts;
    let by: Vec<String> = c.episodes_by_touched.iter().map(|(k, v)| format!("{k} {v}")).collect();
    println!(
        "contact episodes by what was touched: {}; trials touching an object other than the one handled: {} ({:.1}%), moving one > 5 mm: {} (most {:.1} mm)",
        if by.is_empty() { "none".to_string() } else { by.join(", ") },
        c.trials_touching_others,
        100.0 * c.trials_touching_others as f64 / s.n.max(1) as f64,
        c.trials_moving_others,
        c.max_other_moved_m * 1e3
    );
    if !s.causes.is_empty() {
        let causes: Vec<String> = s.causes.iter().map(|(k, v)| format!("{k} {v}")).collect();
        println!("failed objects by cause: {}", causes.join(", "));
    }
    for c in s.failure_causes.iter().take(10) {
        println!("  trial {} {}: {} ({})", c.trial, c.object, c.what, c.replay);
    }
    if !s.motions_by_planner.is_empty() {
        println!("motions planned by the workspace / joint tree: {}", report::planner_counts(s));
    }
    if !s.grasps_by_kind.is_empty() {
        println!("grasps taken: {}", kinect_grasp::trials::grasp_stats::grasp_counts(s));
    }
    if !s.rejections_of_failed.is_empty() {
        println!(
            "candidates of the failed objects, rejected by: {}",
            kinect_grasp::trials::grasp_stats::rejection_counts(s)
        );
    }
    for f in s.failed.iter().take(10) {
        println!("  failed trial {} ({}): {}", f.trial, f.outcome, f.replay);
    }
}

/// The batch's stopping rule, in words (for its header).
fn stop_words(a: &TrialsArgs) -> String {
    match (&a.until_halfwidth, &a.baseline) {
        (Some(h), _) => format!("until-halfwidth {h} (cap n)"),
        (None, Some(b)) => {
            format!("until-decided against {} (alpha {}, margin {}; cap n)", b.display(), a.alpha, a.margin)
        }
        (None, None) => "fixed n".into(),
    }
}

/// The baseline's records for `--until-decided`, checked to be the same trials as this batch's;
/// the rule and the cap (the trials the baseline has from index 0, at most `--n`).
fn paired_rule(a: &TrialsArgs, base_path: &std::path::Path, header: &BatchHeader) -> anyhow::Result<(Rule, u64)> {
    if !(a.alpha > 0.0 && a.alpha < 0.5 && a.margin > 0.0 && a.margin < 1.0) {
        return Err(CannotRun(format!(
            "--alpha {} / --margin {}: need 0 < alpha < 0.5, 0 < margin < 1",
            a.alpha, a.margin
        ))
        .into());
    }
    if !base_path.is_file() {
        return Err(CannotRun(format!("--baseline {}: not found", base_path.display())).into());
    }
    let base = batch::read_results(base_path)?;
    match &base.header {
        Some(h) if h.seed != header.seed => {
            return Err(CannotRun(format!(
                "--baseline {}: its batch seed is {}, this batch's {}: pass --seed {} to run the same trials",
                base_path.display(),
                h.seed,
                header.seed,
                h.seed
            ))
            .into());
        }
        Some(h) if !h.same_draws(header) => {
            return Err(CannotRun(format!(
                "--baseline {}: its spec draws other trials (it differs in {}): the pairs would not be the same trials",
                base_path.display(),
                h.spec_fields_differing(header).join(", ")
            ))
            .into());
        }
        Some(_) => {}
        None => eprintln!(
            "note: --baseline {} has no batch header (an older file): its trials are paired by their seeds and objects",
            base_path.display()
        ),
    }
    let by_index: std::collections::BTreeMap<u64, TrialRecord> =
        base.records.into_iter().map(|r| (r.trial, r)).collect();
    if let Some(r) = by_index.values().find(|r| r.seed != trials::trial_seed(header.seed, r.trial)) {
        return Err(CannotRun(format!(
            "--baseline {}: trial {} has seed {}, not batch seed {}'s: it is of another batch",
            base_path.display(),
            r.trial,
            r.seed,
            header.seed
        ))
        .into());
    }
    let run_from_0 = (0..).take_while(|i| by_index.contains_key(i)).count() as u64;
    if run_from_0 == 0 {
        return Err(CannotRun(format!("--baseline {}: has no trial 0", base_path.display())).into());
    }
    if run_from_0 < a.n {
        println!("the baseline has trials 0..{} : the cap is {run_from_0} pairs", run_from_0 - 1);
    }
    Ok((Rule::Decided { test: PairedTest::new(a.alpha, a.margin), base: by_index }, run_from_0.min(a.n)))
}

fn stage_word(rec: &TrialRecord) -> String {
    match rec.failure_stage {
        _ if rec.success => "ok".to_string(),
        Some(f) => f.as_str().to_string(),
        None => "failed".to_string(),
    }
}

/// The worker command: this same program as `trials --worker` with the batch's files.
fn worker_command(a: &TrialsArgs) -> anyhow::Result<worker::WorkerCommand> {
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
    Ok(worker::WorkerCommand { program, args })
}

fn check_args(a: &TrialsArgs) -> anyhow::Result<(u64, u64)> {
    if let Some(p) = a.min_success
        && !(0.0..=1.0).contains(&p)
    {
        return Err(CannotRun(format!("--min-success {p}: must be a fraction in [0, 1]")).into());
    }
    if let Some(h) = a.until_halfwidth
        && !(h > 0.0 && h < 0.5)
    {
        return Err(CannotRun(format!("--until-halfwidth {h}: must be a fraction in (0, 0.5), e.g. 0.02")).into());
    }
    if a.jobs == 0 || a.jobs > 64 {
        return Err(CannotRun(format!("--jobs {}: must be in 1..=64", a.jobs)).into());
    }
    match &a.shard {
        Some(s) => parse_shard(s),
        None => Ok((0, 1)),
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
        if let Some(path) = &a.write_scenario {
            let text = toml::to_string(&spec.draw(seed))
                .map_err(|e| CannotRun(format!("--write-scenario: cannot write the scenario as TOML: {e}")))?;
            std::fs::write(path, text).map_err(|e| CannotRun(format!("--write-scenario {}: {e}", path.display())))?;
            println!(
                "wrote the trial's scenario to {} (run it with `clean --scenario {}`)",
                path.display(),
                path.display()
            );
        }
        let rec = trials::run_trial(0, seed, &spec, &opts);
        println!("{}", serde_json::to_string(&rec)?);
        let s = report::summarise(std::slice::from_ref(&rec), &extra);
        print_summary(&s);
        return Ok(if rec.success { OK } else { MISSED });
    }
    let shard = check_args(&a)?;
    let mut setup = Setup {
        seed: a.seed,
        n: a.n,
        shard,
        spec: &spec,
        spec_path: a.spec.as_deref(),
        opts: &opts,
        stop: stop_words(&a),
    };
    let mut stopper = match (a.until_halfwidth, &a.baseline) {
        (Some(h), _) => Some(Stopper::new(Rule::HalfWidth(h))),
        (None, Some(b)) => {
            let (rule, cap) = paired_rule(&a, b, &BatchHeader::describe(&setup)?)?;
            setup.n = cap;
            Some(Stopper::new(rule))
        }
        (None, None) => None,
    };
    let header = BatchHeader::describe(&setup)?;
    let plan =
        BatchPlan { n: setup.n, seed: a.seed, jobs: a.jobs, out: a.out.clone(), resume: a.resume, shard, header };
    let earlier = batch::resumable(&plan)?;
    if let Some(s) = stopper.as_mut() {
        for r in &earlier.records {
            s.feed(r).map_err(|e| CannotRun(e.to_string()))?;
        }
    }
    let already = stopper.as_ref().is_some_and(|s| s.stopped_at.is_some());
    let (records, elapsed) = if already {
        println!("the stopping rule had already stopped on the trials in {}: nothing to run", a.out.display());
        (earlier.records, 0.0)
    } else {
        run_batch(&a, &plan, &opts, stopper.as_mut())?
    };
    finish(&a, shard, &records, elapsed, &extra, stopper.as_ref())
}

/// Runs the batch's pending trials, feeding `stopper`; every record of the shard, and the wall
/// time taken.
fn run_batch(
    a: &TrialsArgs,
    plan: &BatchPlan,
    opts: &kinect_grasp::task::RunOptions,
    mut stopper: Option<&mut Stopper>,
) -> anyhow::Result<(Vec<TrialRecord>, f64)> {
    let tty = std::io::stdout().is_terminal();
    let bar = tty.then(|| {
        let b = indicatif::ProgressBar::new(0);
        b.set_style(
            indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} trials  ETA {eta}  {msg}")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        b
    });
    let mut ok = 0usize;
    let mut refused: Option<kinect_grasp::trials::sequential::NotPaired> = None;
    let t0 = std::time::Instant::now();
    let mut progress = |done: usize, total: usize, rec: &TrialRecord| {
        ok += usize::from(rec.success);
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
                stage_word(rec),
                rec.wall_time_s,
                t0.elapsed().as_secs_f64()
            ),
        }
        match stopper.as_deref_mut().map(|s| s.feed(rec)) {
            Some(Ok(true)) => ControlFlow::Break(()),
            Some(Err(e)) => {
                refused = Some(e);
                ControlFlow::Break(())
            }
            _ => ControlFlow::Continue(()),
        }
    };
    let command = worker_command(a)?;
    // a trial's own wall-clock check comes between simulation steps; a worker still without an
    // answer a minute past that limit hangs inside one call, and is killed
    let limit = std::time::Duration::from_secs_f64(opts.wall_limit_s + 60.0);
    let new_runner = || -> batch::Runner<'_> {
        let mut w = worker::WorkerProcess::new(command.clone(), limit);
        Box::new(move |index, seed| w.run(index, seed))
    };
    let records = batch::run(plan, &new_runner, &mut progress)?;
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    if let Some(e) = refused {
        return Err(CannotRun(format!("--baseline: {e}")).into());
    }
    Ok((records, t0.elapsed().as_secs_f64()))
}

/// Writes the summary (named after the shard), prints it and the stopping rule's finding;
/// the exit code.
fn finish(
    a: &TrialsArgs,
    shard: (u64, u64),
    records: &[TrialRecord],
    elapsed: f64,
    extra: &str,
    stopper: Option<&Stopper>,
) -> anyhow::Result<u8> {
    let mut s = report::summarise(records, extra);
    if elapsed > 0.0 && !a.resume {
        s.trials_per_minute = records.len() as f64 / (elapsed / 60.0);
    }
    let dir = a
        .out
        .parent()
        .map(|p| p.to_path_buf())
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or_else(|| PathBuf::from("."));
    let stem = report::summary_stem(shard);
    report::write_summary(&dir, &stem, &s)?;
    let (page_name, prefix) = report::page_names(shard);
    let plots = report::write_plots(&dir, &prefix, records, &s)?;
    let header = batch::read_results(&a.out).ok().and_then(|r| r.header);
    let gallery_command = format!("kinect-grasp report {} --out {} --gallery 5", a.out.display(), dir.display());
    let page = super::report::page(header.as_ref(), &s, records, &plots, Default::default(), gallery_command)?;
    html::write(&dir.join(&page_name), &page)?;
    print_summary(&s);
    println!(
        "wrote {}, {}, {}",
        dir.join(format!("{stem}.json")).display(),
        dir.join(format!("{stem}.md")).display(),
        dir.join(&page_name).display()
    );
    let mut code = OK;
    if let Some(st) = stopper {
        println!("{}", st.report());
        let later = records.len() as u64 - st.trials.min(records.len() as u64);
        if later > 0 {
            println!(
                "{later} trials past those the rule read finished too (they were running when it stopped): they are in the file and the summary, not in the rule's figures"
            );
        }
        if let Rule::Decided { test, .. } = &st.rule
            && matches!(test.decided, Some((kinect_grasp::trials::sequential::Decision::Worse, _)))
        {
            code = MISSED;
        }
    }
    if let Some(p) = a.min_success
        && s.success_rate < p
    {
        println!("success rate {:.3} is below --min-success {p}", s.success_rate);
        code = MISSED;
    }
    Ok(code)
}
