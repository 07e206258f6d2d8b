//! Two batches compared: did NEW grasp worse than BASE?
//!
//! Trials with the same index of two batches with the same batch seed and spec (up to the
//! fields that do not change the draw) are the same trial: the same seed, objects and
//! placements. Such batches are compared pair by pair: McNemar's exact test on the discordant
//! pairs and Newcombe's interval for the paired difference ([`super::stats`]), and the changed
//! trials listed with their replay commands. Other batches (another seed, a spec that draws
//! other trials, a pair whose objects differ) are compared as two independent samples
//! (Fisher's exact test, Newcombe's unpaired interval), and the output says so.

use super::identity::{BatchHeader, FieldDiff};
use super::record::TrialRecord;
use super::stats::{self, PairedTable};
use serde::Serialize;
use std::collections::{BTreeMap, BTreeSet};

/// One batch to compare.
#[derive(Debug, Clone, Copy)]
pub struct Input<'a> {
    /// Its results file, as named on the command line.
    pub file: &'a str,
    /// Its header (None for a file written before batches had one).
    pub header: Option<&'a BatchHeader>,
    /// Its records.
    pub records: &'a [TrialRecord],
}

/// One side's success rate over the trials compared.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Side {
    /// Results file.
    pub file: String,
    /// Trials compared.
    pub trials: usize,
    /// Of which successes.
    pub successes: usize,
    /// successes / trials.
    pub rate: f64,
    /// Wilson interval at the comparison's confidence, low end.
    pub wilson_low: f64,
    /// See `wilson_low`.
    pub wilson_high: f64,
}

/// How the two batches were compared.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "design", rename_all = "snake_case")]
pub enum Design {
    /// Trial by trial.
    Paired {
        /// Pairs.
        pairs: usize,
        /// Trials only BASE ran (left out).
        base_only: usize,
        /// Trials only NEW ran (left out).
        new_only: usize,
    },
    /// As two independent samples.
    Unpaired {
        /// Why the trials are not pairs.
        reason: String,
    },
}

/// Objects of one kind in the bin, both sides.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct KindChange {
    /// Object kind.
    pub kind: String,
    /// BASE's objects of this kind, and how many went in the bin.
    pub base: [usize; 2],
    /// NEW's.
    pub new: [usize; 2],
    /// NEW's rate minus BASE's, points.
    pub change_points: f64,
}

/// A count on both sides (failed trials by stage, failed objects by cause).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CountChange {
    /// Stage, or stage and cause.
    pub what: String,
    /// BASE's count.
    pub base: usize,
    /// NEW's count.
    pub new: usize,
}

/// A pair whose outcome changed.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Changed {
    /// Index.
    pub trial: u64,
    /// Seed.
    pub seed: u64,
    /// BASE's outcome (`ok` or the failing stage).
    pub base: String,
    /// NEW's.
    pub new: String,
    /// Success on one side only.
    pub discordant: bool,
    /// Command replaying BASE's trial.
    pub replay_base: String,
    /// Command replaying NEW's trial.
    pub replay_new: String,
}

/// The comparison, as `compare.json` holds it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Comparison {
    /// BASE.
    pub base: Side,
    /// NEW.
    pub new: Side,
    /// Paired or not, and why.
    #[serde(flatten)]
    pub design: Design,
    /// Fields in which NEW's batch header differs from BASE's.
    pub identity_differences: Vec<FieldDiff>,
    /// What the headers cannot tell (a file without one), in words.
    pub identity_notes: Vec<String>,
    /// Significance level.
    pub alpha: f64,
    /// Paired table (first = NEW, second = BASE), paired comparisons only.
    pub table: Option<PairedTable>,
    /// The test: McNemar's exact, or Fisher's exact.
    pub test: String,
    /// Two-sided p.
    pub p_two_sided: f64,
    /// One-sided p against "NEW is worse".
    pub p_new_worse: f64,
    /// NEW's rate minus BASE's.
    pub difference: f64,
    /// Newcombe interval of the difference at confidence 1 - alpha.
    pub difference_low: f64,
    /// See `difference_low`.
    pub difference_high: f64,
    /// The interval's method.
    pub interval: String,
    /// NEW is significantly worse at `alpha`: two-sided p <= alpha and a lower rate.
    pub new_significantly_worse: bool,
    /// In words.
    pub verdict: String,
    /// Objects in the bin by kind.
    pub per_kind: Vec<KindChange>,
    /// Failed trials by first failing stage.
    pub per_stage: Vec<CountChange>,
    /// Failed objects by stage and cause (numbers in the cause replaced by `#`).
    pub per_cause: Vec<CountChange>,
    /// Pairs whose outcome changed (paired comparisons only), discordant first.
    pub changed: Vec<Changed>,
}

