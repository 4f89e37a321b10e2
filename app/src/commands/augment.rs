//! `umr augment FILE --count N --seed S [--translate-m R] [--yaw-rad A] --out DIR`: multiply a
//! demonstration with the Data-Efficient Strategy. Writes `DIR/<stem>_des_<i>.npz` (atomic,
//! never over the source) and `DIR/des.json`, rewritten after every episode so that an
//! interrupted run describes exactly the files it left. Runs the segmentation teacher first
//! when the file has neither a `foreground` nor a `labels` layer.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use serde::Serialize;
use umr_core::des::{Des, DesConfig, DesError, EpisodeReport};
use umr_core::episode::npz::{check_not_source, write_file_atomic};
use umr_core::episode::{Compression, read_npz_file, write_npz_file};
use umr_core::segmentation::{TeacherConfig, segment};

use crate::AppError;

/// What `augment` does.
#[derive(Debug, Clone)]
pub struct AugmentOptions {
    /// Episodes to write.
    pub count: usize,
    /// Seed of the first; episode i uses `seed + i`.
    pub seed: u64,
    /// DES settings.
    pub config: DesConfig,
    /// Output folder.
    pub out: PathBuf,
    /// Zip compression of the episodes.
    pub compression: Compression,
    /// Replace existing outputs.
    pub force: bool,
}

/// The whole `des.json`.
#[derive(Debug, Serialize)]
struct DesJson {
    source: String,
    episodes: Vec<EpisodeReport>,
    failed: Vec<Failed>,
}

/// An output that found no acceptable perturbation.
#[derive(Debug, Serialize)]
struct Failed {
    seed: u64,
    error: String,
}

fn des_error(input: &Path, error: &DesError) -> AppError {
    AppError::InvalidArgument(format!("{}: {error}", input.display()))
}

// Check, read, segment if needed, analyse, then the loop: one straight sequence.
#[allow(clippy::too_many_lines)]
/// Run `augment`; `progress(done, total)` after each episode; stops cleanly between episodes
/// when `stop` is set.
pub fn run(
    input: &Path,
    options: &AugmentOptions,
    progress: &mut dyn FnMut(usize, usize),
    stop: &AtomicBool,
) -> Result<String, AppError> {
    let stem = input
        .file_stem()
        .map_or_else(|| "episode".into(), |s| s.to_string_lossy().into_owned());
    let names: Vec<String> = (0..options.count)
        .map(|i| format!("{stem}_des_{i}.npz"))
        .collect();
    for name in &names {
        let path = options.out.join(name);
        check_not_source(input, &path)?;
        if path.exists() && !options.force {
            return Err(AppError::OutputExists(path.display().to_string()));
        }
    }
    let started = Instant::now();
    let mut episode = read_npz_file(input)?;
    let mut report = String::new();
    if episode.layer("labels").is_none() && episode.layer("foreground").is_none() {
        let shared = Arc::new(episode);
        let segmentation = segment(
            Arc::clone(&shared),
            &TeacherConfig::default(),
            &mut |_, _| true,
        )
        .map_err(|e| AppError::InvalidArgument(format!("{}: {e}", input.display())))?;
        episode = Arc::try_unwrap(shared).unwrap_or_else(|a| (*a).clone());
        segmentation
            .apply_to(&mut episode)
            .map_err(|e| AppError::InvalidArgument(format!("{}: {e}", input.display())))?;
        let _ = writeln!(
            report,
            "no foreground or labels layer: ran the segmentation teacher ({:.2} s)",
            started.elapsed().as_secs_f64()
        );
    }
    let analysed = Instant::now();
    let des =
        Des::new(Arc::new(episode), options.config.clone()).map_err(|e| des_error(input, &e))?;
    let analysis_s = analysed.elapsed().as_secs_f64();
    std::fs::create_dir_all(&options.out).map_err(|error| {
        AppError::InvalidArgument(format!("{}: cannot create: {error}", options.out.display()))
    })?;
    let mut json = DesJson {
        source: input.display().to_string(),
        episodes: Vec::new(),
        failed: Vec::new(),
    };
    let (mut edit_s, mut write_s) = (0.0, 0.0);
    let mut written = 0usize;
    for (i, name) in names.iter().enumerate() {
        if stop.load(Ordering::Relaxed) {
            let _ = writeln!(report, "interrupted after {written} episodes");
            break;
        }
        let seed = options.seed.wrapping_add(i as u64);
        let edit_started = Instant::now();
        let result = des.augment(seed);
        edit_s += edit_started.elapsed().as_secs_f64();
        match result {
            Ok(augmentation) => {
                let write_started = Instant::now();
                let edited = des
                    .episode(&augmentation)
                    .map_err(|e| des_error(input, &e))?;
                write_npz_file(&options.out.join(name), &edited, options.compression)?;
                write_s += write_started.elapsed().as_secs_f64();
                json.episodes.push(des.report(&augmentation, name));
                written += 1;
            }
            Err(error) => json.failed.push(Failed {
                seed,
                error: error.to_string(),
            }),
        }
        let text = serde_json::to_string_pretty(&json)?;
        write_file_atomic(&options.out.join("des.json"), text.as_bytes())?;
        progress(i + 1, names.len());
    }
    let objects = des.scene.objects.len();
    let stages: Vec<String> = des
        .stages
        .iter()
        .map(|s| {
            format!(
                "{}[{},{}){}",
                umr_core::des::edit::stage_kind_name(s.kind),
                s.start,
                s.end,
                s.object.map_or(String::new(), |o| format!(" obj {o}"))
            )
        })
        .collect();
    let done = json.episodes.len() + json.failed.len();
    let _ = write!(
        report,
        "{}: {objects} object(s), {} gripper point(s) in frame 0; stages {}\n\
         wrote {written} episode(s) to {} ({} failed); analysis {analysis_s:.3} s, \
         editing {edit_s:.3} s ({:.1} episodes/s in memory), writing {write_s:.3} s \
         ({:.1} episodes/s with writing)",
        input.display(),
        des.scene.gripper_points,
        stages.join(" "),
        options.out.display(),
        json.failed.len(),
        done as f64 / edit_s.max(1e-9),
        done as f64 / (edit_s + write_s).max(1e-9),
    );
    Ok(report)
}
