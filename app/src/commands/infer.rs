//! `umr infer MODEL FILE --frame T [--seed S] [--json]`: one prediction of a trained policy at a
//! frame of a demonstration: both chunks (`ego_actions`, `world_actions`, H 10-vectors each,
//! physical units), `PriorSeg`'s foreground for the subsampled cloud (with each point's index in
//! the frame), the bridge residual after every Euler step, the World–Ego consistency of the
//! result, and the latency.

use std::path::PathBuf;
use std::time::Instant;

use umr_core::episode::read_npz_file;
use umr_core::policy::batch::Observation;
use umr_core::policy::checkpoint::load;
use umr_core::policy::infer::{ChunkDistance, Inference};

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
    let started = Instant::now();
    let observation =
        Observation::from_episode(&episode, options.frame, policy.config(), options.seed);
    let indices = observation.cloud_indices.clone();
    let observed_s = started.elapsed().as_secs_f64();
    let inference = Inference::new(&policy, meta.stats(), observation, options.seed)?;
    let encoded_s = started.elapsed().as_secs_f64();
    let prediction = inference.finish()?;
    let latency_s = started.elapsed().as_secs_f64();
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
        "latency_ms": latency_s * 1e3,
        "stages_ms": {
            "observation": observed_s * 1e3,
            "prior_seg_and_encoders": (encoded_s - observed_s) * 1e3,
            "euler_steps": (latency_s - encoded_s) * 1e3,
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