fn outcome(r: &TrialRecord) -> String {
    if r.success { "ok".into() } else { r.failure_stage.map_or("failed", |s| s.as_str()).into() }
}

/// The command that replays `seed` of the batch `header` describes.
pub fn replay_command(header: Option<&BatchHeader>, seed: u64) -> String {
    let mut c = format!("kinect-grasp trials --replay {seed}");
    if let Some(h) = header {
        if let Some(p) = &h.spec_path {
            c.push_str(&format!(" --spec {p}"));
        }
        if !std::path::Path::new(&h.scene_path).ends_with("scenes/table_clearing.xml") {
            c.push_str(&format!(" --scene {}", h.scene_path));
        }
        if !std::path::Path::new(&h.calibration_path).ends_with("scenes/kinect_calibration.toml") {
            c.push_str(&format!(" --calib {}", h.calibration_path));
        }
    }
    c
}

/// Whether two records are the same trial: the same seed, and (when both ran) the same objects
/// put at the same places.
pub(crate) fn same_trial(a: &TrialRecord, b: &TrialRecord) -> bool {
    let crashed = |r: &TrialRecord| r.error.is_some() && r.objects.is_empty();
    let place = |r: &TrialRecord| -> Vec<(String, String, u64, u64, u64)> {
        r.objects
            .iter()
            .map(|o| (o.name.clone(), o.kind.clone(), o.x.to_bits(), o.y.to_bits(), o.yaw_deg.to_bits()))
            .collect()
    };
    a.seed == b.seed && (crashed(a) || crashed(b) || place(a) == place(b))
}

/// How the trials of two batches pair up.
enum Pairing {
    /// The trial indices both have, ascending: the same trials.
    Paired(Vec<u64>),
    /// Why they cannot be paired, in words.
    Unpaired(String),
}

/// Why the trials of `base` and `new` cannot be paired, or the indices they share.
fn pairing(base: &Input<'_>, new: &Input<'_>) -> Pairing {
    if let (Some(b), Some(n)) = (base.header, new.header) {
        if b.seed != n.seed {
            return Pairing::Unpaired(format!(
                "the batch seeds differ ({} against {}): the trials are other trials",
                b.seed, n.seed
            ));
        }
        if !b.same_draws(n) {
            let f = b.spec_fields_differing(n);
            return Pairing::Unpaired(format!("the specs draw different trials (they differ in {})", f.join(", ")));
        }
    }
    let by_index: BTreeMap<u64, &TrialRecord> = base.records.iter().map(|r| (r.trial, r)).collect();
    let mut common = Vec::new();
    for r in new.records {
        if let Some(b) = by_index.get(&r.trial) {
            if !same_trial(b, r) {
                return Pairing::Unpaired(format!(
                    "trial {} differs in its seed or its objects ({} against {}): the batches draw different trials",
                    r.trial, b.seed, r.seed
                ));
            }
            common.push(r.trial);
        }
    }
    if common.is_empty() {
        return Pairing::Unpaired("the two files have no trial index in common".into());
    }
    common.sort_unstable();
    Pairing::Paired(common)
}

fn side(file: &str, records: &[&TrialRecord], z: f64) -> Side {
    let successes = records.iter().filter(|r| r.success).count();
    let (wilson_low, wilson_high) = stats::wilson(successes, records.len(), z);
    Side {
        file: file.to_string(),
        trials: records.len(),
        successes,
        rate: if records.is_empty() { 0.0 } else { successes as f64 / records.len() as f64 },
        wilson_low,
        wilson_high,
    }
}

/// A failure's cause without its numbers (signs and decimals included), so that causes group.
fn cause(stage: &str, reason: Option<&str>) -> String {
    let mut out = format!("{stage}: ");
    let mut in_number = false;
    let mut chars = reason.unwrap_or("").chars().peekable();
    while let Some(ch) = chars.next() {
        let next_digit = chars.peek().is_some_and(|c| c.is_ascii_digit());
        let digit = ch.is_ascii_digit() || (in_number && ch == '.') || (ch == '-' && next_digit);
        if digit && !in_number {
            out.push('#');
        } else if !digit {
            out.push(ch);
        }
        in_number = digit;
    }
    out
}

