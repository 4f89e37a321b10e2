//! `umr train`, `umr infer` and `umr eval`: their arguments, and the options they make.

use std::path::PathBuf;

use clap::{Args, ValueEnum};
use umr_core::des::DesConfig;
use umr_core::policy::config::{Activation, PolicyConfig};
use umr_core::policy::flow_matching::EULER_STEPS;

use crate::AppError;
use crate::commands::eval::EvalOptions;
use crate::commands::infer::InferOptions;
use crate::commands::teacher_cache::TeacherCache;
use crate::commands::train::TrainOptions;

/// The network's size.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum PolicySize {
    /// The default (about 0.56 M parameters).
    Default,
    /// The tests' (under 50 k parameters): seconds per hundred steps.
    Tiny,
}

/// The MLPs' nonlinearity.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ActivationArg {
    /// max(x, 0), the default: cheapest on a CPU.
    Relu,
    /// GELU, tanh approximation.
    Gelu,
}

/// The teacher cache that `--teacher-cache DIR` / `--no-teacher-cache` ask for.
fn teacher_cache(dir: Option<PathBuf>, none: bool) -> TeacherCache {
    TeacherCache::new(if none {
        None
    } else {
        dir.or_else(TeacherCache::default_dir)
    })
}

/// Arguments of `umr train`.
#[derive(Debug, Args)]
pub struct TrainArgs {
    /// Episode files, directories of them (`*.npz`, not `*.truth.npz`, recursively) or quoted
    /// globs (`'data/**/*.npz'`).
    #[arg(required = true)]
    pub data: Vec<PathBuf>,
    /// Checkpoint directory (gets model.safetensors, config.json, loss.csv, loss.png).
    #[arg(long)]
    pub out: PathBuf,
    /// Optimiser steps.
    #[arg(long, default_value_t = 2000)]
    pub steps: usize,
    /// Seed of the weights, batches and noise.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Samples per step.
    #[arg(long, default_value_t = 8)]
    pub batch: usize,
    /// Take a sample every this many frames.
    #[arg(long, default_value_t = 2)]
    pub stride: usize,
    /// Network size.
    #[arg(long, value_enum, default_value = "default")]
    pub size: PolicySize,
    /// The MLPs' nonlinearity.
    #[arg(long, value_enum, default_value = "relu")]
    pub activation: ActivationArg,
    /// Peak learning rate of the warm-up cosine schedule.
    #[arg(long, default_value_t = 1e-3)]
    pub learning_rate: f64,
    /// The length unit (mm) of the coordinates the network sees.
    #[arg(long, default_value_t = 100)]
    pub coordinate_unit_mm: usize,
    /// DES variants per source episode, made in memory for training (seeded by --seed).
    #[arg(long, default_value_t = 0)]
    pub des: usize,
    /// With --des: the share of each batch drawn from the source demonstrations' own samples,
    /// the rest from their variants, in [0, 1] (default: in proportion to their numbers, N / (N
    /// + 1) variants with --des N).
    #[arg(long)]
    pub source_share: Option<f64>,
    /// With --des: radius (m) of the disc each object's planar translation is drawn from. Make
    /// the variants cover the placements the policy will meet: the demonstrations' own range
    /// widened by this much.
    #[arg(long, default_value_t = DesConfig::default().translate_m)]
    pub des_translate_m: f64,
    /// With --des: largest yaw (rad) about the vertical axis through an object.
    #[arg(long, default_value_t = DesConfig::default().yaw_rad)]
    pub des_yaw_rad: f64,
    /// Mark every place target (the object a carry is put on) as foreground from the first
    /// frame, not only from the start of the place as the teacher does: `PriorSeg` learns to
    /// see the target, and fine tokens cover it while the policy reaches and carries.
    #[arg(long)]
    pub target_from_start: bool,
    /// Cache the segmentation teacher's foregrounds here (default: `$UMR_CACHE_DIR/teacher`,
    /// `$XDG_CACHE_HOME/umr/teacher` or `~/.cache/umr/teacher`).
    #[arg(long, conflicts_with = "no_teacher_cache")]
    pub teacher_cache: Option<PathBuf>,
    /// Run the teacher for every file without a foreground layer, caching nothing.
    #[arg(long)]
    pub no_teacher_cache: bool,
    /// Replace an existing checkpoint in --out.
    #[arg(long)]
    pub force: bool,
}

impl TryFrom<TrainArgs> for TrainOptions {
    type Error = AppError;

