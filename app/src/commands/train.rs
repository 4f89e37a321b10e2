//! `umr train DATA... --out DIR [--des N] [--steps S] [--seed S] [--batch B] [--stride K]
//! [--size tiny]`: train the policy ([`umr_core::policy`]) on demonstrations (files, or
//! directories of them) and, with `--des N`, N Data-Efficient Strategy variants of each made in
//! memory (`--source-share F`: that fraction of each batch from the sources' own samples,
//! [`BatchDraw`]), with the foreground from each file's `foreground` layer or else the
//! segmentation teacher (cached, [`super::teacher_cache`]).
//! Writes `DIR/loss.csv` (every step's loss per term), `DIR/loss.png`, and the checkpoint
//! `DIR/model.safetensors` + `DIR/config.json` every tenth of the run and at the end, each file
//! atomically: Ctrl-C stops after the current step and leaves a complete checkpoint.

use std::borrow::Cow;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use umr_core::des::{Des, DesConfig, DesError};
use umr_core::episode::layer_names::FOREGROUND;
use umr_core::episode::npy::{ArrayData, NpyArray};
use umr_core::episode::{Episode, Layer, read_npz_file};
use umr_core::error::{EpisodeError, InFile};
use umr_core::fs::write_atomic;
use umr_core::policy::batch_draw::BatchDraw;
use umr_core::policy::checkpoint::{CONFIG_FILE, CheckpointMeta, WEIGHTS_FILE, save};
use umr_core::policy::config::PolicyConfig;
use umr_core::policy::dataset::episode_samples;
use umr_core::policy::place_target::with_place_targets;
use umr_core::policy::train::{Losses, Trainer, TrainingConfig, TrainingSample, stream_statistics};
use umr_core::rng::SplitMix64;

use super::output_guard::check_outputs;
use super::teacher_cache::{ForegroundSource, TeacherCache};
use super::training_plot::loss_png;
use crate::AppError;

/// What `train` does.
#[derive(Debug, Clone)]
pub struct TrainOptions {
    /// Episode files and directories of them.
    pub inputs: Vec<PathBuf>,
    /// The checkpoint directory.
    pub out: PathBuf,
    /// Optimiser steps.
    pub steps: usize,
    /// Seed of the weights, the batches and the noise.
    pub seed: u64,
    /// Samples per step.
    pub batch: usize,
    /// Every how many frames a sample is taken.
    pub stride: usize,
    /// The network's sizes.
    pub policy: PolicyConfig,
    /// DES variants per source episode, made in memory (0: none).
    pub des: usize,
    /// The settings DES draws those variants with (translation disc, yaw range).
    pub des_config: DesConfig,
    /// The share of each batch drawn from the source demonstrations' own samples, the rest from
    /// their DES variants (none: in proportion to their numbers; [`BatchDraw`]).
    pub source_share: Option<f64>,
    /// Mark place targets as foreground from the first frame
    /// ([`umr_core::policy::place_target`]).
    pub target_from_start: bool,
    /// Peak learning rate.
    pub learning_rate: f64,
    /// Where the teacher's foregrounds are cached.
    pub teacher_cache: TeacherCache,
    /// Replace an existing checkpoint.
    pub force: bool,
    /// The command line, recorded in `config.json`.
    pub command: String,
}

/// The episode files among `inputs`: files as given, directories' `*.npz` (not `*.truth.npz`,
/// recursively) and quoted globs, in relative-path order ([`crate::batch::collect`]).
///
/// # Errors
/// A directory that cannot be listed, a glob that does not parse, or no episode at all.
pub fn episode_files(inputs: &[PathBuf]) -> Result<Vec<PathBuf>, AppError> {
    let found = crate::batch::collect(inputs, crate::batch::InputKind::Episodes)
        .map_err(|e| AppError::InvalidArgument(format!("no episode files to train on: {e}")))?;
    Ok(found.into_iter().map(|input| input.path).collect())
}

/// What the training data came to: the samples and how each file's foreground was found.
struct Loaded {
    samples: Vec<TrainingSample>,
    /// Per sample: whether it is a source demonstration's (else a DES variant's).
    is_source: Vec<bool>,
    /// Per file: where its foreground came from, DES variants made and drawn in vain.
    files: Vec<serde_json::Value>,
    variants: usize,
}

