//! `umr segment`: its arguments, and the options they make (the teacher's config validated
//! under the flags).

use std::path::PathBuf;

use clap::Args;
use umr_core::segmentation::{LabelRoles, TeacherConfig};

use super::flag_error;
use crate::AppError;
use crate::commands::segment::SegmentOptions;

/// Arguments of `umr segment`.
#[derive(Debug, Args)]
pub struct SegmentArgs {
    /// Episode NPZ.
    pub file: PathBuf,
    /// Write the episode with the layers added (atomic; never over the input).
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
            input: args.file,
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
