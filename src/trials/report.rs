//! Summaries of trial records: success rate with its Wilson 95% interval, failures by stage,
//! per object kind, error and timing percentiles, and plots a person reads faster than tables.

use super::batch::ResultsFile;
use super::identity::{BatchHeader, FieldDiff};
use super::record::TrialRecord;
use super::wilson_interval;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;

/// Percentiles of a sample.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct Percentiles {
    /// Sample size.
    pub n: usize,
    /// Median.
    pub median: Option<f64>,
    /// 95th percentile.
    pub p95: Option<f64>,
    /// Maximum.
    pub max: Option<f64>,
}

impl Percentiles {
    /// Of the finite values.
    pub fn of(values: &[f64]) -> Self {
        let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
        v.sort_by(f64::total_cmp);
        if v.is_empty() {
            return Self::default();
        }
        Self { n: v.len(), median: Some(percentile(&v, 0.5)), p95: Some(percentile(&v, 0.95)), max: v.last().copied() }
    }
}

/// The `p`-quantile (0..=1) of ascending `sorted` values by the nearest rank (the value at
/// index round((n − 1)·p)); NaN for no values. Every figure of the benches and reports uses it.
pub fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let k = ((sorted.len() - 1) as f64 * p.clamp(0.0, 1.0)).round() as usize;
    sorted[k.min(sorted.len() - 1)]
}

/// Success by object kind.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct KindStats {
    /// Objects of this kind.
    pub objects: usize,
    /// Of which in the bin.
    pub in_bin: usize,
    /// in_bin / objects.
    pub rate: f64,
}

/// A trial worth a look, with the command that replays it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Notable {
    /// Index.
    pub trial: u64,
    /// Seed.
    pub seed: u64,
    /// Failure stage or "ok".
    pub outcome: String,
    /// Wall time, s.
    pub wall_time_s: f64,
    /// Replay command.
    pub replay: String,
}

/// A failed object's cause, with the replay command of its trial.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CauseLine {
    /// Trial index.
    pub trial: u64,
    /// Object name.
    pub object: String,
    /// Its stage.
    pub stage: String,
    /// The cause's kind.
    pub kind: String,
    /// The cause in words.
    pub what: String,
    /// Replay command.
    pub replay: String,
}

/// How the robot touched what it did not mean to, over the trials.
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct ContactSummary {
    /// Contact episodes by what was touched (`target`, `neighbour`, `table`, `bin`, `other`).
    pub episodes_by_touched: BTreeMap<String, usize>,
    /// Trials with any robot contact on an object other than the one being handled.
    pub trials_touching_others: usize,
    /// Trials where such a contact moved the object more than 5 mm.
    pub trials_moving_others: usize,
    /// The most an object other than the one being handled was moved by a contact, m.
    pub max_other_moved_m: f64,
}

