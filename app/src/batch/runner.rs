//! The batch runner: every input of a dataset (or of one shard of it) through one command,
//! resumable, in parallel, with a bounded number of episodes in memory.
//!
//! - **Resume.** An input is skipped when a manifest in the output directory records it `ok`
//!   with the same input hash, options hash and output path, and the output is there with the
//!   recorded hash. Anything else (no record, a changed input, a missing or corrupt output, an earlier
//!   failure) is done again, over whatever an interrupted run left.
//! - **Parallelism.** `jobs` inputs are worked on at once, each inside one rayon pool of
//!   `threads` threads, which the per-episode parallelism (the segmentation teacher's) shares:
//!   at most `threads` threads compute and at most `jobs` episodes are held in memory,
//!   however the two are set.
//! - **Failures.** An input that fails (or panics) gets a `failed` line with its error and
//!   the run goes on; the summary lists the failures and the command exits non-zero.

use std::collections::HashMap;
use std::fmt::Write as _;
use std::panic::AssertUnwindSafe;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Instant;

use serde::Serialize;

use super::content_hash::{remove_temporaries, sha256_of};
use super::inputs::BatchInput;
use super::manifest::{
    ManifestJournal, ManifestLine, Status, manifests_in, merge, read_manifest, write_manifest,
};
use super::shard::Shard;
use crate::AppError;

/// How a batch run is done.
#[derive(Debug, Clone)]
pub struct BatchSettings {
    /// The command's name, recorded in the manifest.
    pub command: &'static str,
    /// The output directory, which mirrors the inputs' relative paths.
    pub out_root: PathBuf,
    /// Only this shard of the inputs.
    pub shard: Option<Shard>,
    /// Inputs worked on (and held in memory) at once.
    pub jobs: usize,
    /// Threads of the pool shared by all inputs.
    pub threads: usize,
    /// The manifest to write; default [`BatchSettings::manifest_path`].
    pub manifest: Option<PathBuf>,
    /// The SHA-256 of everything that shapes an output besides its input: the command's
    /// options and umr's version. A record made with other options does not count as done.
    pub options_sha256: String,
}

impl BatchSettings {
    /// The manifest this run writes: the one given, else `manifest.jsonl` (with a shard,
    /// `manifest.shard-I-of-N.jsonl`) in the output directory.
    #[must_use]
    pub fn manifest_path(&self) -> PathBuf {
        self.manifest.clone().unwrap_or_else(|| {
            self.out_root.join(match &self.shard {
                Some(shard) => format!("manifest.{}.jsonl", shard.file_tag()),
                None => "manifest.jsonl".into(),
            })
        })
    }
}

/// One input and where its output goes.
#[derive(Debug, Clone)]
pub struct BatchItem {
    /// The input.
    pub input: BatchInput,
    /// Its output (a file, or a directory of them).
    pub output: PathBuf,
}

/// What a run reports as it goes.
#[derive(Debug)]
pub enum BatchEvent<'a> {
    /// The inputs are known: `total` in this run, of `in_dataset`.
    Planned {
        /// Inputs of this run (this shard's).
        total: usize,
        /// Inputs of the whole dataset.
        in_dataset: usize,
    },
    /// One input finished.
    Finished {
        /// Inputs finished so far, this one included.
        done: usize,
        /// Inputs of this run.
        total: usize,
        /// Its manifest line.
        line: &'a ManifestLine,
        /// Whether it was skipped, its output already there and verified.
        skipped: bool,
    },
}

/// How a run ended.
#[derive(Debug, Clone, Serialize)]
pub struct BatchSummary {
    /// The command.
    pub command: &'static str,
    /// Inputs of the whole dataset.
    pub in_dataset: usize,
    /// The shard run (`I/N`).
    pub shard: Option<String>,
    /// Inputs of this run.
    pub inputs: usize,
    /// Inputs done by this run.
    pub done: usize,
    /// Inputs skipped, already done and verified.
    pub skipped: usize,
    /// Inputs that failed, with their errors.
    pub failed: Vec<(String, String)>,
    /// Inputs not started because the run was stopped.
    pub not_started: usize,
    /// Wall-clock seconds of the run.
    pub seconds: f64,
    /// The output directory.
    pub out: String,
    /// The manifest written.
    pub manifest: String,
}

