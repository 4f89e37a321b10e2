//! `umr render --bench`: how fast the 3D view draws on the adapter present.
//!
//! * Frame time for one frame of 10 k, 100 k and 1 M points (draw + wait for the GPU), at the
//!   requested size, as the median of repeated frames after warm-up.
//! * CPU time per frame while scrubbing episodes of growing length (same points per frame): the
//!   clouds are uploaded once, so changing frame only re-binds a buffer offset and rebuilds the
//!   small overlay; the figure must stay flat in the number of frames.

use std::time::{Duration, Instant};

use nalgebra::{Isometry3, Vector3};
use umr_core::rng::SplitMix64;

use super::camera::OrbitCamera;
use super::gpu::{Globals, SceneRenderer, SceneTargets};
use super::offscreen::{COLOR_FORMAT, HeadlessGpu, RenderError};
use super::scene::{Overlay, PointInstance};

/// One measured row.
#[derive(Debug, Clone, PartialEq)]
pub struct BenchRow {
    /// What was measured.
    pub label: String,
    /// Median over the repetitions.
    pub median: Duration,
    /// Fastest repetition.
    pub min: Duration,
}

// `unit()` is in [0, 1], so the colour casts cannot lose a sign.
#[allow(clippy::cast_sign_loss)]
fn random_cloud(points: usize, frames: usize, seed: u64) -> Vec<PointInstance> {
    let mut rng = SplitMix64::new(seed);
    let mut unit = move || rng.next_f64() as f32;
    (0..points * frames)
        .map(|_| {
            let p = [unit() - 0.5, unit() - 0.5, unit() * 0.5];
            let c = [(unit() * 255.0) as u8, (unit() * 255.0) as u8, 200, 255];
            PointInstance {
                position: p,
                color: c,
            }
        })
        .collect()
}

fn median_min(mut samples: Vec<Duration>) -> (Duration, Duration) {
    samples.sort_unstable();
    (samples[samples.len() / 2], samples[0])
}

fn encode_frame(
    gpu: &HeadlessGpu,
    renderer: &SceneRenderer,
    target: &SceneTargets,
    frame: usize,
) -> wgpu::CommandBuffer {
    let mut encoder = gpu
        .device
        .create_command_encoder(&wgpu::CommandEncoderDescriptor {
            label: Some("umr bench"),
        });
    target.record(&mut encoder, renderer, frame, wgpu::Color::BLACK);
    encoder.finish()
}

fn wait(gpu: &HeadlessGpu) -> Result<(), RenderError> {
    gpu.device.poll(wgpu::PollType::wait_indefinitely())?;
    Ok(())
}

/// Run the benchmark at `width × height`; `repeats` frames per row.
pub fn run(
    gpu: &HeadlessGpu,
    width: u32,
    height: u32,
    repeats: usize,
) -> Result<Vec<BenchRow>, RenderError> {
    // The same MSAA choice as the viewer.
    let samples = gpu.sample_count();
    let target = SceneTargets::new(
        &gpu.device,
        COLOR_FORMAT,
        [width, height],
        samples,
        wgpu::TextureUsages::empty(),
    );
    let camera = OrbitCamera::framing([-0.5, -0.5, 0.0], [0.5, 0.5, 0.5]);
    let globals = Globals::new(&camera.clip_from_world(width, height), width, height, 2.0);
    let repeats = repeats.max(3);
    let mut rows = Vec::new();
    for points in [10_000usize, 100_000, 1_000_000] {
        let mut renderer = SceneRenderer::new(&gpu.device, COLOR_FORMAT, samples);
        renderer.upload_cloud(&gpu.device, &random_cloud(points, 1, 7), points)?;
        renderer.prepare(&gpu.queue, &globals);
        for _ in 0..2 {
            gpu.queue.submit([encode_frame(gpu, &renderer, &target, 0)]);
            wait(gpu)?;
        }
        let mut times = Vec::with_capacity(repeats);
        for _ in 0..repeats {
            let start = Instant::now();
            gpu.queue.submit([encode_frame(gpu, &renderer, &target, 0)]);
            wait(gpu)?;
            times.push(start.elapsed());
        }
        let (median, min) = median_min(times);
        rows.push(BenchRow {
            label: format!("frame time, {points} points, {width}x{height}"),
            median,
            min,
        });
    }
    // Scrubbing: CPU time per frame change (overlay rebuild + globals + encode + submit).
    let points = 10_000;
    for frames in [10usize, 100, 400] {
        let mut renderer = SceneRenderer::new(&gpu.device, COLOR_FORMAT, samples);
        renderer.upload_cloud(&gpu.device, &random_cloud(points, frames, 11), points)?;
        let poses: Vec<Isometry3<f64>> = (0..frames)
            .map(|i| Isometry3::new(Vector3::new(0.001 * i as f64, 0.0, 0.3), Vector3::zeros()))
            .collect();
        let mut times = Vec::with_capacity(repeats * 4);
        for step in 0..repeats * 4 {
            let frame = (step * 37) % frames;
            let start = Instant::now();
            let mut overlay = Overlay::default();
            let t = poses[frame].translation.vector;
            overlay.markers.push(PointInstance {
                position: [t.x as f32, t.y as f32, t.z as f32],
                color: [255, 0, 255, 255],
            });
            renderer.set_overlay(&gpu.device, &overlay);
            renderer.prepare(&gpu.queue, &globals);
            gpu.queue
                .submit([encode_frame(gpu, &renderer, &target, frame)]);
            times.push(start.elapsed());
            wait(gpu)?;
        }
        let (median, min) = median_min(times);
        rows.push(BenchRow {
            label: format!("scrub CPU time per frame, {frames} frames x {points} points"),
            median,
            min,
        });
    }
    Ok(rows)
}