/// The summary of a set of trials.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    /// Trials.
    pub n: usize,
    /// Successful trials.
    pub successes: usize,
    /// successes / n.
    pub success_rate: f64,
    /// Wilson 95% interval, low end.
    pub wilson_low: f64,
    /// Wilson 95% interval, high end.
    pub wilson_high: f64,
    /// Failed trials by their first failing stage.
    pub failures_by_stage: BTreeMap<String, usize>,
    /// Failed objects by stage.
    pub object_failures_by_stage: BTreeMap<String, usize>,
    /// Success by object kind.
    pub per_kind: BTreeMap<String, KindStats>,
    /// Grasp-point detection error, m.
    pub detection_error_m: Percentiles,
    /// tcp error at the grasp point, m.
    pub tcp_error_grasp_m: Percentiles,
    /// tcp error at the throw point, m.
    pub tcp_error_throw_m: Percentiles,
    /// How far objects moved in the hand from the lift to the throw point, m.
    pub carry_slip_m: Percentiles,
    /// The objects' shift in the hand from the grasp point to the carry (closing and lift), m.
    #[serde(default)]
    pub lift_shift_m: Percentiles,
    /// Planning time per plan, ms.
    pub planning_ms: Percentiles,
    /// The objects' planned motions (reaches and throws) by the planner whose tree found them:
    /// `workspace` (the paper's), or `joint` where the workspace tree found nothing.
    pub motions_by_planner: BTreeMap<String, usize>,
    /// The grasps taken, by kind and face (`side end`, `side long`, `top top`, ...; `, tilted`
    /// when the approach was pitched down).
    pub grasps_by_kind: BTreeMap<String, usize>,
    /// Candidates planned for per grasp taken (the taken one included).
    pub candidates_tried: Percentiles,
    /// Why the candidates of the objects not in the bin were rejected, by class of reason
    /// ([`super::grasp_stats::rejection_class`]), each rejection counted.
    pub rejections_of_failed: BTreeMap<String, usize>,
    /// Wall time per trial, s.
    pub wall_time_s: Percentiles,
    /// Simulated seconds per wall second, per trial (one core each).
    pub real_time_factor: Percentiles,
    /// Whole-trial wall time over the floor of physics + depth rendering alone, per trial.
    pub overhead_ratio: Percentiles,
    /// Mean wall time by stage over the trials, s.
    pub mean_profile: crate::task::StageProfile,
    /// Unexpected arm/hand contacts over all trials.
    pub unexpected_contacts: usize,
    /// The unexpected contacts split by what they touched.
    pub contacts: ContactSummary,
    /// Failed objects by the kind of their cause.
    pub causes: BTreeMap<String, usize>,
    /// Each failed object's cause.
    pub failure_causes: Vec<CauseLine>,
    /// Trials per minute of wall clock (first start to last finish).
    pub trials_per_minute: f64,
    /// Failed trials (all) and the slowest ones.
    pub failed: Vec<Notable>,
    /// The five slowest trials.
    pub slowest: Vec<Notable>,
}

fn stage_name(s: &Option<crate::task::FailureStage>) -> String {
    s.map_or("ok", |s| s.as_str()).to_string()
}

