//! `umr render FILE --frame T [--horizon H] [--view world|ego] [--camera recording|orbit]
//! --size WxH --out frame.png`: the 3D view rendered offscreen to a PNG, no window needed.

use std::fmt::Write as _;
use std::path::Path;

use umr_core::episode::read_npz_file;

use crate::AppError;
use crate::render::offscreen::{HeadlessGpu, RenderRequest, render_image, write_png};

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