impl BatchSummary {
    /// The summary as text: counts, rate, where things are, and every failure.
    #[must_use]
    pub fn text(&self) -> String {
        let of = match &self.shard {
            Some(shard) => format!(" (shard {shard} of {} in the dataset)", self.in_dataset),
            None => String::new(),
        };
        let mut text = format!(
            "{}: {} input(s){of}: {} done, {} already done, {} failed in {:.1} s \
             ({:.2} inputs/s)",
            self.command,
            self.inputs,
            self.done,
            self.skipped,
            self.failed.len(),
            self.seconds,
            (self.done + self.skipped + self.failed.len()) as f64 / self.seconds.max(1e-9)
        );
        if self.not_started > 0 {
            let _ = write!(
                text,
                "; stopped with {} not started (run again to go on)",
                self.not_started
            );
        }
        let _ = write!(
            text,
            "\noutputs under {}; manifest {}",
            self.out, self.manifest
        );
        if !self.failed.is_empty() {
            text.push_str("\nfailed:");
            for (input, error) in &self.failed {
                let _ = write!(text, "\n  {input}: {error}");
            }
        }
        text
    }
}

/// The `ok` lines of every manifest in the output directory (and the one given), by input.
fn earlier_records(
    settings: &BatchSettings,
) -> Result<HashMap<String, Vec<ManifestLine>>, AppError> {
    let mut files = manifests_in(&settings.out_root);
    let own = settings.manifest_path();
    if !files.iter().any(|f| umr_core::fs::is_same_file(f, &own)) {
        files.push(own);
    }
    let mut records: HashMap<String, Vec<ManifestLine>> = HashMap::new();
    for file in files {
        for line in read_manifest(&file)?.lines {
            if line.status == Status::Ok && line.command == settings.command {
                records.entry(line.relative.clone()).or_default().push(line);
            }
        }
    }
    Ok(records)
}

fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(ToString::to_string)
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".into())
}

/// Work on one input: skip it when its record verifies, else run `work` and record the result.
fn process(
    item: &BatchItem,
    settings: &BatchSettings,
    earlier: &HashMap<String, Vec<ManifestLine>>,
    work: &(dyn Fn(&BatchItem) -> Result<(), AppError> + Sync),
) -> (ManifestLine, bool) {
    let started = Instant::now();
    let output = item.output.display().to_string();
    let mut line = ManifestLine {
        input: item.input.path.display().to_string(),
        relative: item.input.relative.clone(),
        input_sha256: String::new(),
        output: output.clone(),
        output_sha256: None,
        command: settings.command.into(),
        options_sha256: settings.options_sha256.clone(),
        status: Status::Failed,
        seconds: 0.0,
        error: None,
        shard: settings.shard.map(|s| s.to_string()),
    };
    let result = (|| -> Result<bool, AppError> {
        line.input_sha256 = sha256_of(&item.input.path)?;
        let done_before = earlier.get(&item.input.relative).and_then(|records| {
            records.iter().rev().find(|r| {
                r.input_sha256 == line.input_sha256
                    && r.options_sha256 == settings.options_sha256
                    && r.output == output
                    && r.output_verifies()
            })
        });
        if let Some(record) = done_before {
            line = record.clone();
            return Ok(true);
        }
        remove_temporaries(&item.output);
        if let Some(parent) = item.output.parent().filter(|p| !p.as_os_str().is_empty()) {
            std::fs::create_dir_all(parent).map_err(umr_core::fs::FileError::at(
                parent,
                "cannot create the output directory",
            ))?;
        }
        std::panic::catch_unwind(AssertUnwindSafe(|| work(item))).unwrap_or_else(|panic| {
            Err(AppError::InvalidArgument(format!(
                "{}: panicked: {}",
                item.input.path.display(),
                panic_message(panic.as_ref())
            )))
        })?;
        line.output_sha256 = Some(sha256_of(&item.output)?);
        line.status = Status::Ok;
        Ok(false)
    })();
    let skipped = match result {
        Ok(skipped) => skipped,
        Err(error) => {
            line.status = Status::Failed;
            line.output_sha256 = None;
            line.error = Some(format!("{error:#}"));
            false
        }
    };
    if !skipped {
        line.seconds = started.elapsed().as_secs_f64();
    }
    (line, skipped)
}