/// Summarises records; `replay_extra` is appended to the replay commands (e.g. `--spec F`).
pub fn summarise(records: &[TrialRecord], replay_extra: &str) -> Summary {
    let n = records.len();
    let successes = records.iter().filter(|r| r.success).count();
    let (lo, hi) = wilson_interval(successes, n);
    let mut failures_by_stage = BTreeMap::new();
    let mut object_failures_by_stage = BTreeMap::new();
    let mut per_kind: BTreeMap<String, KindStats> = BTreeMap::new();
    let (mut det, mut tg, mut tt, mut plan, mut wall, mut rtf) = (vec![], vec![], vec![], vec![], vec![], vec![]);
    let mut slip = vec![];
    let mut shift = vec![];
    let mut overhead = vec![];
    let mut motions_by_planner: BTreeMap<String, usize> = BTreeMap::new();
    let mut grasps_by_kind: BTreeMap<String, usize> = BTreeMap::new();
    let mut rejections_of_failed: BTreeMap<String, usize> = BTreeMap::new();
    let mut tried = vec![];
    let mut mp = crate::task::StageProfile::default();
    let mut contacts = 0;
    let mut split = ContactSummary::default();
    let mut causes: BTreeMap<String, usize> = BTreeMap::new();
    let mut failure_causes = Vec::new();
    for r in records {
        if !r.success {
            *failures_by_stage.entry(stage_name(&r.failure_stage)).or_insert(0) += 1;
        }
        contacts += r.unexpected_contacts;
        let others: Vec<_> = r.contacts.iter().filter(|c| c.touched == super::record::Touched::Neighbour).collect();
        for c in &r.contacts {
            *split.episodes_by_touched.entry(c.touched.as_str().to_string()).or_insert(0) += c.episodes;
        }
        split.trials_touching_others += usize::from(!others.is_empty());
        let moved = others.iter().map(|c| c.moved_m).fold(0.0, f64::max);
        split.trials_moving_others += usize::from(moved > super::scoring::MOVED_M);
        split.max_other_moved_m = split.max_other_moved_m.max(moved);
        for o in r.objects.iter().filter(|o| !o.in_bin) {
            if let Some(c) = &o.cause {
                *causes.entry(c.kind.as_str().to_string()).or_insert(0) += 1;
                failure_causes.push(CauseLine {
                    trial: r.trial,
                    object: o.name.clone(),
                    stage: stage_name(&o.failure_stage),
                    kind: c.kind.as_str().to_string(),
                    what: c.what.clone(),
                    replay: format!("kinect-grasp trials --replay {}{}", r.seed, replay_extra),
                });
            }
        }
        wall.push(r.wall_time_s);
        if r.wall_time_s > 0.0 {
            rtf.push(r.sim_time_s / r.wall_time_s);
        }
        let floor = r.profile.physics_s + r.profile.render_s;
        if floor > 0.0 {
            overhead.push(r.wall_time_s / floor);
        }
        let p = &r.profile;
        mp.physics_s += p.physics_s;
        mp.render_s += p.render_s;
        mp.noise_s += p.noise_s;
        mp.detect_s += p.detect_s;
        mp.plan_s += p.plan_s;
        mp.gif_s += p.gif_s;
        mp.other_s += p.other_s;
        // frame counts are totals over the batch; the physics stages are summed, then averaged
        mp.depth_frames += p.depth_frames;
        mp.depth_frames_drawn += p.depth_frames_drawn;
        if let Some(ps) = &p.physics_stages {
            let m = mp.physics_stages.get_or_insert_with(Default::default);
            m.add(ps);
        }
        for o in &r.objects {
            let k = per_kind.entry(o.kind.clone()).or_default();
            k.objects += 1;
            if o.in_bin {
                k.in_bin += 1;
            } else {
                *object_failures_by_stage.entry(stage_name(&o.failure_stage)).or_insert(0) += 1;
            }
            det.extend(o.detection_error_m);
            tg.extend(o.tcp_error_grasp_m);
            tt.extend(o.tcp_error_throw_m);
            slip.extend(o.carry_slip_m);
            shift.extend(o.lift_shift_m);
            plan.extend(o.planning_ms.iter().copied());
            for k in &o.planners {
                *motions_by_planner.entry(k.clone()).or_insert(0) += 1;
            }
            for g in &o.grasps {
                let tilt = if g.tilt_deg > 0.0 && g.tilt_deg < 90.0 { ", tilted" } else { "" };
                *grasps_by_kind.entry(format!("{} {}{tilt}", g.kind.as_str(), g.face.as_str())).or_insert(0) += 1;
                tried.push(g.candidates_tried as f64);
            }
            if !o.in_bin {
                for line in &o.rejected {
                    *rejections_of_failed.entry(super::grasp_stats::rejection_class(line)).or_insert(0) += 1;
                }
            }
        }
    }
    let nf = n.max(1) as f64;
    for x in [
        &mut mp.physics_s,
        &mut mp.render_s,
        &mut mp.noise_s,
        &mut mp.detect_s,
        &mut mp.plan_s,
        &mut mp.gif_s,
        &mut mp.other_s,
    ] {
        *x /= nf;
    }
    let timed = records.iter().filter(|r| r.profile.physics_stages.is_some()).count();
    if let Some(m) = mp.physics_stages.as_mut() {
        m.scale(1.0 / timed.max(1) as f64);
    }
    for k in per_kind.values_mut() {
        k.rate = if k.objects > 0 { k.in_bin as f64 / k.objects as f64 } else { 0.0 };
    }
    let start = records.iter().map(|r| r.started_unix_s).filter(|t| *t > 0.0).fold(f64::INFINITY, f64::min);
    let end = records.iter().map(|r| r.finished_unix_s).fold(0.0, f64::max);
    let trials_per_minute = if end > start && start.is_finite() { n as f64 / ((end - start) / 60.0) } else { 0.0 };
    let notable = |r: &TrialRecord| Notable {
        trial: r.trial,
        seed: r.seed,
        outcome: if r.success { "ok".into() } else { stage_name(&r.failure_stage) },
        wall_time_s: r.wall_time_s,
        replay: format!("kinect-grasp trials --replay {}{}", r.seed, replay_extra),
    };
    let failed = records.iter().filter(|r| !r.success).map(notable).collect();
    let mut by_time: Vec<&TrialRecord> = records.iter().collect();
    by_time.sort_by(|a, b| b.wall_time_s.total_cmp(&a.wall_time_s));
    let slowest = by_time.iter().take(5).map(|r| notable(r)).collect();
    Summary {
        n,
        successes,
        success_rate: if n > 0 { successes as f64 / n as f64 } else { 0.0 },
        wilson_low: lo,
        wilson_high: hi,
        failures_by_stage,
        object_failures_by_stage,
        per_kind,
        detection_error_m: Percentiles::of(&det),
        tcp_error_grasp_m: Percentiles::of(&tg),
        tcp_error_throw_m: Percentiles::of(&tt),
        carry_slip_m: Percentiles::of(&slip),
        lift_shift_m: Percentiles::of(&shift),
        planning_ms: Percentiles::of(&plan),
        motions_by_planner,
        grasps_by_kind,
        candidates_tried: Percentiles::of(&tried),
        rejections_of_failed,
        wall_time_s: Percentiles::of(&wall),
        real_time_factor: Percentiles::of(&rtf),
        overhead_ratio: Percentiles::of(&overhead),
        mean_profile: mp,
        unexpected_contacts: contacts,
        contacts: split,
        causes,
        failure_causes,
        trials_per_minute,
        failed,
        slowest,
    }
}

