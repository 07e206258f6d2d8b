//! Batches: trials in parallel (each worker owns its simulator and renderer), one JSON line
//! per finished trial appended, flushed and fsync'd, so a kill loses at most the trials in
//! flight; `resume` skips trials already in the file; `shard I/N` runs indices ≡ I (mod N).
//! The file's first line is the batch's header ([`BatchHeader`]): a resumed file of another
//! batch is refused, naming the field that differs.

use super::identity::{BatchHeader, FieldDiff, HEADER_KEY};
use super::record::TrialRecord;
use std::collections::BTreeSet;
use std::io::{BufRead, Write};
use std::ops::ControlFlow;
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
    #[error("results file {path}, line {line}: {message}; use another --out or remove the file")]
    Corrupt {
        /// File.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// The file to resume holds another batch.
    #[error(
        "results file {path} holds another batch: {} differs (the file's {}, this run's {}); use another --out, or run without --resume to start it afresh",
        diff.field, diff.first, diff.second
    )]
    OtherBatch {
        /// File.
        path: PathBuf,
        /// The first field that differs (the file's value first).
        diff: FieldDiff,
    },
    /// The file to resume has trials but no header (written before batches had one).
    #[error(
        "results file {path} has no batch header (written by an older kinect-grasp), so its trials cannot be checked against this batch; use another --out, or run without --resume to start it afresh"
    )]
    NoHeader {
        /// File.
        path: PathBuf,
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
    /// The batch's identity, written as the file's first line.
    pub header: BatchHeader,
}

/// What a results file holds.
#[derive(Debug, Clone, Default)]
pub struct ResultsFile {
    /// Its batch header (None in files written before batches had one).
    pub header: Option<BatchHeader>,
    /// Its trial records, in file order.
    pub records: Vec<TrialRecord>,
    /// With a torn last line (a kill mid-write): the byte length without it.
    pub torn_at: Option<u64>,
}

/// Reads a results file (a missing file is an empty one). A torn last line is left out and
/// reported in [`ResultsFile::torn_at`]. A header anywhere but on the first line, a trial
/// whose seed is not its batch's, or a trial twice, is [`BatchError::Corrupt`].
pub fn read_results(path: &Path) -> Result<ResultsFile, BatchError> {
    let f = match std::fs::File::open(path) {
        Ok(f) => f,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(ResultsFile::default()),
        Err(e) => return Err(BatchError::Io { path: path.to_path_buf(), message: e.to_string() }),
    };
    let mut out = ResultsFile::default();
    let mut seen = BTreeSet::new();
    let mut good_len: u64 = 0;
    let mut reader = std::io::BufReader::new(f);
    let mut line = String::new();
    let mut k = 0;
    let corrupt = |line: usize, message: String| BatchError::Corrupt { path: path.to_path_buf(), line, message };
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
            out.torn_at = Some(good_len);
            break;
        }
        let value: serde_json::Value = serde_json::from_str(text).map_err(|e| corrupt(k, format!("not JSON ({e})")))?;
        if value.get(HEADER_KEY).is_some() {
            if out.header.is_some() || !out.records.is_empty() {
                return Err(corrupt(k, "a second batch header (two results files joined into one?)".into()));
            }
            let h: BatchHeader =
                serde_json::from_value(value).map_err(|e| corrupt(k, format!("not a batch header ({e})")))?;
            out.header = Some(h);
            good_len += n as u64;
            continue;
        }
        let r: TrialRecord =
            serde_json::from_value(value).map_err(|e| corrupt(k, format!("not a trial record ({e})")))?;
        if let Some(h) = &out.header {
            let expected = super::trial_seed(h.seed, r.trial);
            if r.seed != expected {
                return Err(corrupt(
                    k,
                    format!("trial {} has seed {}, but batch seed {} gives it {expected}", r.trial, r.seed, h.seed),
                ));
            }
        }
        if !seen.insert(r.trial) {
            return Err(corrupt(k, format!("trial {} a second time", r.trial)));
        }
        out.records.push(r);
        good_len += n as u64;
    }
    Ok(out)
}