fn kinds(base: &[&TrialRecord], new: &[&TrialRecord]) -> Vec<KindChange> {
    let mut m: BTreeMap<String, ([usize; 2], [usize; 2])> = BTreeMap::new();
    for (records, is_new) in [(base, false), (new, true)] {
        for o in records.iter().flat_map(|r| &r.objects) {
            let e = m.entry(o.kind.clone()).or_default();
            let c = if is_new { &mut e.1 } else { &mut e.0 };
            c[0] += 1;
            c[1] += usize::from(o.in_bin);
        }
    }
    let rate = |c: [usize; 2]| if c[0] > 0 { c[1] as f64 / c[0] as f64 } else { 0.0 };
    m.into_iter()
        .map(|(kind, (b, n))| KindChange { kind, base: b, new: n, change_points: 100.0 * (rate(n) - rate(b)) })
        .collect()
}

fn counts(base: &[&TrialRecord], new: &[&TrialRecord], key: impl Fn(&TrialRecord) -> Vec<String>) -> Vec<CountChange> {
    let mut m: BTreeMap<String, [usize; 2]> = BTreeMap::new();
    for (records, i) in [(base, 0), (new, 1)] {
        for k in records.iter().flat_map(|r| key(r)) {
            m.entry(k).or_default()[i] += 1;
        }
    }
    m.into_iter().map(|(what, [base, new])| CountChange { what, base, new }).collect()
}

fn changed(base: &Input<'_>, new: &Input<'_>, pairs: &[(&TrialRecord, &TrialRecord)]) -> Vec<Changed> {
    let mut out: Vec<Changed> = pairs
        .iter()
        .filter(|(b, n)| b.success != n.success || b.failure_stage != n.failure_stage)
        .map(|(b, n)| Changed {
            trial: n.trial,
            seed: n.seed,
            base: outcome(b),
            new: outcome(n),
            discordant: b.success != n.success,
            replay_base: replay_command(base.header, b.seed),
            replay_new: replay_command(new.header, n.seed),
        })
        .collect();
    out.sort_by_key(|c| (!c.discordant, c.trial));
    out
}

fn identity(base: &Input<'_>, new: &Input<'_>) -> (Vec<FieldDiff>, Vec<String>) {
    let mut notes = Vec::new();
    for (name, i) in [("BASE", base), ("NEW", new)] {
        if i.header.is_none() {
            notes.push(format!(
                "{name} ({}) has no batch header (written by an older kinect-grasp): its batch is unknown, and its trials are paired by index only where their seeds and objects agree",
                i.file
            ));
        }
    }
    let diffs = match (base.header, new.header) {
        (Some(b), Some(n)) => {
            if b.spec_sha256 != n.spec_sha256 {
                let fields = b.spec_fields_differing(n);
                notes.push(if fields.is_empty() {
                    "the specs' texts read the same to this program (their stored hashes differ: the two programs write a spec's canonical form differently)".to_string()
                } else {
                    format!("the specs differ in: {}", fields.join(", "))
                });
            }
            b.differences(n, true)
        }
        _ => Vec::new(),
    };
    (diffs, notes)
}

fn verdict(c: &Comparison) -> String {
    let level = format!("at α = {}", c.alpha);
    if c.table.is_some_and(|t| t.first_only + t.second_only == 0) {
        return format!("no pair changed outcome: the same on these {} trials (p = 1)", c.base.trials);
    }
    if c.new_significantly_worse {
        format!("NEW is worse {level}: {:+.1} points (p = {})", 100.0 * c.difference, stats::format_p(c.p_two_sided))
    } else if c.p_two_sided <= c.alpha {
        format!("NEW is better {level}: {:+.1} points (p = {})", 100.0 * c.difference, stats::format_p(c.p_two_sided))
    } else {
        format!(
            "no significant difference {level} ({:+.1} points, p = {})",
            100.0 * c.difference,
            stats::format_p(c.p_two_sided)
        )
    }
}

