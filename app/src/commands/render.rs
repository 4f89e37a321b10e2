//! `umr render FILE --frame T [--horizon H] [--view world|ego] [--camera recording|orbit]
//! --size WxH --out frame.png`: the 3D view rendered offscreen to a PNG, no window needed.

use std::path::Path;

use umr_core::episode::read_npz_file;

use crate::AppError;
use crate::render::offscreen::{HeadlessGpu, RenderRequest, render_image, write_png};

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

/// Render `request` of the episode at `input` into the PNG `output`; returns a report line.
pub fn render(input: &Path, output: &Path, request: &RenderRequest) -> Result<String, AppError> {
    let episode = read_npz_file(input)?;
    if request.frame >= episode.frames() {
        return Err(AppError::InvalidArgument(format!(
            "{}: frame {} is out of range: the episode has {} frames (0..={})",
            input.display(),
            request.frame,
            episode.frames(),
            episode.frames() - 1
        )));
    }
    let gpu = HeadlessGpu::new()?;
    let image = render_image(&gpu, &episode, request)?;
    write_png(output, &image)?;
    Ok(format!(
        "wrote {} ({}x{}, frame {}, adapter {})",
        output.display(),
        image.width,
        image.height,
        request.frame,
        gpu.adapter
    ))
}