/// The training samples of every file and, with `--des N`, of N DES variants of each, made in
/// memory (the same seed gives the same variants). A variant keeps its source's foreground: DES
/// moves points, never reorders them. A source that DES cannot analyse is an error naming it; a
/// seed whose every draw is rejected is counted and skipped.
fn load_samples(files: &[PathBuf], options: &TrainOptions) -> Result<Loaded, AppError> {
    let mut loaded = Loaded {
        samples: Vec::new(),
        is_source: Vec::new(),
        files: Vec::new(),
        variants: 0,
    };
    for (k, file) in files.iter().enumerate() {
        let in_file = |e| InFile::new(file.display(), e);
        let mut episode = read_npz_file(file)?;
        let (foreground, source) = options.teacher_cache.foreground(&episode, file)?;
        let seed = options.seed ^ (k as u64) << 32;
        let labels = |episode: &Episode| -> Cow<'_, [f32]> {
            if options.target_from_start {
                let radius_m = options.teacher_cache.place_radius_m();
                Cow::Owned(with_place_targets(episode, &foreground, radius_m))
            } else {
                Cow::Borrowed(&foreground)
            }
        };
        loaded.samples.extend(
            episode_samples(
                &episode,
                &labels(&episode),
                &options.policy,
                options.stride,
                seed,
            )
            .map_err(in_file)?,
        );
        loaded.is_source.resize(loaded.samples.len(), true);
        let (mut made, mut rejected) = (0, 0);
        if options.des > 0 {
            if episode.layer(FOREGROUND).is_none() {
                episode
                    .set_layer(Layer {
                        name: FOREGROUND.into(),
                        array: NpyArray {
                            shape: vec![episode.frames(), episode.points_per_frame()],
                            data: ArrayData::F32(foreground.clone()),
                        },
                    })
                    .map_err(|kind| EpisodeError::new(file.display().to_string(), kind))?;
            }
            let des = Des::new(Arc::new(episode), options.des_config.clone())
                .map_err(|e| InFile::new(file.display(), e))?;
            for i in 0..options.des {
                let variant_seed = seed.wrapping_add(1 + i as u64);
                let augmentation = match des.augment(variant_seed) {
                    Ok(a) => a,
                    Err(DesError::NoValidPerturbation { .. }) => {
                        rejected += 1;
                        continue;
                    }
                    Err(e) => return Err(InFile::new(file.display(), e).into()),
                };
                let variant = des
                    .episode(&augmentation)
                    .map_err(|e| InFile::new(file.display(), e))?;
                loaded.samples.extend(
                    episode_samples(
                        &variant,
                        &labels(&variant),
                        &options.policy,
                        options.stride,
                        variant_seed.rotate_left(17),
                    )
                    .map_err(in_file)?,
                );
                loaded.is_source.resize(loaded.samples.len(), false);
                made += 1;
            }
        }
        loaded.variants += made;
        let mut entry = serde_json::json!({
            "file": file.display().to_string(),
            "foreground": source.name(),
        });
        if let ForegroundSource::Teacher {
            cache_error: Some(reason),
        } = &source
        {
            entry["cache_error"] = reason.clone().into();
        }
        if options.des > 0 {
            entry["des_variants"] = made.into();
            entry["des_rejected"] = rejected.into();
        }
        loaded.files.push(entry);
    }
    Ok(loaded)
}

fn losses_csv(rows: &[(usize, f64, Losses)]) -> String {
    let mut csv = String::from("step,learning_rate,total,ego,world,prior_seg\n");
    for (step, rate, l) in rows {
        let _ = writeln!(
            csv,
            "{step},{rate:e},{},{},{},{}",
            l.total, l.ego, l.world, l.prior_seg
        );
    }
    csv
}

fn write_outputs(
    out: &Path,
    trainer: &Trainer,
    meta: &CheckpointMeta,
    rows: &[(usize, f64, Losses)],
) -> Result<(), AppError> {
    save(out, &trainer.params, meta)?;
    write_atomic(&out.join("loss.csv"), losses_csv(rows).as_bytes())?;
    let totals: Vec<f32> = rows.iter().map(|r| r.2.total).collect();
    write_atomic(&out.join("loss.png"), &loss_png(&totals))?;
    Ok(())
}

