//! Headless grasp trials at scale: a trial is one scenario drawn from a seeded distribution
//! ([`spec`]), run in closed loop and scored against the simulator's ground truth ([`scoring`],
//! kept apart from the pipeline). Batches run in parallel, append one JSON line per trial
//! ([`batch`]) after a header naming the batch ([`identity`]), and are summarised with Wilson
//! intervals and plots ([`report`]), compared pair by pair ([`compare`], [`stats`]) or run until
//! a sequential rule stops them ([`sequential`]).

pub mod batch;
pub mod compare;
pub mod gallery;
pub mod grasp_stats;
pub mod html;
pub mod identity;
pub mod record;
pub mod report;
pub mod scoring;
pub mod sequential;
pub mod sha256;
pub mod spec;
pub mod stats;
pub mod worker;

pub use batch::{BatchError, BatchPlan};
pub use identity::BatchHeader;
pub use record::{ObjectRecord, TrialRecord};
pub use spec::{SpecError, TrialSpec};

/// Seed of trial `index` of a batch: a SplitMix64 hash of the batch seed and the index, so any
/// trial can be replayed alone from its recorded seed.
pub fn trial_seed(batch_seed: u64, index: u64) -> u64 {
    use crate::math::{SPLITMIX64_GAMMA, splitmix64_mix};
    splitmix64_mix(batch_seed ^ index.wrapping_mul(SPLITMIX64_GAMMA).wrapping_add(0x6A09_E667_F3BC_C909))
}

/// Wilson score interval for `k` successes in `n` trials at 95% (z = 1.96).
pub fn wilson_interval(k: usize, n: usize) -> (f64, f64) {
    stats::wilson(k, n, 1.959_963_984_540_054)
}

/// Runs trial `index` with seed `seed`: draws its scenario from `spec`, runs it in closed loop and
/// scores it. Never panics: a crash inside is recorded as a failure with its message.
pub fn run_trial(index: u64, seed: u64, spec: &TrialSpec, opts: &crate::task::RunOptions) -> TrialRecord {
    let started = unix_now();
    let t0 = std::time::Instant::now();
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        let scn = spec.draw(seed).resolve();
        let mut scorer = scoring::Scorer::for_scenario(&scn);
        let report = crate::task::run(&scn, opts, &mut scorer);
        (scn, scorer, report)
    }));
    let crash = |msg: String| crash_record(index, seed, msg, started, t0.elapsed().as_secs_f64());
    match result {
        Ok((scn, scorer, Ok(report))) => record_of(index, seed, &scn, &scorer, &report, started),
        Ok((_, _, Err(e))) => crash(format!("could not run: {e}")),
        Err(p) => {
            let msg = p
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_else(|| "panic".into());
            crash(format!("panicked: {msg}"))
        }
    }
}

/// The record of a trial that did not run to its end: a crash, with its message.
pub(crate) fn crash_record(index: u64, seed: u64, msg: String, started_unix_s: f64, wall_time_s: f64) -> TrialRecord {
    TrialRecord {
        trial: index,
        seed,
        success: false,
        failure_stage: Some(crate::task::FailureStage::Crash),
        objects: vec![],
        unexpected_contacts: 0,
        contacts: vec![],
        sim_time_s: 0.0,
        wall_time_s,
        profile: Default::default(),
        started_unix_s,
        finished_unix_s: unix_now(),
        error: Some(msg),
    }
}

/// The record of a finished run.
pub fn record_of(
    index: u64,
    seed: u64,
    scn: &crate::task::Scenario,
    scorer: &scoring::Scorer,
    report: &crate::task::RunReport,
    started_unix_s: f64,
) -> TrialRecord {
    let objects = scorer.object_records(scn, report);
    let success = !objects.is_empty() && objects.iter().all(|o| o.in_bin);
    let failure_stage = if success { None } else { objects.iter().filter_map(|o| o.failure_stage).min() };
    TrialRecord {
        trial: index,
        seed,
        success,
        failure_stage: if success { None } else { failure_stage.or(Some(crate::task::FailureStage::Timeout)) },
        objects,
        unexpected_contacts: scorer.unexpected_count,
        contacts: scorer.unexpected.clone(),
        sim_time_s: report.sim_time_s,
        wall_time_s: report.wall_time_s,
        profile: report.profile,
        started_unix_s,
        finished_unix_s: unix_now(),
        error: None,
    }
}

pub(crate) fn unix_now() -> f64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_secs_f64()).unwrap_or(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilson_matches_reference_values() {
        // Reference: 490/500 -> (0.96356, 0.98912), the roots of (p - 0.98)^2 = z^2 p (1 - p) / 500
        // found by bisection; 0/10 -> upper = z^2 / (n + z^2).
        let (lo, hi) = wilson_interval(490, 500);
        assert!((lo - 0.96356).abs() < 2e-4 && (hi - 0.98912).abs() < 2e-4, "{lo} {hi}");
        let (lo, hi) = wilson_interval(0, 10);
        assert!(lo == 0.0 && (hi - 0.27753).abs() < 2e-4);
    }

    #[test]
    fn trial_seeds_differ_and_repeat() {
        assert_eq!(trial_seed(1, 5), trial_seed(1, 5));
        let s: std::collections::HashSet<u64> = (0..1000).map(|i| trial_seed(1, i)).collect();
        assert_eq!(s.len(), 1000);
        assert_ne!(trial_seed(1, 0), trial_seed(2, 0));
    }
}
