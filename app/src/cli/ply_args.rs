//! `umr export-ply`: its arguments, and the options they make.

use std::path::PathBuf;

use clap::Args;

use crate::AppError;
use crate::commands::export_ply::ExportPlyOptions;

/// Arguments of `umr export-ply`.
#[derive(Debug, Args)]
pub struct ExportPlyArgs {
    /// Episode NPZ.
    pub file: PathBuf,
    /// Frame t (0-based).
    #[arg(long)]
    pub frame: usize,
    /// The PLY file written.
    #[arg(long)]
    pub out: PathBuf,
    /// Replace an existing output file.
    #[arg(long)]
    pub force: bool,
}

impl TryFrom<ExportPlyArgs> for ExportPlyOptions {
    type Error = AppError;

    fn try_from(args: ExportPlyArgs) -> Result<Self, AppError> {
        Ok(Self {
            input: args.file,
            frame: args.frame,
            output: args.out,
            force: args.force,
        })
    }
}