fn mm(p: &Percentiles) -> String {
    match (p.median, p.p95, p.max) {
        (Some(a), Some(b), Some(c)) => format!("{:.1} / {:.1} / {:.1} mm (n = {})", a * 1e3, b * 1e3, c * 1e3, p.n),
        _ => "n/a".into(),
    }
}

/// The objects' motions by planner: `N workspace, M joint (x% joint)`.
pub fn planner_counts(s: &Summary) -> String {
    let get = |k: &str| s.motions_by_planner.get(k).copied().unwrap_or(0);
    let (w, j) = (get("workspace"), get("joint"));
    let share = if w + j > 0 { 100.0 * j as f64 / (w + j) as f64 } else { 0.0 };
    format!("{w} workspace, {j} joint ({share:.1}% joint)")
}

/// Markdown rendering of a summary.
pub fn to_markdown(s: &Summary) -> String {
    let mut o = String::new();
    o.push_str("# Grasp trials\n\n");
    o.push_str(&format!(
        "**Success: {} / {} = {:.1}%** (Wilson 95%: {:.1}% – {:.1}%)\n\n",
        s.successes,
        s.n,
        100.0 * s.success_rate,
        100.0 * s.wilson_low,
        100.0 * s.wilson_high
    ));
    o.push_str("| failed trials by stage | count |\n|---|---|\n");
    for (k, v) in &s.failures_by_stage {
        o.push_str(&format!("| {k} | {v} |\n"));
    }
    o.push_str("\n| object kind | objects | in bin | rate |\n|---|---|---|---|\n");
    for (k, v) in &s.per_kind {
        o.push_str(&format!("| {k} | {} | {} | {:.1}% |\n", v.objects, v.in_bin, 100.0 * v.rate));
    }
    o.push_str("\n| figure (median / p95 / max) | value |\n|---|---|\n");
    o.push_str(&format!("| detection error at the grasp point | {} |\n", mm(&s.detection_error_m)));
    o.push_str(&format!("| tcp error at the grasp point | {} |\n", mm(&s.tcp_error_grasp_m)));
    o.push_str(&format!("| tcp error at the throw point | {} |\n", mm(&s.tcp_error_throw_m)));
    o.push_str(&format!(
        "| object's shift in the hand, grasp point to carry (closing and lift) | {} |\n",
        mm(&s.lift_shift_m)
    ));
    o.push_str(&format!("| object's slip in the hand, lift to throw point | {} |\n", mm(&s.carry_slip_m)));
    if let (Some(a), Some(b)) = (s.planning_ms.median, s.planning_ms.p95) {
        o.push_str(&format!("| planning time | {a:.1} / {b:.1} ms |\n"));
    }
    if !s.motions_by_planner.is_empty() {
        o.push_str(&format!("| motions planned by the workspace / joint tree | {} |\n", planner_counts(s)));
    }
    if !s.grasps_by_kind.is_empty() {
        o.push_str(&format!("| grasps taken | {} |\n", super::grasp_stats::grasp_counts(s)));
    }
    if !s.rejections_of_failed.is_empty() {
        o.push_str(&format!(
            "| candidates of the failed objects, rejected by | {} |\n",
            super::grasp_stats::rejection_counts(s)
        ));
    }
    if let (Some(a), Some(b)) = (s.wall_time_s.median, s.wall_time_s.p95) {
        o.push_str(&format!("| wall time per trial | {a:.1} / {b:.1} s |\n"));
    }
    if let Some(a) = s.real_time_factor.median {
        o.push_str(&format!("| real-time factor per trial (one core) | {a:.1}x |\n"));
    }
    if let Some(a) = s.overhead_ratio.median {
        o.push_str(&format!("| trial wall time / (physics + depth rendering) | {a:.2} |\n"));
    }
    let p = &s.mean_profile;
    o.push_str(&format!(
        "| mean wall time by stage (s) | physics {:.2}, rendering {:.2}, noise {:.2}, detection {:.2}, planning {:.2}, gif {:.2}, other {:.2} |\n",
        p.physics_s, p.render_s, p.noise_s, p.detect_s, p.plan_s, p.gif_s, p.other_s
    ));
    if p.depth_frames > 0 {
        let reused = p.depth_frames.saturating_sub(p.depth_frames_drawn);
        let per_drawn = p.render_s * s.n as f64 / p.depth_frames_drawn.max(1) as f64;
        o.push_str(&format!(
            "| depth frames reused (nothing in view moved) / rendering per frame drawn | {reused} of {} ({:.1}%) / {:.2} ms |\n",
            p.depth_frames,
            100.0 * reused as f64 / p.depth_frames as f64,
            per_drawn * 1e3
        ));
    }
    if let Some(ps) = &p.physics_stages {
        o.push_str(&format!(
            "| mean physics time by MuJoCo stage (s) | solver {:.2}, collision {:.2} (broad {:.2}, narrow {:.2}), constraints made {:.2}, kinematics {:.2}, velocity {:.2}, actuation {:.2}, integration {:.2}; {:.0} steps |\n",
            ps.solver_s,
            ps.collision_broad_s + ps.collision_narrow_s,
            ps.collision_broad_s,
            ps.collision_narrow_s,
            ps.make_constraints_s,
            ps.kinematics_s,
            ps.velocity_s,
            ps.actuation_s,
            ps.advance_s,
            ps.steps as f64
        ));
    }
    o.push_str(&format!("| unexpected contacts | {} |\n", s.unexpected_contacts));
    let c = &s.contacts;
    let by: Vec<String> = c.episodes_by_touched.iter().map(|(k, v)| format!("{k} {v}")).collect();
    o.push_str(&format!("| unexpected contact episodes by what was touched | {} |\n", by.join(", ")));
    o.push_str(&format!(
        "| trials touching an object other than the one handled / moving one > 5 mm | {} / {} (most moved {:.1} mm) |\n",
        c.trials_touching_others,
        c.trials_moving_others,
        c.max_other_moved_m * 1e3
    ));
    o.push_str(&format!("| trials per minute | {:.2} |\n", s.trials_per_minute));
    if !s.failure_causes.is_empty() {
        o.push_str("\n## Failure causes\n\n| cause | objects |\n|---|---|\n");
        for (k, v) in &s.causes {
            o.push_str(&format!("| {k} | {v} |\n"));
        }
        o.push('\n');
        for c in &s.failure_causes {
            o.push_str(&format!(
                "- trial {} {} ({}, {}): {} — `{}`\n",
                c.trial, c.object, c.stage, c.kind, c.what, c.replay
            ));
        }
    }
    if !s.failed.is_empty() {
        o.push_str("\n## Failed trials\n\n");
        for f in &s.failed {
            o.push_str(&format!("- trial {} ({}): `{}`\n", f.trial, f.outcome, f.replay));
        }
    }
    o.push_str("\n## Slowest trials\n\n");
    for f in &s.slowest {
        o.push_str(&format!("- trial {} ({:.1} s, {}): `{}`\n", f.trial, f.wall_time_s, f.outcome, f.replay));
    }
    o
}

