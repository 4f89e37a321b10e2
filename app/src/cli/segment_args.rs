//! `umr segment`: its arguments, and the options they make (the teacher's config validated
//! under the flags).

use std::path::PathBuf;

use clap::Args;
use umr_core::segmentation::{LabelRoles, TeacherConfig};

use super::batch_args::BatchArgs;
use super::flag_error;
use crate::AppError;
use crate::batch::{InputKind, is_batch};
use crate::commands::dataset_run::{DatasetJob, DatasetRun, Planned};
use crate::commands::segment::SegmentOptions;

/// Arguments of `umr segment`.
#[derive(Debug, Args)]
pub struct SegmentArgs {
    /// Episode NPZ; or a dataset: directories, quoted globs (`'data/**/*.npz'`) or several
    /// files, each segmented into OUT at its relative path.
    #[arg(required = true, value_name = "FILE|DIR|GLOB")]
    pub files: Vec<PathBuf>,
    /// Write the episode with the layers added (atomic; never over the input); for a
    /// dataset, the output directory.
    #[arg(long, required_unless_present = "eval")]
    pub out: Option<PathBuf>,
    /// Ground truth NPZ with `labels` (T, N): print recall and false-positive rates.
    #[arg(long)]
    pub eval: Option<PathBuf>,
    /// Temporal offsets k, comma-separated (both signs are used).
    #[arg(long, value_delimiter = ',', default_values_t = [1, 2, 4, 8, 16, 31])]
    pub offsets: Vec<i64>,
    /// Threshold on q for the scores.
    #[arg(long, default_value_t = 0.5)]
    pub threshold: f64,
    /// Labels of the manipulated object(s), comma-separated.
    #[arg(long, value_delimiter = ',', default_values_t = [1])]
    pub manipulated: Vec<i64>,
    /// Labels not scored (robot, supports), comma-separated.
    #[arg(long, value_delimiter = ',', default_values_t = [2, 3, 4])]
    pub ignored: Vec<i64>,
    /// Labels of objects never touched (scored like background), comma-separated.
    #[arg(long, value_delimiter = ',')]
    pub untouched: Vec<i64>,
    /// Labels of place targets (the object something is placed on), comma-separated: scored by
    /// recall from the start of the place on and by false positives before it.
    #[arg(long, value_delimiter = ',')]
    pub target: Vec<i64>,
    /// Replace an existing output file.
    #[arg(long)]
    pub force: bool,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
    /// Answer every co-motion question exactly, none skipped or bounded (the same result,
    /// slower: for benchmarks).
    #[arg(long)]
    pub every_question: bool,
    /// Dataset runs.
    #[command(flatten)]
    pub batch: BatchArgs,
}

impl SegmentArgs {
    /// One episode, or a dataset run.
    ///
    /// # Errors
    /// An invalid setting; `--eval` or no `--out` for a dataset.
    pub fn plan(self) -> Result<Planned<SegmentOptions>, AppError> {
        let dataset = self.batch.given() || is_batch(&self.files, InputKind::Episodes);
        let (files, batch, json) = (self.files.clone(), self.batch.clone(), self.json);
        let options = SegmentOptions::try_from(self)?;
        if !dataset {
            return Ok(Planned::One(options));
        }
        if options.eval.is_some() {
            return Err(AppError::InvalidArgument(
                "--eval scores one episode against its truth file; a dataset takes --out only"
                    .into(),
            ));
        }
        let out = options
            .out
            .clone()
            .ok_or_else(|| AppError::InvalidArgument("a dataset needs --out DIR".into()))?;
        Ok(Planned::Dataset(Box::new(DatasetRun {
            settings: batch.settings("segment", out)?,
            job: DatasetJob::Segment(options),
            inputs: files,
            json,
        })))
    }
}

impl TryFrom<SegmentArgs> for SegmentOptions {
    type Error = AppError;

    fn try_from(args: SegmentArgs) -> Result<Self, AppError> {
        let config = TeacherConfig {
            offsets: args.offsets,
            shortcuts: !args.every_question,
            ..TeacherConfig::default()
        };
        config.validate().map_err(|e| flag_error(&e))?;
        Ok(Self {
            input: args.files.first().cloned().unwrap_or_default(),
            config,
            out: args.out,
            eval: args.eval,
            roles: LabelRoles {
                manipulated: args.manipulated,
                ignored: args.ignored,
                untouched: args.untouched,
                target: args.target,
            },
            threshold: args.threshold,
            force: args.force,
            json: args.json,
        })
    }
}