/// Run `work` on every item (this shard's, see [`BatchSettings`]); `in_dataset` is the number
/// of inputs before sharding. Stops between inputs when `stop` is set.
///
/// # Errors
/// The thread pool or the manifest cannot be made or written; the failures of inputs are not
/// errors here but lines of the manifest and of the summary.
pub fn run_batch(
    items: &[BatchItem],
    in_dataset: usize,
    settings: &BatchSettings,
    work: &(dyn Fn(&BatchItem) -> Result<(), AppError> + Sync),
    events: &mut dyn FnMut(BatchEvent<'_>),
    stop: &AtomicBool,
) -> Result<BatchSummary, AppError> {
    let started = Instant::now();
    std::fs::create_dir_all(&settings.out_root).map_err(umr_core::fs::FileError::at(
        &settings.out_root,
        "cannot create the output directory",
    ))?;
    let manifest = settings.manifest_path();
    let earlier = earlier_records(settings)?;
    // The manifest's earlier lines of inputs still in this run (an input gone from the dataset
    // drops out of it).
    let relatives: std::collections::HashSet<&str> =
        items.iter().map(|i| i.input.relative.as_str()).collect();
    let own_before: Vec<ManifestLine> = read_manifest(&manifest)?
        .lines
        .into_iter()
        .filter(|l| relatives.contains(l.relative.as_str()))
        .collect();
    let mut journal = ManifestJournal::open(&manifest)?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(settings.threads.max(1))
        .thread_name(|i| format!("umr-batch-{i}"))
        .build()
        .map_err(|e| {
            AppError::InvalidArgument(format!("cannot start {} threads: {e}", settings.threads))
        })?;
    let total = items.len();
    events(BatchEvent::Planned { total, in_dataset });
    let next = AtomicUsize::new(0);
    let abort = AtomicBool::new(false);
    let mut lines = Vec::with_capacity(total);
    let mut summary = BatchSummary {
        command: settings.command,
        in_dataset,
        shard: settings.shard.map(|s| s.to_string()),
        inputs: total,
        done: 0,
        skipped: 0,
        failed: Vec::new(),
        not_started: 0,
        seconds: 0.0,
        out: settings.out_root.display().to_string(),
        manifest: manifest.display().to_string(),
    };
    let mut journal_error = None;
    std::thread::scope(|scope| {
        let (sender, receiver) = std::sync::mpsc::channel();
        for _ in 0..settings.jobs.clamp(1, total.max(1)) {
            let sender = sender.clone();
            let (next, abort, pool, earlier) = (&next, &abort, &pool, &earlier);
            scope.spawn(move || {
                while !stop.load(Ordering::Relaxed) && !abort.load(Ordering::Relaxed) {
                    let Some(item) = items.get(next.fetch_add(1, Ordering::Relaxed)) else {
                        break;
                    };
                    let result = pool.install(|| process(item, settings, earlier, work));
                    if sender.send(result).is_err() {
                        break;
                    }
                }
            });
        }
        drop(sender);
        for (line, skipped) in receiver {
            if !skipped
                && journal_error.is_none()
                && let Err(error) = journal.append(&line)
            {
                abort.store(true, Ordering::Relaxed);
                journal_error = Some(error);
            }
            match (line.status, skipped) {
                (Status::Failed, _) => summary.failed.push((
                    line.relative.clone(),
                    line.error.clone().unwrap_or_default(),
                )),
                (Status::Ok, true) => summary.skipped += 1,
                (Status::Ok, false) => summary.done += 1,
            }
            lines.push(line);
            events(BatchEvent::Finished {
                done: lines.len(),
                total,
                line: lines.last().unwrap_or_else(|| unreachable!()),
                skipped,
            });
        }
    });
    if let Some(error) = journal_error {
        return Err(error);
    }
    summary.not_started = total - lines.len();
    summary.failed.sort();
    // One line per input: this run's, over what the manifest held before.
    write_manifest(&manifest, &merge(own_before.into_iter().chain(lines)))?;
    summary.seconds = started.elapsed().as_secs_f64();
    Ok(summary)
}

#[cfg(test)]
mod tests {
    use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

    use rayon::prelude::*;

    use super::{BatchItem, BatchSettings, run_batch};
    use crate::AppError;
    use crate::batch::BatchInput;

    #[test]
    fn at_most_jobs_inputs_are_in_flight_and_their_parallel_work_runs_in_the_shared_pool() {
        let dir = tempfile::tempdir().unwrap();
        let items: Vec<BatchItem> = (0..12)
            .map(|i| {
                let input = dir.path().join(format!("in_{i}.txt"));
                std::fs::write(&input, format!("input {i}")).unwrap();
                BatchItem {
                    input: BatchInput {
                        path: input,
                        relative: format!("in_{i}.txt"),
                    },
                    output: dir.path().join(format!("out/in_{i}.txt")),
                }
            })
            .collect();
        let settings = BatchSettings {
            command: "test",
            out_root: dir.path().join("out"),
            shard: None,
            jobs: 2,
            threads: 3,
            manifest: None,
            options_sha256: "options".into(),
        };
        let (in_flight, most_in_flight) = (AtomicUsize::new(0), AtomicUsize::new(0));
        let work = |item: &BatchItem| -> Result<(), AppError> {
            let now = in_flight.fetch_add(1, Ordering::SeqCst) + 1;
            most_in_flight.fetch_max(now, Ordering::SeqCst);
            // The per-episode parallelism: it runs in the batch's pool, on its threads.
            assert_eq!(rayon::current_num_threads(), 3);
            let sum: u64 = (0..200_000_u64).into_par_iter().map(|x| x % 7).sum();
            std::thread::sleep(std::time::Duration::from_millis(5));
            in_flight.fetch_sub(1, Ordering::SeqCst);
            if item.input.relative == "in_3.txt" {
                return Err(AppError::InvalidArgument("in_3.txt: bad".into()));
            }
            assert!(item.input.relative != "in_4.txt", "a bug");
            std::fs::write(&item.output, sum.to_string())
                .map_err(|e| AppError::InvalidArgument(e.to_string()))
        };
        let summary = run_batch(
            &items,
            items.len(),
            &settings,
            &work,
            &mut |_| {},
            &AtomicBool::new(false),
        )
        .unwrap();
        assert!(most_in_flight.load(Ordering::SeqCst) <= 2);
        assert_eq!((summary.done, summary.skipped), (10, 0));
        let failed: Vec<&str> = summary.failed.iter().map(|(r, _)| r.as_str()).collect();
        assert_eq!(failed, ["in_3.txt", "in_4.txt"]);
        assert!(
            summary.failed[1].1.contains("panicked: a bug"),
            "{:?}",
            summary.failed
        );

        // Stopped before it starts: nothing is done, and the manifest keeps what it held.
        let stopped = run_batch(
            &items,
            items.len(),
            &settings,
            &work,
            &mut |_| {},
            &AtomicBool::new(true),
        )
        .unwrap();
        assert_eq!((stopped.done, stopped.not_started), (0, 12));
        let lines = super::read_manifest(&settings.manifest_path())
            .unwrap()
            .lines;
        assert_eq!(lines.len(), 12);
    }
}
