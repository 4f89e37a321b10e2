//! `umr infer MODEL FILE --frame T [--seed S] [--json]`: one prediction of a trained policy at a
//! frame of a demonstration: both chunks (`ego_actions`, `world_actions`, H 10-vectors each,
//! physical units), `PriorSeg`'s foreground for the subsampled cloud (with each point's index in
//! the frame), the bridge residual after every Euler step, the World–Ego consistency of the
//! result, and the latency (with `--repeat N`, the median of N predictions, each stage's median
//! and every latency: the benchmark of BENCHMARKS.md). `--trace FILE [--trace-step K]` writes the
//! inputs and outputs of one velocity evaluation for an independent implementation to check
//! (`bench/policy_numpy.py`).

use std::path::PathBuf;
use std::time::Instant;

use umr_core::episode::npz::write_npz_arrays_file;
use umr_core::episode::{Compression, read_npz_file};
use umr_core::policy::batch::Observation;
use umr_core::policy::checkpoint::{CONFIG_FILE, WEIGHTS_FILE, load};
use umr_core::policy::infer::{ChunkDistance, Inference};
use umr_core::policy::trace::forward_trace;

use super::output_guard::check_outputs;

use crate::AppError;

/// What `infer` does.
#[derive(Debug, Clone)]
pub struct InferOptions {
    /// The checkpoint directory.
    pub model: PathBuf,
    /// The episode.
    pub input: PathBuf,
    /// Frame t.
    pub frame: usize,
    /// Seed of the cloud subsample and the prior.
    pub seed: u64,
    /// Predictions to time (the first one's output is printed; all are the same).
    pub repeat: usize,
    /// Write the forward-pass trace ([`umr_core::policy::trace`]) of the velocity evaluation
    /// after this many Euler steps to this NPZ file.
    pub trace: Option<(PathBuf, usize)>,
    /// Print JSON instead of text.
    pub json: bool,
}

fn distance_json(d: &ChunkDistance) -> serde_json::Value {
    serde_json::json!({
        "translation_mm": d.translation_m * 1e3,
        "rotation_deg": d.rotation_rad.to_degrees(),
    })
}

/// Predict.
///
/// # Errors
/// [`AppError`] for a bad checkpoint, episode or frame.
pub fn run(options: &InferOptions) -> Result<String, AppError> {
    if let Some((path, _)) = &options.trace {
        // A trace is a derived file: replaced freely, but never one of the inputs.
        let inputs = [
            options.input.clone(),
            options.model.join(WEIGHTS_FILE),
            options.model.join(CONFIG_FILE),
        ];
        check_outputs(&inputs, std::slice::from_ref(path), true)?;
    }
    let (policy, params, meta) = load(&options.model)?;
    let episode = read_npz_file(&options.input)?;
    if options.frame >= episode.frames() {
        return Err(AppError::InvalidArgument(format!(
            "{}: --frame {} is past the last frame {}",
            options.input.display(),
            options.frame,
            episode.frames().saturating_sub(1)
        )));
    }
    let mut runs = Vec::with_capacity(options.repeat);
    let mut first = None;
    for _ in 0..options.repeat {
        let started = Instant::now();
        let observation =
            Observation::from_episode(&episode, options.frame, policy.config(), options.seed);
        let indices = observation.cloud_indices.clone();
        let observed_s = started.elapsed().as_secs_f64();
        let inference = Inference::new(&policy, meta.stats(), observation, options.seed)?;
        let encoded_s = started.elapsed().as_secs_f64();
        let prediction = inference.finish()?;
        let latency_s = started.elapsed().as_secs_f64();
        runs.push([
            observed_s,
            encoded_s - observed_s,
            latency_s - encoded_s,
            latency_s,
        ]);
        first.get_or_insert((prediction, indices));
    }
    let (prediction, indices) = first
        .ok_or_else(|| AppError::InvalidArgument("--repeat must be at least 1, not 0".into()))?;
    if let Some((path, steps)) = &options.trace {
        let observation =
            Observation::from_episode(&episode, options.frame, policy.config(), options.seed);
        let mut inference = Inference::new(&policy, meta.stats(), observation, options.seed)?;
        for _ in 0..*steps {
            inference.step()?;
        }
        write_npz_arrays_file(path, &forward_trace(&inference)?, Compression::Stored)?;
    }
    let median_ms = |stage: usize| {
        let mut values: Vec<f64> = runs.iter().map(|r| r[stage] * 1e3).collect();
        values.sort_by(f64::total_cmp);
        values[values.len() / 2]
    };
    let latency_s = median_ms(3) / 1e3;
    let json = serde_json::json!({
        "model": options.model.display().to_string(),
        "file": options.input.display().to_string(),
        "frame": options.frame,
        "seed": options.seed,
        "parameters": params.count(),
        "ego_actions": prediction.ego,
        "world_actions": prediction.world,
        "foreground": { "indices": indices, "probability": prediction.foreground },
        "bridge_residuals": prediction.bridge_residuals.iter().map(distance_json).collect::<Vec<_>>(),
        "consistency": distance_json(&prediction.consistency),
        "activation": policy.config().activation,
        "latency_ms": latency_s * 1e3,
        "latencies_ms": runs.iter().map(|r| r[3] * 1e3).collect::<Vec<_>>(),
        "stages_ms": {
            "observation": median_ms(0),
            "prior_seg_and_encoders": median_ms(1),
            "euler_steps": median_ms(2),
        },
    });
    if options.json {
        return Ok(serde_json::to_string_pretty(&json)?);
    }
    let first = prediction.ego.first().copied().unwrap_or_default();
    let last = prediction.ego.last().copied().unwrap_or_default();
    Ok(format!(
        "{} frame {}: {} steps predicted in {:.1} ms\n  ego step 1: t = [{:.4}, {:.4}, {:.4}] m, gripper {:.2}\n  ego step {}: t = [{:.4}, {:.4}, {:.4}] m, gripper {:.2}\n  World-Ego consistency {:.2} mm, {:.2} deg; foreground {} of {} points",
        options.input.display(),
        options.frame,
        prediction.ego.len(),
        latency_s * 1e3,
        first[0],
        first[1],
        first[2],
        first[9],
        prediction.ego.len(),
        last[0],
        last[1],
        last[2],
        last[9],
        prediction.consistency.translation_m * 1e3,
        prediction.consistency.rotation_rad.to_degrees(),
        prediction.foreground.iter().filter(|p| **p >= 0.5).count(),
        prediction.foreground.len(),
    ))
}