/// Errors merging or writing a report.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// A file could not be written.
    #[error("cannot write {path}: {message}")]
    Write {
        /// File.
        path: String,
        /// Message.
        message: String,
    },
    /// Two files to merge are of different batches.
    #[error("{second} is not of the batch of {first}: {diff}; report merges the shards of one batch only")]
    OtherBatch {
        /// The first file.
        first: String,
        /// The file that differs.
        second: String,
        /// The field (the first file's value first).
        diff: FieldDiff,
    },
    /// A trial is in two files (or twice in one).
    #[error("trial {trial} is in both {first} and {second}: report merges each trial once; drop the copy")]
    Duplicate {
        /// The trial's index.
        trial: u64,
        /// A file holding it.
        first: String,
        /// The other.
        second: String,
    },
}

/// The shards of one batch, merged.
#[derive(Debug, Clone, Default)]
pub struct Merged {
    /// The batch's header (the first file's; None when no file has one).
    pub header: Option<BatchHeader>,
    /// Every trial once, by index.
    pub records: Vec<TrialRecord>,
    /// What could not be checked, in words.
    pub notes: Vec<String>,
}

/// Merges results files (name, contents) of one batch: every header must agree but for the
/// shard index, every trial be in one file only, and the trials of a file without a header
/// carry the seeds of the batch's others.
pub fn merge(files: &[(String, ResultsFile)]) -> Result<Merged, ReportError> {
    let mut out = Merged::default();
    let mut first: Option<(&str, &BatchHeader)> = None;
    for (name, f) in files {
        match (&f.header, first) {
            (Some(h), None) => first = Some((name, h)),
            (Some(h), Some((fname, fh))) => {
                let count = (h.shard[1] != fh.shard[1]).then(|| FieldDiff {
                    field: "shard",
                    first: format!("{}/{}", fh.shard[0], fh.shard[1]),
                    second: format!("{}/{}", h.shard[0], h.shard[1]),
                });
                if let Some(diff) = fh.differences(h, false).into_iter().next().or(count) {
                    return Err(ReportError::OtherBatch { first: fname.into(), second: name.clone(), diff });
                }
            }
            (None, _) => out.notes.push(format!(
                "{name} has no batch header (written by an older kinect-grasp): its batch is unknown and is checked only by its trials' seeds"
            )),
        }
    }
    let mut seen: BTreeMap<u64, &str> = BTreeMap::new();
    for (name, f) in files {
        for r in &f.records {
            if let Some((fname, fh)) = first
                && f.header.is_none()
                && super::trial_seed(fh.seed, r.trial) != r.seed
            {
                let diff = FieldDiff {
                    field: "seed",
                    first: fh.seed.to_string(),
                    second: format!("a batch seed that gives trial {} the seed {}", r.trial, r.seed),
                };
                return Err(ReportError::OtherBatch { first: fname.into(), second: name.clone(), diff });
            }
            if let Some(other) = seen.insert(r.trial, name) {
                return Err(ReportError::Duplicate { trial: r.trial, first: other.into(), second: name.clone() });
            }
            out.records.push(r.clone());
        }
    }
    out.header = first.map(|(_, h)| h.clone());
    out.records.sort_by_key(|r| r.trial);
    if let Some(h) = &out.header {
        out.notes.extend(missing_note(h, &seen));
    }
    Ok(out)
}