/// Compares NEW against BASE at significance level `alpha`.
pub fn compare(base: &Input<'_>, new: &Input<'_>, alpha: f64) -> Comparison {
    let z = stats::z_two_sided(alpha);
    let (identity_differences, identity_notes) = identity(base, new);
    let pairs_of = |common: &[u64]| -> Vec<(&TrialRecord, &TrialRecord)> {
        let want: BTreeSet<u64> = common.iter().copied().collect();
        let b: BTreeMap<u64, &TrialRecord> =
            base.records.iter().filter(|r| want.contains(&r.trial)).map(|r| (r.trial, r)).collect();
        new.records.iter().filter_map(|n| b.get(&n.trial).map(|b| (*b, n))).collect()
    };
    let (design, b_recs, n_recs, pairs) = match pairing(base, new) {
        Pairing::Paired(common) => {
            let pairs = pairs_of(&common);
            let design = Design::Paired {
                pairs: pairs.len(),
                base_only: base.records.len() - pairs.len(),
                new_only: new.records.len() - pairs.len(),
            };
            let (b, n): (Vec<&TrialRecord>, Vec<&TrialRecord>) = pairs.iter().copied().unzip();
            (design, b, n, pairs)
        }
        Pairing::Unpaired(reason) => {
            (Design::Unpaired { reason }, base.records.iter().collect(), new.records.iter().collect(), vec![])
        }
    };
    let (bs, ns) = (side(base.file, &b_recs, z), side(new.file, &n_recs, z));
    let (table, test, p2, p_worse, (d, lo, hi), interval) = if matches!(design, Design::Paired { .. }) {
        let count =
            |f: &dyn Fn(bool, bool) -> bool| pairs.iter().filter(|(b, n)| f(b.success, n.success)).count() as u64;
        let t = PairedTable {
            both: count(&|b, n| b && n),
            first_only: count(&|b, n| !b && n),
            second_only: count(&|b, n| b && !n),
            neither: count(&|b, n| !b && !n),
        };
        let m = stats::mcnemar_exact(t.second_only, t.first_only);
        let ci = stats::newcombe_paired(&t, z);
        (Some(t), "McNemar's exact test", m.p_two_sided, m.p_b_greater, ci, "Newcombe (1998) paired, method 10")
    } else {
        let f = stats::fisher_exact(bs.successes as u64, bs.trials as u64, ns.successes as u64, ns.trials as u64);
        let ci = stats::newcombe_unpaired(ns.successes, ns.trials, bs.successes, bs.trials, z);
        (
            None,
            "Fisher's exact test (unpaired)",
            f.p_two_sided,
            f.p_first_greater,
            ci,
            "Newcombe (1998) unpaired, method 10",
        )
    };
    let stage = |r: &TrialRecord| if r.success { vec![] } else { vec![outcome(r)] };
    let object_causes = |r: &TrialRecord| -> Vec<String> {
        r.objects
            .iter()
            .filter(|o| !o.in_bin)
            .map(|o| cause(o.failure_stage.map_or("failed", |s| s.as_str()), o.reason.as_deref()))
            .chain(r.error.as_deref().map(|e| cause("crash", Some(e))))
            .collect()
    };
    let mut c = Comparison {
        per_kind: kinds(&b_recs, &n_recs),
        per_stage: counts(&b_recs, &n_recs, stage),
        per_cause: counts(&b_recs, &n_recs, object_causes),
        changed: changed(base, new, &pairs),
        base: bs,
        new: ns,
        design,
        identity_differences,
        identity_notes,
        alpha,
        table,
        test: test.into(),
        p_two_sided: p2,
        p_new_worse: p_worse,
        difference: d,
        difference_low: lo,
        difference_high: hi,
        interval: interval.into(),
        new_significantly_worse: p2 <= alpha && d < 0.0,
        verdict: String::new(),
    };
    c.verdict = verdict(&c);
    c
}

fn pct(x: f64) -> String {
    format!("{:.1}%", 100.0 * x)
}

