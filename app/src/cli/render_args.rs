//! `umr render`: its arguments, and the request they make.

use std::path::PathBuf;

use clap::Args;
use umr_core::geometry::horizon::DEFAULT_HORIZON;

use super::values::{CameraArg, ColorArg, ViewArg};
use crate::AppError;
use crate::render::offscreen::RenderRequest;
use crate::render::scene::{LayerColoring, OverlayOptions};

/// Arguments of `umr render`.
#[derive(Debug, Args)]
pub struct RenderArgs {
    /// Episode NPZ.
    #[arg(required_unless_present = "bench")]
    pub file: Option<PathBuf>,
    /// Frame t (0-based).
    #[arg(long, required_unless_present = "bench")]
    pub frame: Option<usize>,
    /// Horizon H (≥ 1).
    #[arg(long, default_value_t = DEFAULT_HORIZON)]
    pub horizon: usize,
    /// Show the scene in the world frame or in the current end-effector frame.
    #[arg(long, value_enum, default_value = "world")]
    pub view: ViewArg,
    /// Camera of the world view (default: recording when the file has one).
    #[arg(long, value_enum)]
    pub camera: Option<CameraArg>,
    /// Image size in pixels, width x height (e.g. 640x480).
    #[arg(long, default_value = "640x480")]
    pub size: String,
    /// Splat diameter in pixels.
    #[arg(long, default_value_t = 3.0)]
    pub point_size: f32,
    /// Point colouring (`layer`: labels, or foreground scores at --threshold).
    #[arg(long, value_enum, default_value = "rgb")]
    pub color: ColorArg,
    /// Score threshold of float layers in `--color layer`.
    #[arg(long, default_value_t = 0.5)]
    pub threshold: f64,
    /// Offsets k of the World Flow ghosts, comma-separated, or `none`.
    #[arg(long, value_delimiter = ',', default_value = "16,32")]
    pub ghosts: Vec<String>,
    /// Output PNG.
    #[arg(long, required_unless_present = "bench")]
    pub out: Option<PathBuf>,
    /// Measure frame times (10 k, 100 k, 1 M points) and scrubbing CPU time instead.
    #[arg(long)]
    pub bench: bool,
}

/// Parse `WxH` (e.g. `640x480`).
pub fn parse_size(text: &str) -> Result<(u32, u32), AppError> {
    let bad = || {
        AppError::InvalidArgument(format!(
            "--size `{text}`: expected WIDTHxHEIGHT such as 640x480"
        ))
    };
    let (w, h) = text.split_once(['x', 'X']).ok_or_else(bad)?;
    let (w, h) = (
        w.trim().parse::<u32>().map_err(|_| bad())?,
        h.trim().parse::<u32>().map_err(|_| bad())?,
    );
    if w == 0 || h == 0 {
        return Err(bad());
    }
    Ok((w, h))
}

/// Parse `--ghosts`: offsets k ≥ 1, or `none` alone.
pub fn parse_ghosts(items: &[String]) -> Result<Vec<usize>, AppError> {
    let text = items.join(",");
    let bad = || {
        AppError::InvalidArgument(format!(
            "--ghosts `{text}`: expected offsets k >= 1 such as 16,32, or none"
        ))
    };
    match items {
        [] => Ok(Vec::new()),
        [one] if one.trim().is_empty() || one.trim().eq_ignore_ascii_case("none") => Ok(Vec::new()),
        _ => items
            .iter()
            .map(|part| match part.trim().parse::<usize>() {
                Ok(k) if k >= 1 => Ok(k),
                _ => Err(bad()),
            })
            .collect(),
    }
}

impl RenderArgs {
    /// The request, the input and the output of a render (not `--bench`).
    pub fn request(&self) -> Result<(PathBuf, PathBuf, RenderRequest), AppError> {
        let (width, height) = parse_size(&self.size)?;
        let (Some(file), Some(frame), Some(out)) = (&self.file, self.frame, &self.out) else {
            return Err(AppError::InvalidArgument(
                "render needs FILE, --frame and --out (or --bench)".into(),
            ));
        };
        let request = RenderRequest {
            frame,
            horizon: self.horizon,
            view: self.view.into(),
            camera: self.camera.map(Into::into),
            width,
            height,
            point_size_px: self.point_size,
            color_mode: self.color.into(),
            layer: LayerColoring {
                name: None,
                threshold: self.threshold,
                foreground_only: false,
            },
            overlay: OverlayOptions {
                ghost_ks: parse_ghosts(&self.ghosts)?,
                ..OverlayOptions::default()
            },
        };
        Ok((file.clone(), out.clone(), request))
    }
}