/// For a sharded batch (always one of a fixed n: the stopping rules run unsharded), the trials
/// of 0..n that no file holds, in words; None when every one is there.
fn missing_note(h: &BatchHeader, seen: &BTreeMap<u64, &str>) -> Option<String> {
    let k = h.shard[1];
    if k < 2 {
        return None;
    }
    let missing: Vec<u64> = (0..h.n).filter(|t| !seen.contains_key(t)).collect();
    if missing.is_empty() {
        return None;
    }
    let shown: Vec<String> = missing.iter().take(10).map(|t| t.to_string()).collect();
    let more = if missing.len() > 10 { format!(" and {} more", missing.len() - 10) } else { String::new() };
    let shards: std::collections::BTreeSet<u64> = missing.iter().map(|t| t % k).collect();
    let shards: Vec<String> = shards.iter().map(|i| format!("{i}/{k}")).collect();
    Some(format!(
        "these files hold {} of the batch's {} trials: trials {}{more} are missing (shards {} unfinished or not given)",
        seen.len(),
        h.n,
        shown.join(", "),
        shards.join(", ")
    ))
}

/// The stem of a batch's summary files: `summary`, or `summary.shard-I-of-N` for a shard, so
/// that the shards of a batch written into one folder keep their own.
pub fn summary_stem(shard: (u64, u64)) -> String {
    if shard.1 > 1 { format!("summary.shard-{}-of-{}", shard.0, shard.1) } else { "summary".into() }
}