/// The trial indices this shard must still run.
pub fn pending(plan: &BatchPlan, done: &BTreeSet<u64>) -> Vec<u64> {
    let (i, m) = plan.shard;
    (0..plan.n).filter(|t| t % m == i).filter(|t| !done.contains(t)).collect()
}

/// Progress callback: (finished so far, total to run, record just finished); `Break` stops
/// handing out trials (those already running finish and are written).
pub type Progress<'a> = dyn FnMut(usize, usize, &TrialRecord) -> ControlFlow<()> + 'a;

/// One worker's trial runner: `(index, seed) → record`, never failing (a trial that cannot
/// run is a record with its reason). It may own state, such as a worker process
/// ([`super::worker::WorkerProcess`]).
pub type Runner<'a> = Box<dyn FnMut(u64, u64) -> TrialRecord + 'a>;

/// What `plan` resumes from: the contents of `plan.out` when `plan.resume` is set and the file
/// holds the same batch (nothing otherwise). Changes nothing on disk.
pub fn resumable(plan: &BatchPlan) -> Result<ResultsFile, BatchError> {
    let old = if plan.resume { read_results(&plan.out)? } else { ResultsFile::default() };
    match &old.header {
        Some(h) => {
            if let Some(diff) = h.differences(&plan.header, true).into_iter().next() {
                return Err(BatchError::OtherBatch { path: plan.out.clone(), diff });
            }
        }
        None if !old.records.is_empty() => return Err(BatchError::NoHeader { path: plan.out.clone() }),
        None => {}
    }
    Ok(old)
}

/// Opens `plan.out` for appending: a fresh file starts with the header; a resumed one must hold
/// the same batch (a torn last line is cut off). Returns the file and the records it holds.
fn open_results(plan: &BatchPlan) -> Result<(std::fs::File, Vec<TrialRecord>), BatchError> {
    let io = |e: std::io::Error| BatchError::Io { path: plan.out.clone(), message: e.to_string() };
    let old = resumable(plan)?;
    if let Some(dir) = plan.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(io)?;
    }
    let fresh = old.header.is_none();
    if fresh && plan.out.exists() {
        std::fs::remove_file(&plan.out).map_err(io)?;
    } else if let Some(len) = old.torn_at {
        let f = std::fs::OpenOptions::new().write(true).open(&plan.out).map_err(io)?;
        f.set_len(len).map_err(io)?;
        f.sync_all().map_err(io)?;
    }
    let mut file = std::fs::OpenOptions::new().create(true).append(true).open(&plan.out).map_err(io)?;
    if fresh {
        let line = serde_json::to_string(&plan.header)
            .map_err(|e| BatchError::Io { path: plan.out.clone(), message: format!("cannot write the header: {e}") })?;
        writeln!(file, "{line}").and_then(|_| file.sync_all()).map_err(io)?;
    }
    Ok((file, old.records))
}

