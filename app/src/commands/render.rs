//! `umr render FILE --frame T [--horizon H] [--view world|ego] [--camera recording|orbit]
//! --size WxH --out frame.png`: the 3D view rendered offscreen to a PNG, no window needed.

use std::path::Path;

use umr_core::episode::read_npz_file;

use crate::AppError;
use crate::render::offscreen::{HeadlessGpu, RenderRequest, render_image, write_png};
use std::fmt::Write as _;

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

/// Parse `--ghosts`: comma-separated offsets k ≥ 1, or `none`.
pub fn parse_ghosts(text: &str) -> Result<Vec<usize>, AppError> {
    let text = text.trim();
    if text.is_empty() || text.eq_ignore_ascii_case("none") {
        return Ok(Vec::new());
    }
    text.split(',')
        .map(|part| match part.trim().parse::<usize>() {
            Ok(k) if k >= 1 => Ok(k),
            _ => Err(AppError::InvalidArgument(format!(
                "--ghosts `{text}`: expected offsets k >= 1 such as 16,32, or none"
            ))),
        })
        .collect()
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

/// `umr render --bench`: the table of [`crate::render::bench::run`] on the adapter present.
pub fn bench(width: u32, height: u32) -> Result<String, AppError> {
    let gpu = HeadlessGpu::new()?;
    let rows = crate::render::bench::run(&gpu, width, height, 20)?;
    let mut out = format!("adapter: {} (MSAA x{})\n", gpu.adapter, gpu.sample_count());
    for row in rows {
        let fps = 1.0 / row.median.as_secs_f64().max(1e-9);
        let _ = writeln!(
            out,
            "{:<58} median {:>9.3} ms  min {:>9.3} ms  ({fps:.1} /s)",
            row.label,
            row.median.as_secs_f64() * 1e3,
            row.min.as_secs_f64() * 1e3
        );
    }
    Ok(out)
}
