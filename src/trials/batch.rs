//! Batches: trials in parallel (each worker owns its simulator and renderer), one JSON line
//! per finished trial appended, flushed and fsync'd, so a kill loses at most the trials in
//! flight; `resume` skips trials already in the file; `shard I/N` runs indices ≡ I (mod N).

use super::record::TrialRecord;
use std::collections::BTreeSet;
use std::io::{BufRead, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc;

/// Errors of a batch (broken input or output, never a trial outcome).
#[derive(Debug, thiserror::Error)]
pub enum BatchError {
    /// The results file cannot be read or written.
    #[error("results file {path}: {message}")]
    Io {
        /// File.
        path: PathBuf,
        /// OS message.
        message: String,
    },
    /// An existing results file holds lines that are not trial records.
    #[error("results file {path}, line {line}: not a trial record ({message}); use another --out or remove the file")]
    Corrupt {
        /// File.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// Parser message.
        message: String,
    },
}

/// What to run.
#[derive(Debug, Clone)]
pub struct BatchPlan {
    /// Trials in the batch (indices 0..n).
    pub n: u64,
    /// Batch seed.
    pub seed: u64,
    /// Workers, one thread each (with [`super::worker::WorkerProcess`], one process each).
    pub jobs: usize,
    /// Results file (JSONL).
    pub out: PathBuf,
    /// Skip trials already in `out`.
    pub resume: bool,
    /// Shard (index, count).
    pub shard: (u64, u64),
}

/// Reads the records of a results file; a torn last line (a kill mid-write) is dropped and
/// reported through the second value (byte length to truncate to).
pub fn read_records(path: &Path) -> Result<(Vec<TrialRecord>, Option<u64>), BatchError> {
    let f = match std::fs::File::open(path) {
        Ok(f) => f,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok((Vec::new(), None)),
        Err(e) => return Err(BatchError::Io { path: path.to_path_buf(), message: e.to_string() }),
    };
    let mut out = Vec::new();
    let mut good_len: u64 = 0;
    let mut reader = std::io::BufReader::new(f);
    let mut line = String::new();
    let mut k = 0;
    loop {
        line.clear();
        let n = reader
            .read_line(&mut line)
            .map_err(|e| BatchError::Io { path: path.to_path_buf(), message: e.to_string() })?;
        if n == 0 {
            break;
        }
        k += 1;
        let complete = line.ends_with('\n');
        let text = line.trim();
        if text.is_empty() {
            good_len += n as u64;
            continue;
        }
        if !complete {
            // a torn final line: the batch was killed while writing it
            return Ok((out, Some(good_len)));
        }
        match serde_json::from_str::<TrialRecord>(text) {
            Ok(r) => {
                out.push(r);
                good_len += n as u64;
            }
            Err(e) => {
                return Err(BatchError::Corrupt { path: path.to_path_buf(), line: k, message: e.to_string() });
            }
        }
    }
    Ok((out, None))
}

/// The trial indices this shard must still run.
pub fn pending(plan: &BatchPlan, done: &BTreeSet<u64>) -> Vec<u64> {
    let (i, m) = plan.shard;
    (0..plan.n).filter(|t| t % m == i).filter(|t| !done.contains(t)).collect()
}

/// Progress callback: (finished so far, total to run, record just finished).
pub type Progress<'a> = dyn FnMut(usize, usize, &TrialRecord) + 'a;

/// One worker's trial runner: `(index, seed) → record`, never failing (a trial that cannot
/// run is a record with its reason). It may own state, such as a worker process
/// ([`super::worker::WorkerProcess`]).
pub type Runner<'a> = Box<dyn FnMut(u64, u64) -> TrialRecord + 'a>;

/// Runs the pending trials of `plan` on `jobs` threads, each with its own runner from
/// `new_runner`, appending each record as it finishes. Returns every record of this shard
/// (old and new).
pub fn run<'a>(
    plan: &BatchPlan,
    new_runner: &(dyn Fn() -> Runner<'a> + Sync),
    progress: &mut Progress<'_>,
) -> Result<Vec<TrialRecord>, BatchError> {
    let io = |e: std::io::Error| BatchError::Io { path: plan.out.clone(), message: e.to_string() };
    let (mut records, torn) = if plan.resume { read_records(&plan.out)? } else { (Vec::new(), None) };
    if !plan.resume && plan.out.exists() {
        std::fs::remove_file(&plan.out).map_err(io)?;
    }
    if let Some(len) = torn {
        let f = std::fs::OpenOptions::new().write(true).open(&plan.out).map_err(io)?;
        f.set_len(len).map_err(io)?;
        f.sync_all().map_err(io)?;
    }
    if let Some(dir) = plan.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(io)?;
    }
    let done: BTreeSet<u64> = records.iter().map(|r| r.trial).collect();
    let todo = pending(plan, &done);
    let total = todo.len();
    let mut file = std::fs::OpenOptions::new().create(true).append(true).open(&plan.out).map_err(io)?;
    let next = AtomicUsize::new(0);
    let (tx, rx) = mpsc::channel::<TrialRecord>();
    let mut write_err: Option<BatchError> = None;
    std::thread::scope(|s| {
        for _ in 0..plan.jobs.max(1).min(total.max(1)) {
            let tx = tx.clone();
            let next = &next;
            let todo = &todo;
            s.spawn(move || {
                let mut run_one = new_runner();
                loop {
                    let k = next.fetch_add(1, Ordering::SeqCst);
                    let Some(&index) = todo.get(k) else { break };
                    let seed = super::trial_seed(plan.seed, index);
                    let rec = run_one(index, seed);
                    if tx.send(rec).is_err() {
                        break;
                    }
                }
            });
        }
        drop(tx);
        let mut finished = 0;
        for rec in rx {
            finished += 1;
            if write_err.is_none() {
                let line = serde_json::to_string(&rec).unwrap_or_default();
                let r = writeln!(file, "{line}").and_then(|_| file.flush()).and_then(|_| file.sync_data());
                if let Err(e) = r {
                    write_err = Some(io(e));
                    // stop handing out work; running trials finish
                    next.store(usize::MAX / 2, Ordering::SeqCst);
                }
            }
            progress(finished, total, &rec);
            records.push(rec);
        }
    });
    if let Some(e) = write_err {
        return Err(e);
    }
    records.sort_by_key(|r| r.trial);
    Ok(records)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trials::record::TrialRecord;

    fn fake(index: u64, seed: u64) -> TrialRecord {
        TrialRecord::blank(index, seed, !seed.is_multiple_of(3))
    }

    fn tmp(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("kg-batch-{}-{name}", std::process::id()));
        std::fs::create_dir_all(&d).expect("tmp");
        d.join("r.jsonl")
    }

    #[test]
    fn resume_runs_only_missing_trials_and_heals_a_torn_line() {
        let out = tmp("resume");
        let plan = BatchPlan { n: 20, seed: 4, jobs: 3, out: out.clone(), resume: false, shard: (0, 1) };
        let first = run(&BatchPlan { n: 8, ..plan.clone() }, &|| Box::new(fake), &mut |_, _, _| {}).expect("runs");
        assert_eq!(first.len(), 8);
        // a kill mid-write leaves a torn line
        let mut f = std::fs::OpenOptions::new().append(true).open(&out).expect("open");
        write!(f, "{{\"trial\": 9, \"se").expect("write");
        drop(f);
        let ran = std::sync::Mutex::new(Vec::new());
        let runner = || -> Runner<'_> {
            Box::new(|i: u64, s: u64| {
                ran.lock().expect("lock").push(i);
                fake(i, s)
            })
        };
        let all = run(&BatchPlan { resume: true, ..plan }, &runner, &mut |_, _, _| {}).expect("resumes");
        let mut ran = ran.into_inner().expect("lock");
        ran.sort();
        assert_eq!(ran, (8..20).collect::<Vec<_>>());
        let (disk, torn) = read_records(&out).expect("reads");
        assert!(torn.is_none());
        let idx: Vec<u64> = disk.iter().map(|r| r.trial).collect::<BTreeSet<_>>().into_iter().collect();
        assert_eq!(idx, (0..20).collect::<Vec<_>>());
        assert_eq!(disk.len(), 20, "every trial exactly once");
        assert_eq!(all.len(), 20);
    }

    #[test]
    fn shards_partition_the_batch() {
        let plan = BatchPlan { n: 10, seed: 1, jobs: 1, out: tmp("shard"), resume: false, shard: (1, 3) };
        assert_eq!(pending(&plan, &BTreeSet::new()), vec![1, 4, 7]);
    }
}