    fn try_from(args: TrainArgs) -> Result<Self, AppError> {
        if !(args.learning_rate.is_finite() && args.learning_rate > 0.0) {
            return Err(AppError::InvalidArgument(format!(
                "--learning-rate must be a positive number, not {}",
                args.learning_rate
            )));
        }
        if let Some(share) = args.source_share {
            if args.des == 0 {
                return Err(AppError::InvalidArgument(
                    "--source-share needs --des: without variants every sample is a source's"
                        .into(),
                ));
            }
            if !(0.0..=1.0).contains(&share) {
                return Err(AppError::InvalidArgument(format!(
                    "--source-share must be a fraction in [0, 1], not {share}"
                )));
            }
        }
        let des_config = DesConfig {
            translate_m: args.des_translate_m,
            yaw_rad: args.des_yaw_rad,
            ..DesConfig::default()
        };
        des_config
            .validate()
            .map_err(|e| super::prefixed_flag_error("des-", &e))?;
        for (flag, value) in [
            ("--steps", args.steps),
            ("--batch", args.batch),
            ("--stride", args.stride),
        ] {
            if value == 0 {
                return Err(AppError::InvalidArgument(format!(
                    "{flag} must be at least 1, not 0"
                )));
            }
        }
        // `umr`, not the path the binary was started from: the record speaks of the command.
        let command = std::iter::once("umr".to_string())
            .chain(std::env::args().skip(1))
            .collect::<Vec<_>>()
            .join(" ");
        Ok(Self {
            inputs: args.data,
            out: args.out,
            steps: args.steps,
            seed: args.seed,
            batch: args.batch,
            stride: args.stride,
            policy: PolicyConfig {
                coordinate_unit_mm: args.coordinate_unit_mm,
                activation: match args.activation {
                    ActivationArg::Relu => Activation::Relu,
                    ActivationArg::Gelu => Activation::Gelu,
                },
                ..match args.size {
                    PolicySize::Default => PolicyConfig::default(),
                    PolicySize::Tiny => PolicyConfig::tiny(),
                }
            },
            des: args.des,
            des_config,
            source_share: args.source_share,
            target_from_start: args.target_from_start,
            learning_rate: args.learning_rate,
            teacher_cache: teacher_cache(args.teacher_cache, args.no_teacher_cache),
            force: args.force,
            command,
        })
    }
}

/// Arguments of `umr infer`.
#[derive(Debug, Args)]
pub struct InferArgs {
    /// Checkpoint directory (from `umr train`).
    pub model: PathBuf,
    /// Episode NPZ.
    pub file: PathBuf,
    /// Frame t (0-based).
    #[arg(long)]
    pub frame: usize,
    /// Seed of the cloud subsample and the prior.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Predict this many times and report every latency and their median (a benchmark).
    #[arg(long, default_value_t = 1)]
    pub repeat: usize,
    /// Write the inputs and outputs of one velocity evaluation to this NPZ (for
    /// `bench/policy_numpy.py`).
    #[arg(long)]
    pub trace: Option<PathBuf>,
    /// Euler steps taken before the traced evaluation (0 = the prior, at most 9).
    #[arg(long, default_value_t = 3, requires = "trace")]
    pub trace_step: usize,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

impl TryFrom<InferArgs> for InferOptions {
    type Error = AppError;

    fn try_from(args: InferArgs) -> Result<Self, AppError> {
        if args.trace_step >= EULER_STEPS {
            return Err(AppError::InvalidArgument(format!(
                "--trace-step must be below the {EULER_STEPS} Euler steps, not {}",
                args.trace_step
            )));
        }
        if args.repeat == 0 {
            return Err(AppError::InvalidArgument(
                "--repeat must be at least 1, not 0".into(),
            ));
        }
        Ok(Self {
            model: args.model,
            input: args.file,
            frame: args.frame,
            seed: args.seed,
            repeat: args.repeat,
            trace: args.trace.map(|path| (path, args.trace_step)),
            json: args.json,
        })
    }
}

/// Arguments of `umr eval`.
#[derive(Debug, Args)]
pub struct EvalArgs {
    /// Checkpoint directory (from `umr train`).
    pub model: PathBuf,
    /// Episode NPZ files.
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// Predict at every this many frames.
    #[arg(long, default_value_t = 8)]
    pub stride: usize,
    /// Seed of the cloud subsamples and the priors.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Labels of the manipulated object(s) in a `labels` layer, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "1")]
    pub manipulated: Vec<i64>,
    /// Cache the segmentation teacher's foregrounds here (default: `$UMR_CACHE_DIR/teacher`,
    /// `$XDG_CACHE_HOME/umr/teacher` or `~/.cache/umr/teacher`).
    #[arg(long, conflicts_with = "no_teacher_cache")]
    pub teacher_cache: Option<PathBuf>,
    /// Run the teacher for every file without a foreground layer, caching nothing.
    #[arg(long)]
    pub no_teacher_cache: bool,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

impl TryFrom<EvalArgs> for EvalOptions {
    type Error = AppError;

    fn try_from(args: EvalArgs) -> Result<Self, AppError> {
        if args.stride == 0 {
            return Err(AppError::InvalidArgument(
                "--stride must be at least 1, not 0".into(),
            ));
        }
        Ok(Self {
            model: args.model,
            inputs: args.files,
            stride: args.stride,
            seed: args.seed,
            manipulated: args.manipulated,
            teacher_cache: teacher_cache(args.teacher_cache, args.no_teacher_cache),
            json: args.json,
        })
    }
}