/// Writes `{stem}.json` and `{stem}.md` into `dir`.
pub fn write_summary(dir: &Path, stem: &str, s: &Summary) -> Result<(), ReportError> {
    let w = |name: &str, text: String| {
        let p = dir.join(name);
        std::fs::write(&p, text)
            .map_err(|e| ReportError::Write { path: p.display().to_string(), message: e.to_string() })
    };
    std::fs::create_dir_all(dir)
        .map_err(|e| ReportError::Write { path: dir.display().to_string(), message: e.to_string() })?;
    w(&format!("{stem}.json"), serde_json::to_string_pretty(s).unwrap_or_default())?;
    w(&format!("{stem}.md"), to_markdown(s))
}

/// The names of a batch's page and the prefix of its plots: `report.html` and none, or
/// `report.shard-I-of-N.html` and `shard-I-of-N.` for a shard (the shards of a batch written
/// into one folder keep their own).
pub fn page_names(shard: (u64, u64)) -> (String, String) {
    if shard.1 > 1 {
        let tag = format!("shard-{}-of-{}", shard.0, shard.1);
        (format!("report.{tag}.html"), format!("{tag}."))
    } else {
        ("report.html".into(), String::new())
    }
}

/// Writes the plots (file names after `prefix`): success by kind, a top-view map of successes
/// and failures, histograms of detection and tcp error. Their captions and paths.
pub fn write_plots(
    dir: &Path,
    prefix: &str,
    records: &[TrialRecord],
    s: &Summary,
) -> Result<Vec<(String, std::path::PathBuf)>, ReportError> {
    use crate::viz::plot;
    let e = |p: plot::PlotError| ReportError::Write { path: p.path, message: p.message };
    let mut written = Vec::new();
    let bars: Vec<(String, f64)> = s.per_kind.iter().map(|(k, v)| (format!("{k} ({})", v.objects), v.rate)).collect();
    let p = dir.join(format!("{prefix}success_by_kind.png"));
    plot::bar_chart(&p, "Objects in the bin, by kind", "fraction in bin", &bars).map_err(e)?;
    written.push(("Objects in the bin, by kind".to_string(), p));
    let pts: Vec<(f64, f64, bool)> =
        records.iter().flat_map(|r| r.objects.iter().map(|o| (o.x, o.y, o.in_bin))).collect();
    let p = dir.join(format!("{prefix}table_map.png"));
    use crate::task::scenario::{TABLE_X, TABLE_Y, served_region};
    let outlines = [[TABLE_X.0, TABLE_Y.0, TABLE_X.1, TABLE_Y.1], [-0.915, 0.415, -0.575, 0.755]];
    plot::top_view_map(
        &p,
        "Where objects were put (green: in bin, red: failed; shaded: served region)",
        &outlines,
        &served_region().served_rects(),
        &pts,
    )
    .map_err(e)?;
    written.push(("Where objects were put (green: in the bin, red: failed)".to_string(), p));
    let det: Vec<f64> =
        records.iter().flat_map(|r| r.objects.iter().filter_map(|o| o.detection_error_m.map(|x| x * 1e3))).collect();
    let p = dir.join(format!("{prefix}detection_error_hist.png"));
    plot::histogram(&p, "Grasp-point detection error", "error (mm)", &det, 20).map_err(e)?;
    written.push(("Grasp-point detection error".to_string(), p));
    let tcp: Vec<f64> = records
        .iter()
        .flat_map(|r| {
            r.objects.iter().flat_map(|o| [o.tcp_error_grasp_m, o.tcp_error_throw_m]).flatten().map(|x| x * 1e3)
        })
        .collect();
    let p = dir.join(format!("{prefix}tcp_error_hist.png"));
    plot::histogram(&p, "tcp error at the grasp and throw points", "error (mm)", &tcp, 20).map_err(e)?;
    written.push(("tcp error at the grasp and throw points".to_string(), p));
    Ok(written)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::trials::record::ObjectRecord;

    pub(crate) fn object(planners: &[&str]) -> ObjectRecord {
        ObjectRecord {
            name: "can".into(),
            kind: "cylinder".into(),
            x: -0.6,
            y: 0.0,
            yaw_deg: 0.0,
            in_bin: true,
            failure_stage: None,
            reason: None,
            detection_error_m: None,
            tcp_error_grasp_m: None,
            tcp_error_throw_m: None,
            carry_slip_m: None,
            lift_shift_m: None,
            planning_ms: planners.iter().map(|_| 1.0).collect(),
            planners: planners.iter().map(|s| s.to_string()).collect(),
            grasps: vec![],
            rejected: vec![],
            cause: None,
        }
    }

    pub(crate) fn trial(index: u64, objects: Vec<ObjectRecord>) -> TrialRecord {
        TrialRecord { objects, ..TrialRecord::blank(index, index, true) }
    }

    #[test]
    fn motions_are_counted_by_the_planner_that_found_them() {
        let records = [
            trial(0, vec![object(&["workspace", "workspace"]), object(&["workspace", "joint"])]),
            trial(1, vec![object(&["joint", "workspace", "workspace"])]),
        ];
        let s = summarise(&records, "");
        assert_eq!(s.motions_by_planner.get("workspace"), Some(&5));
        assert_eq!(s.motions_by_planner.get("joint"), Some(&2));
        assert_eq!(planner_counts(&s), "5 workspace, 2 joint (28.6% joint)");
        assert!(to_markdown(&s).contains("| motions planned by the workspace / joint tree | 5 workspace, 2 joint"));
        // records written before the field existed read as no motions, and print no row
        let old = summarise(&[trial(0, vec![object(&[])])], "");
        assert!(old.motions_by_planner.is_empty());
        assert!(!to_markdown(&old).contains("motions planned"));
    }

    #[test]
    fn shards_keep_their_own_summary_names() {
        assert_eq!(summary_stem((0, 1)), "summary");
        assert_eq!(summary_stem((1, 2)), "summary.shard-1-of-2");
    }

    #[test]
    fn merge_refuses_other_batches_and_copies_of_a_trial() {
        let shard = |i: u64, spec: &str| {
            let header = BatchHeader { shard: [i, 2], spec_sha256: spec.repeat(64), ..BatchHeader::example() };
            let records =
                (0..6).filter(|t| t % 2 == i).map(|t| TrialRecord::blank(t, crate::trials::trial_seed(5, t), true));
            ResultsFile { header: Some(header), records: records.collect(), torn_at: None }
        };
        let ok = merge(&[("a".into(), shard(0, "a")), ("b".into(), shard(1, "a"))]).expect("one batch");
        assert_eq!(ok.records.iter().map(|r| r.trial).collect::<Vec<_>>(), (0..6).collect::<Vec<_>>());
        let e = merge(&[("a".into(), shard(0, "a")), ("b".into(), shard(1, "b"))]).expect_err("other spec");
        assert!(e.to_string().starts_with("b is not of the batch of a: spec differs"), "{e}");
        let e = merge(&[("a".into(), shard(0, "a")), ("a2".into(), shard(0, "a"))]).expect_err("copy");
        assert!(e.to_string().contains("trial 0 is in both a and a2"), "{e}");
        // an old file without a header: merged with a note, if its seeds are the batch's
        let old = ResultsFile { header: None, ..shard(1, "a") };
        let m = merge(&[("a".into(), shard(0, "a")), ("old".into(), old.clone())]).expect("merges");
        assert!(m.notes[0].contains("old has no batch header"));
        let mut foreign = old;
        foreign.records[0].seed = 1;
        assert!(merge(&[("a".into(), shard(0, "a")), ("old".into(), foreign)]).is_err());
    }

    #[test]
    fn merge_names_the_trials_and_shards_a_sharded_batch_lacks() {
        let shard = |i: u64, upto: u64| {
            let header = BatchHeader { n: 12, shard: [i, 4], ..BatchHeader::example() };
            let records = (0..upto)
                .filter(|t| t % 4 == i)
                .map(|t| TrialRecord::blank(t, crate::trials::trial_seed(5, t), true))
                .collect();
            (format!("s{i}"), ResultsFile { header: Some(header), records, torn_at: None })
        };
        let all: Vec<_> = (0..4).map(|i| shard(i, 12)).collect();
        assert!(merge(&all).expect("one batch").notes.is_empty(), "every trial is there");
        // shard 2 stopped after its first trial, shard 3 not given
        let some = [shard(0, 12), shard(1, 12), shard(2, 3)];
        let m = merge(&some).expect("one batch");
        assert_eq!(
            m.notes,
            [
                "these files hold 7 of the batch's 12 trials: trials 3, 6, 7, 10, 11 are missing (shards 2/4, 3/4 unfinished or not given)"
            ]
        );
    }
}