/// The comparison in words, as `compare` prints it and `compare.md` holds it.
pub fn to_markdown(c: &Comparison) -> String {
    let mut o = String::from("# Comparison\n\n");
    let conf = format!("{:.0}%", 100.0 * (1.0 - c.alpha));
    for (name, s) in [("BASE", &c.base), ("NEW", &c.new)] {
        o.push_str(&format!(
            "- {name} `{}`: {} / {} = {} (Wilson {conf}: {} .. {})\n",
            s.file,
            s.successes,
            s.trials,
            pct(s.rate),
            pct(s.wilson_low),
            pct(s.wilson_high)
        ));
    }
    match &c.design {
        Design::Paired { pairs, base_only, new_only } => {
            o.push_str(&format!("\n**Paired** on {pairs} trials (the same seeds, objects and placements)"));
            if base_only + new_only > 0 {
                o.push_str(&format!("; left out: {base_only} trials BASE alone ran, {new_only} NEW alone ran"));
            }
            o.push_str(".\n");
        }
        Design::Unpaired { reason } => {
            o.push_str(&format!(
                "\n**Unpaired**: {reason}; compared as two independent samples, which needs larger differences to tell them apart.\n"
            ));
        }
    }
    if c.identity_differences.is_empty() && c.identity_notes.is_empty() {
        o.push_str("\nThe two batch headers agree in every field.\n");
    } else {
        o.push('\n');
    }
    for d in &c.identity_differences {
        o.push_str(&format!("- NEW's batch: {d}\n"));
    }
    for n in &c.identity_notes {
        o.push_str(&format!("- {n}\n"));
    }
    if let Some(t) = &c.table {
        o.push_str(&format!(
            "\n| | NEW ok | NEW failed |\n|---|---|---|\n| **BASE ok** | {} | {} |\n| **BASE failed** | {} | {} |\n",
            t.both, t.second_only, t.first_only, t.neither
        ));
    }
    o.push_str(&format!(
        "\n{}: p = {} (two-sided), {} (one-sided, NEW worse). Difference NEW - BASE: {:+.1} points, {conf} interval {:+.1} .. {:+.1} ({}).\n\n**{}**\n",
        c.test,
        stats::format_p(c.p_two_sided),
        stats::format_p(c.p_new_worse),
        100.0 * c.difference,
        100.0 * c.difference_low,
        100.0 * c.difference_high,
        c.interval,
        c.verdict
    ));
    o.push_str("\n| object kind | BASE in bin | NEW in bin | change |\n|---|---|---|---|\n");
    for k in &c.per_kind {
        o.push_str(&format!(
            "| {} | {} / {} | {} / {} | {:+.1} points |\n",
            k.kind, k.base[1], k.base[0], k.new[1], k.new[0], k.change_points
        ));
    }
    for (title, rows) in [("failed trials by stage", &c.per_stage), ("failed objects by cause", &c.per_cause)] {
        if !rows.is_empty() {
            o.push_str(&format!("\n| {title} | BASE | NEW |\n|---|---|---|\n"));
            for r in rows.iter() {
                o.push_str(&format!("| {} | {} | {} |\n", r.what.replace('|', "/"), r.base, r.new));
            }
        }
    }
    if !c.changed.is_empty() {
        o.push_str("\n## Trials that changed\n\n");
        for ch in &c.changed {
            o.push_str(&format!(
                "- trial {} seed {}: BASE {} -> NEW {}{}\n  - BASE: `{}`\n  - NEW: `{}`\n",
                ch.trial,
                ch.seed,
                ch.base,
                ch.new,
                if ch.discordant { "" } else { " (both failed)" },
                ch.replay_base,
                ch.replay_new
            ));
        }
    }
    o
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::task::FailureStage;
    use crate::trials::record::ObjectRecord;

    fn rec(trial: u64, success: bool) -> TrialRecord {
        let seed = crate::trials::trial_seed(5, trial);
        let object = ObjectRecord {
            name: "chips_can_0".into(),
            kind: "cylinder".into(),
            x: -0.6 - 0.001 * trial as f64,
            y: 0.0,
            yaw_deg: 0.0,
            in_bin: success,
            failure_stage: (!success).then_some(FailureStage::Grasp),
            reason: (!success).then(|| format!("closed on air at {} mm", trial)),
            detection_error_m: None,
            tcp_error_grasp_m: None,
            tcp_error_throw_m: None,
            carry_slip_m: None,
            lift_shift_m: None,
            planning_ms: vec![],
            planners: vec![],
            grasps: vec![],
            rejected: vec![],
            cause: None,
        };
        TrialRecord {
            failure_stage: (!success).then_some(FailureStage::Grasp),
            objects: vec![object],
            ..TrialRecord::blank(trial, seed, success)
        }
    }

    fn input<'a>(records: &'a [TrialRecord], header: Option<&'a BatchHeader>) -> Input<'a> {
        Input { file: "x.jsonl", header, records }
    }

    #[test]
    fn the_same_trials_twice_have_no_discordant_pairs() {
        let a: Vec<TrialRecord> = (0..50).map(|i| rec(i, i % 10 != 3)).collect();
        let h = BatchHeader::example();
        let c = compare(&input(&a, Some(&h)), &input(&a, Some(&h)), 0.05);
        assert_eq!(c.design, Design::Paired { pairs: 50, base_only: 0, new_only: 0 });
        assert_eq!(c.p_two_sided, 1.0);
        assert!(!c.new_significantly_worse && c.changed.is_empty());
        assert!(c.verdict.contains("no pair changed outcome"), "{}", c.verdict);
        assert!(to_markdown(&c).contains("agree in every field"));
    }

    #[test]
    fn a_worse_batch_is_found_and_its_changed_seeds_listed() {
        let base: Vec<TrialRecord> = (0..200).map(|i| rec(i, i % 50 != 0)).collect();
        // 12 trials that BASE passed fail in NEW, one that BASE failed passes
        let new: Vec<TrialRecord> =
            (0..200).map(|i| rec(i, if i % 16 == 1 && i < 190 { false } else { i % 50 != 0 || i == 100 })).collect();
        let c = compare(&input(&base, None), &input(&new, None), 0.05);
        let t = c.table.expect("paired");
        assert_eq!((t.second_only, t.first_only), (12, 1));
        // McNemar exact: 2 P(X <= 1 | 13) = 28 / 8192
        assert!((c.p_two_sided - 28.0 / 8192.0).abs() < 1e-12, "{}", c.p_two_sided);
        assert!(c.new_significantly_worse && c.difference < 0.0 && c.difference_high < 0.0);
        assert_eq!(c.changed.len(), 13);
        assert!(c.changed.iter().take(13).all(|ch| ch.discordant));
        assert_eq!(c.changed[0].replay_new, format!("kinect-grasp trials --replay {}", c.changed[0].seed));
        assert_eq!(c.per_stage[0].what, "grasp");
        assert_eq!((c.per_stage[0].base, c.per_stage[0].new), (4, 15));
        // numbers in causes are masked so that the causes group
        assert!(c.per_cause.iter().any(|r| r.what == "grasp: closed on air at # mm"), "{:?}", c.per_cause);
        assert_eq!(cause("throw_miss", Some("ended at -0.61, 0.2, -1e-3 m")), "throw_miss: ended at #, #, #e# m");
        assert_eq!(c.identity_notes.len(), 2, "both files without a header, said");
    }

    #[test]
    fn other_seeds_or_draws_are_compared_unpaired_and_said_so() {
        let a: Vec<TrialRecord> = (0..30).map(|i| rec(i, true)).collect();
        let h5 = BatchHeader::example();
        let h6 = BatchHeader { seed: 6, ..BatchHeader::example() };
        let c = compare(&input(&a, Some(&h5)), &input(&a, Some(&h6)), 0.05);
        let Design::Unpaired { reason } = &c.design else { panic!("unpaired") };
        assert!(reason.contains("batch seeds differ (5 against 6)"), "{reason}");
        assert!(c.test.contains("Fisher") && c.table.is_none() && c.changed.is_empty());
        assert!(to_markdown(&c).contains("**Unpaired**"));
        // a spec that puts objects elsewhere
        let hs =
            BatchHeader { draw_sha256: "9".repeat(64), spec: "clearance_m = 0.05\n".into(), ..BatchHeader::example() };
        let c = compare(&input(&a, Some(&h5)), &input(&a, Some(&hs)), 0.05);
        assert!(matches!(&c.design, Design::Unpaired { reason } if reason.contains("clearance_m")), "{:?}", c.design);
        // without headers, a pair whose objects differ
        let mut moved = a.clone();
        moved[3].objects[0].x += 0.01;
        let c = compare(&input(&a, None), &input(&moved, None), 0.05);
        assert!(matches!(&c.design, Design::Unpaired { reason } if reason.contains("trial 3")), "{:?}", c.design);
    }

    #[test]
    fn a_shorter_new_batch_is_paired_on_the_trials_both_ran() {
        let base: Vec<TrialRecord> = (0..40).map(|i| rec(i, true)).collect();
        let new: Vec<TrialRecord> = (0..25).map(|i| rec(i, true)).collect();
        let c = compare(&input(&base, None), &input(&new, None), 0.05);
        assert_eq!(c.design, Design::Paired { pairs: 25, base_only: 15, new_only: 0 });
        assert_eq!(c.base.trials, 25);
    }
}