/// Train; `progress(done, total)` after every step; `stop` ends the run after the current step
/// (with a checkpoint).
///
/// # Errors
/// [`AppError`] naming the file or the step.
#[allow(clippy::cast_precision_loss)]
pub fn run(
    options: &TrainOptions,
    progress: &mut dyn FnMut(usize, usize),
    stop: &AtomicBool,
) -> Result<String, AppError> {
    options
        .policy
        .validate()
        .map_err(|e| AppError::InvalidArgument(e.to_string()))?;
    let files = episode_files(&options.inputs)?;
    let outputs = [CONFIG_FILE, WEIGHTS_FILE, "loss.csv", "loss.png"].map(|f| options.out.join(f));
    check_outputs(&files, &outputs, options.force)?;
    let started = Instant::now();
    let Loaded {
        samples,
        is_source,
        files: file_reports,
        variants,
    } = load_samples(&files, options)?;
    let draw = BatchDraw::new(&is_source, options.source_share)
        .map_err(|e| AppError::InvalidArgument(e.to_string()))?;
    let stats = stream_statistics(&samples)
        .ok_or_else(|| AppError::InvalidArgument("the episodes give no training chunk".into()))?;
    let mut training = TrainingConfig::for_steps(options.steps);
    training.schedule.peak = options.learning_rate;
    let mut trainer = Trainer::new(&options.policy, training, stats, options.seed)?;
    let meta = |steps: usize| CheckpointMeta {
        policy: options.policy.clone(),
        world: stats[0],
        ego: stats[1],
        training: serde_json::json!({
            "command": options.command,
            "steps": steps,
            "seed": options.seed,
            "batch": options.batch,
            "learning_rate": options.learning_rate,
            "stride": options.stride,
            "episodes": files.iter().map(|f| f.display().to_string()).collect::<Vec<_>>(),
            "des": options.des,
            "des_variants": variants,
            "des_translate_m": options.des_config.translate_m,
            "des_yaw_rad": options.des_config.yaw_rad,
            "source_share": options.source_share,
            "target_from_start": options.target_from_start,
            "samples": samples.len(),
        }),
    };
    let loading_s = started.elapsed().as_secs_f64();
    let mut rng = SplitMix64::new(options.seed ^ 0xba7c);
    let mut rows = Vec::with_capacity(options.steps);
    let checkpoint_every = (options.steps / 10).max(1);
    let training_started = Instant::now();
    for step in 0..options.steps {
        let batch: Vec<TrainingSample> = (0..options.batch)
            .filter_map(|_| draw.draw(&mut rng).map(|i| samples[i].clone()))
            .collect();
        let losses = trainer.step(&batch)?;
        rows.push((step, training.schedule.rate(step), losses));
        progress(step + 1, options.steps);
        let stopping = stop.load(Ordering::Relaxed);
        if (step + 1) % checkpoint_every == 0 || step + 1 == options.steps || stopping {
            write_outputs(&options.out, &trainer, &meta(step + 1), &rows)?;
        }
        if stopping {
            break;
        }
    }
    let training_s = training_started.elapsed().as_secs_f64();
    let last = rows.last().map(|r| r.2);
    let taken = rows.len();
    Ok(serde_json::to_string_pretty(&serde_json::json!({
        "out": options.out.display().to_string(),
        "episodes": files.len(),
        "des_variants": variants,
        "files": file_reports,
        "samples": samples.len(),
        "source_samples": is_source.iter().filter(|s| **s).count(),
        "expected_source_share": draw.expected_source_share(),
        "parameters": trainer.params.count(),
        "steps": taken,
        "stopped_early": taken < options.steps,
        "loading_s": loading_s,
        "training_s": training_s,
        "samples_per_s": (taken * options.batch) as f64 / training_s.max(1e-9),
        "last_loss": last.map(|l| serde_json::json!({
            "total": l.total, "ego": l.ego, "world": l.world, "prior_seg": l.prior_seg,
        })),
    }))?)
}

#[cfg(test)]
mod tests {
    use std::path::Path;
    use std::sync::atomic::AtomicBool;

    use super::{TrainOptions, run};
    use crate::commands::infer::{self, InferOptions};
    use crate::commands::teacher_cache::TeacherCache;
    use umr_core::des::DesConfig;
    use umr_core::policy::config::PolicyConfig;

    fn json_file(path: &Path) -> serde_json::Value {
        serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
    }