/// Runs the pending trials of `plan` on `jobs` threads, each with its own runner from
/// `new_runner`, appending each record as it finishes. Returns every record of this shard
/// (old and new), by index.
pub fn run<'a>(
    plan: &BatchPlan,
    new_runner: &(dyn Fn() -> Runner<'a> + Sync),
    progress: &mut Progress<'_>,
) -> Result<Vec<TrialRecord>, BatchError> {
    let io = |e: std::io::Error| BatchError::Io { path: plan.out.clone(), message: e.to_string() };
    let (mut file, mut records) = open_results(plan)?;
    let done: BTreeSet<u64> = records.iter().map(|r| r.trial).collect();
    let todo = pending(plan, &done);
    let total = todo.len();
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
            if progress(finished, total, &rec).is_break() {
                next.store(usize::MAX / 2, Ordering::SeqCst);
            }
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

    /// A results file in a folder of its own, removed with the folder when dropped.
    struct TmpOut(PathBuf);

    impl std::ops::Deref for TmpOut {
        type Target = Path;
        fn deref(&self) -> &Path {
            &self.0
        }
    }

    impl AsRef<Path> for TmpOut {
        fn as_ref(&self) -> &Path {
            &self.0
        }
    }

    impl Drop for TmpOut {
        fn drop(&mut self) {
            if let Some(d) = self.0.parent() {
                let _ = std::fs::remove_dir_all(d);
            }
        }
    }

    fn tmp(name: &str) -> TmpOut {
        let d = std::env::temp_dir().join(format!("kg-batch-{}-{name}", std::process::id()));
        std::fs::create_dir_all(&d).expect("tmp");
        TmpOut(d.join("r.jsonl"))
    }

    fn plan(out: &Path, seed: u64, n: u64) -> BatchPlan {
        let header = BatchHeader { seed, n, ..BatchHeader::example() };
        BatchPlan { n, seed, jobs: 3, out: out.to_path_buf(), resume: false, shard: (0, 1), header }
    }

    /// Runs `plan` on one worker whose trial i starts only once i records have been taken in,
    /// stopping after `stop_after`: the trial in flight finishes, and the worker may have taken
    /// one more before the stop reached it, so `stop_after + 1` or `+ 2` trials run, whatever
    /// the machine's speed.
    fn run_stopping(plan: &BatchPlan, stop_after: usize) -> Vec<TrialRecord> {
        let taken = (std::sync::Mutex::new(0u64), std::sync::Condvar::new());
        let runner = || -> Runner<'_> {
            Box::new(|i: u64, s: u64| {
                let (lock, cv) = &taken;
                let mut n = lock.lock().expect("lock");
                while *n < i {
                    n = cv.wait(n).expect("wait");
                }
                fake(i, s)
            })
        };
        let mut progress = |done: usize, _: usize, _: &TrialRecord| {
            let (lock, cv) = &taken;
            *lock.lock().expect("lock") = done as u64;
            cv.notify_all();
            if done >= stop_after { ControlFlow::Break(()) } else { ControlFlow::Continue(()) }
        };
        run(&BatchPlan { jobs: 1, ..plan.clone() }, &runner, &mut progress).expect("runs")
    }

    #[test]
    fn a_stopped_batch_hands_out_no_more_trials() {
        let first = run_stopping(&plan(&tmp("stop"), 4, 20), 8);
        assert!((9..=10).contains(&first.len()), "{}", first.len());
        assert_eq!(first.iter().map(|r| r.trial).collect::<Vec<_>>(), (0..first.len() as u64).collect::<Vec<_>>());
    }

    #[test]
    fn resume_runs_only_missing_trials_and_heals_a_torn_line() {
        let out = tmp("resume");
        let plan = plan(&out, 4, 20);
        // a batch killed after 9 or 10 trials, the last line torn
        let before = run_stopping(&plan, 8).len() as u64;
        let mut f = std::fs::OpenOptions::new().append(true).open(&out).expect("open");
        write!(f, "{{\"trial\": 19, \"se").expect("write");
        drop(f);
        let ran = std::sync::Mutex::new(Vec::new());
        let runner = || -> Runner<'_> {
            Box::new(|i: u64, s: u64| {
                ran.lock().expect("lock").push(i);
                fake(i, s)
            })
        };
        let all = run(&BatchPlan { resume: true, ..plan }, &runner, &mut |_, _, _| ControlFlow::Continue(()))
            .expect("resumes");
        let mut ran = ran.into_inner().expect("lock");
        ran.sort();
        assert_eq!(ran, (before..20).collect::<Vec<_>>());
        let disk = read_results(&out).expect("reads");
        assert!(disk.torn_at.is_none());
        assert_eq!(disk.header.map(|h| h.seed), Some(4));
        let idx: Vec<u64> = disk.records.iter().map(|r| r.trial).collect::<BTreeSet<_>>().into_iter().collect();
        assert_eq!(idx, (0..20).collect::<Vec<_>>());
        assert_eq!(disk.records.len(), 20, "every trial exactly once");
        assert_eq!(all.len(), 20);
    }

    #[test]
    fn a_file_of_another_batch_is_not_resumed() {
        let out = tmp("other");
        let go = |_: usize, _: usize, _: &TrialRecord| ControlFlow::Continue(());
        run(&plan(&out, 5, 2), &|| Box::new(fake), &mut go.clone()).expect("runs");
        let e = run(&BatchPlan { resume: true, ..plan(&out, 6, 3) }, &|| Box::new(fake), &mut go.clone())
            .expect_err("another seed");
        assert!(e.to_string().contains("seed differs (the file's 5, this run's 6)"), "{e}");
        assert!(matches!(e, BatchError::OtherBatch { .. }));
        // the file is left as it was
        assert_eq!(read_results(&out).expect("reads").records.len(), 2);
        // a file without a header (an older program's) is not resumed either
        let lines: String = (0..2).map(|i| serde_json::to_string(&fake(i, 0)).expect("json") + "\n").collect();
        std::fs::write(&out, lines).expect("write");
        let e = run(&BatchPlan { resume: true, ..plan(&out, 5, 2) }, &|| Box::new(fake), &mut go.clone())
            .expect_err("no header");
        assert!(matches!(e, BatchError::NoHeader { .. }), "{e}");
        // but it reads, as records of an unknown batch
        let old = read_results(&out).expect("reads");
        assert!(old.header.is_none() && old.records.len() == 2);
    }

    #[test]
    fn a_joined_file_a_foreign_seed_or_a_repeated_trial_is_corrupt() {
        let out = tmp("corrupt");
        let h = serde_json::to_string(&BatchHeader { seed: 5, ..BatchHeader::example() }).expect("json");
        let rec = |i: u64, seed: u64| serde_json::to_string(&fake(i, seed)).expect("json");
        let s5 = |i| crate::trials::trial_seed(5, i);
        let check = |text: String, what: &str| {
            std::fs::write(&out, text).expect("write");
            let e = read_results(&out).expect_err(what);
            assert!(e.to_string().contains(what), "{e}");
        };
        check(format!("{h}\n{}\n{h}\n{}\n", rec(0, s5(0)), rec(1, s5(1))), "second batch header");
        check(format!("{h}\n{}\n", rec(0, 77)), "batch seed 5 gives it");
        check(format!("{h}\n{}\n{}\n", rec(0, s5(0)), rec(0, s5(0))), "trial 0 a second time");
        // a header is known by its key wherever the key stands (a tool may sort the keys)
        let mut sorted: serde_json::Value = serde_json::from_str(&h).expect("json");
        sorted["zzz"] = serde_json::Value::Null;
        let sorted = serde_json::to_string(&sorted).expect("json");
        assert!(!sorted.starts_with("{\"kinect_grasp_batch\""));
        std::fs::write(&out, format!("{sorted}\n{}\n", rec(0, s5(0)))).expect("write");
        assert_eq!(read_results(&out).expect("reads").header.map(|h| h.seed), Some(5));
        // a torn header alone is an empty file
        std::fs::write(&out, &h[..20]).expect("write");
        let r = read_results(&out).expect("reads");
        assert!(r.header.is_none() && r.records.is_empty() && r.torn_at == Some(0));
    }

    #[test]
    fn shards_partition_the_batch() {
        let plan = BatchPlan { shard: (1, 3), ..plan(&tmp("shard"), 1, 10) };
        assert_eq!(pending(&plan, &BTreeSet::new()), vec![1, 4, 7]);
    }
}