    #[test]
    fn trains_a_tiny_policy_writes_a_checkpoint_that_infer_loads_and_refuses_to_overwrite_it() {
        let sample = Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/sample_lift.npz");
        let dir = tempfile::tempdir().unwrap();
        let options = TrainOptions {
            inputs: vec![sample.clone()],
            out: dir.path().join("model"),
            steps: 30,
            seed: 1,
            batch: 2,
            stride: 16,
            policy: PolicyConfig::tiny(),
            des: 0,
            des_config: DesConfig::default(),
            source_share: None,
            target_from_start: false,
            learning_rate: 1e-3,
            teacher_cache: TeacherCache::new(Some(dir.path().join("cache"))),
            force: false,
            command: "umr train (test)".into(),
        };
        let mut reports = 0;
        let summary = run(&options, &mut |_, _| reports += 1, &AtomicBool::new(false)).unwrap();
        assert_eq!(reports, 30);
        let summary: serde_json::Value = serde_json::from_str(&summary).unwrap();
        assert_eq!(summary["steps"], 30);
        assert_eq!(summary["samples"], 14);
        assert_eq!(summary["files"][0]["foreground"], "teacher", "{summary}");
        let csv = std::fs::read_to_string(options.out.join("loss.csv")).unwrap();
        assert_eq!(csv.lines().count(), 31);
        assert!(csv.starts_with("step,learning_rate,total,ego,world,prior_seg\n"));
        let png = std::fs::read(options.out.join("loss.png")).unwrap();
        assert_eq!(&png[1..4], b"PNG");
        let config = json_file(&options.out.join("config.json"));
        assert_eq!(config["training"]["steps"], 30);
        assert_eq!(config["policy"]["horizon"], 8);

        let predicted = infer::run(&InferOptions {
            model: options.out.clone(),
            input: sample.clone(),
            frame: 40,
            seed: 0,
            repeat: 2,
            trace: None,
            json: true,
        })
        .unwrap();
        let predicted: serde_json::Value = serde_json::from_str(&predicted).unwrap();
        assert_eq!(predicted["ego_actions"].as_array().unwrap().len(), 8);
        assert_eq!(predicted["world_actions"][0].as_array().unwrap().len(), 10);
        assert_eq!(predicted["bridge_residuals"].as_array().unwrap().len(), 10);
        assert_eq!(
            predicted["foreground"]["probability"]
                .as_array()
                .unwrap()
                .len(),
            128
        );

        let scored = crate::commands::eval::run(&crate::commands::eval::EvalOptions {
            model: options.out.clone(),
            inputs: vec![sample.clone()],
            stride: 60,
            seed: 0,
            manipulated: vec![1],
            teacher_cache: options.teacher_cache.clone(),
            json: true,
        })
        .unwrap();
        let scored: serde_json::Value = serde_json::from_str(&scored).unwrap();
        let scores = &scored[0]["scores"];
        assert_eq!(scores["frames"], 4, "{scored}");
        assert!(
            scores["translation_error_m"].as_f64().unwrap() > 0.0,
            "{scored}"
        );
        assert!((0.0..=1.0).contains(&scores["gripper_accuracy"].as_f64().unwrap()));
        assert!(scores.get("prior_seg_iou_labels").is_some(), "{scored}");
        // The sample grasps at frame 70: frames 0 and 60 come before it, 120 and 180 after.
        assert_eq!(scores["before_grasp"]["frames"], 2, "{scored}");
        assert_eq!(scores["from_grasp"]["frames"], 2, "{scored}");

        assert_eq!(predicted["latencies_ms"].as_array().unwrap().len(), 2);

        // A second run into the same directory needs --force; this one adds two DES variants
        // of the source (made in memory, each as many samples as the source), reads the
        // teacher's foreground from the cache, and a stop request ends it after one step with
        // a complete checkpoint. Half of each batch is drawn from the source's own samples.
        let error = run(&options, &mut |_, _| {}, &AtomicBool::new(false)).unwrap_err();
        assert!(error.to_string().contains("--force"), "{error}");
        let mut forced = TrainOptions {
            force: true,
            des: 2,
            source_share: Some(0.5),
            ..options.clone()
        };
        forced.des_config.translate_m = 0.05;
        let summary = run(&forced, &mut |_, _| {}, &AtomicBool::new(true)).unwrap();
        let summary: serde_json::Value = serde_json::from_str(&summary).unwrap();
        assert_eq!(summary["steps"], 1);
        assert_eq!(summary["stopped_early"], true);
        assert_eq!(summary["files"][0]["foreground"], "cache", "{summary}");
        assert_eq!(summary["des_variants"], 2, "{summary}");
        assert_eq!(summary["samples"], 3 * 14, "{summary}");
        assert_eq!(summary["source_samples"], 14, "{summary}");
        assert_eq!(summary["expected_source_share"], 0.5, "{summary}");
        let config = json_file(&options.out.join("config.json"));
        assert_eq!(config["training"]["steps"], 1);
        assert_eq!(config["training"]["source_share"], 0.5, "{config}");
        assert_eq!(config["training"]["des_translate_m"], 0.05, "{config}");
    }
}
