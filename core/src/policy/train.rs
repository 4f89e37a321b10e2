//! Training by coupled flow matching (paper eqs. 9–10): for each sample, ε ~ N(0, I), the
//! coupled prior `z^E = μ_E + σ_E ε`, `z^W = Φ_C(z^E)` normalised per stream, τ = 1 − s with
//! s ~ Beta(1.5, 1), `x_τ = (1 − τ) z + τ a` and `u = a − z` in each stream's normalised space;
//! the loss is
//!
//! ```text
//!   L = L_E + λ_W L_W + λ_seg L_PriorSeg
//! ```
//!
//! with masked mean squared velocity errors and a numerically stable binary cross-entropy with
//! logits against the teacher's q, `max(x, 0) − x y + log(1 + e^{−|x|})` (candle-nn's goes
//! through `sigmoid().log()` and turns NaN at large logits). `AdamW` on a warm-up cosine schedule;
//! every draw comes from the trainer's seeded sampler.

use candle_core::{DType, Result, Tensor};
use candle_nn::optim::{AdamW, Optimizer as _, ParamsAdamW};

use super::batch::{Observation, flow_tensors, observation_tensors};
use super::chunk_targets::ChunkTargets;
use super::config::PolicyConfig;
use super::coupling::{Action10, Normalization, coupled_prior};
use super::flow_matching::{flow_time, interpolate, velocity_target};
use super::model::{Policy, tensor};
use super::params::Params;
use super::sampling::Sampler;
use super::schedule::CosineSchedule;

/// One training example: an observation, the teacher's q per cloud point, and the targets.
#[derive(Debug, Clone)]
pub struct TrainingSample {
    /// What the policy sees.
    pub observation: Observation,
    /// The teacher's q for each cloud point of the observation.
    pub foreground: Vec<f32>,
    /// The Ego and World chunks and their mask.
    pub targets: ChunkTargets,
}

/// Weights of the loss terms and the optimiser's settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrainingConfig {
    /// `λ_W`.
    pub world_weight: f64,
    /// `λ_seg`.
    pub seg_weight: f64,
    /// The learning-rate schedule.
    pub schedule: CosineSchedule,
    /// `AdamW`'s weight decay.
    pub weight_decay: f64,
}

impl TrainingConfig {
    /// The defaults for `steps` steps: `λ_W` = 1, `λ_seg` = 0.1, peak rate 1e-3 after 5 % warm-up,
    /// decaying to a tenth, weight decay 1e-4.
    #[must_use]
    pub fn for_steps(steps: usize) -> Self {
        Self {
            world_weight: 1.0,
            seg_weight: 0.1,
            schedule: CosineSchedule {
                peak: 1e-3,
                warmup_steps: steps / 20,
                total_steps: steps,
                floor: 0.1,
            },
            weight_decay: 1e-4,
        }
    }
}

/// The loss of one step, per term.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Losses {
    /// `L_E + λ_W L_W + λ_seg L_PriorSeg`.
    pub total: f32,
    /// Ego velocity error.
    pub ego: f32,
    /// World velocity error.
    pub world: f32,
    /// `PriorSeg` cross-entropy.
    pub prior_seg: f32,
}

/// The numerically stable mean binary cross-entropy of `logits` against `targets` in [0, 1].
///
/// # Errors
/// candle's, for mismatched shapes.
pub fn bce_with_logits(logits: &Tensor, targets: &Tensor) -> Result<Tensor> {
    let softplus = (logits.abs()?.neg()?.exp()? + 1.0)?.log()?;
    (logits.relu()? - (logits * targets)?)?
        .add(&softplus)?
        .mean_all()
}

/// The mean squared error of `prediction` against `target` (B, H, 10) over the steps `mask`
/// (B, H) keeps.
///
/// # Errors
/// candle's, for mismatched shapes.
pub fn masked_mse(prediction: &Tensor, target: &Tensor, mask: &Tensor) -> Result<Tensor> {
    let squared = (prediction - target)?.sqr()?.sum_keepdim(2)?.squeeze(2)?;
    let kept = mask.sum_all()?.maximum(1.0)?;
    ((squared * mask)?.sum_all()? / (kept * 10.0)?)?.to_dtype(DType::F32)
}

/// The stream statistics of a training set: every in-episode target step, per stream (index 0
/// World, 1 Ego); `None` when there is none.
#[must_use]
pub fn stream_statistics(samples: &[TrainingSample]) -> Option<[Normalization; 2]> {
    let collect = |world: bool| -> Vec<Action10> {
        samples
            .iter()
            .flat_map(|s| {
                let chunk = if world {
                    &s.targets.world
                } else {
                    &s.targets.ego
                };
                chunk
                    .iter()
                    .zip(&s.targets.mask)
                    .filter(|(_, m)| **m)
                    .map(|(a, _)| *a)
            })
            .collect()
    };
    Some([
        Normalization::of(&collect(true))?,
        Normalization::of(&collect(false))?,
    ])
}

/// The policy, its parameters, the optimiser and the seeded sampler.
pub struct Trainer {
    /// The network.
    pub policy: Policy,
    /// Its parameters.
    pub params: Params,
    /// Stream statistics (index 0 World, 1 Ego).
    pub stats: [Normalization; 2],
    optimizer: AdamW,
    config: TrainingConfig,
    sampler: Sampler,
    step: usize,
}

impl Trainer {
    /// A new network from `seed` and its optimiser.
    ///
    /// # Errors
    /// candle's.
    pub fn new(
        policy_config: &PolicyConfig,
        config: TrainingConfig,
        stats: [Normalization; 2],
        seed: u64,
    ) -> Result<Self> {
        let mut params = Params::new(seed);
        let policy = Policy::new(&mut params, policy_config)?;
        let optimizer = AdamW::new(
            params.vars(),
            ParamsAdamW {
                lr: config.schedule.rate(0),
                weight_decay: config.weight_decay,
                ..ParamsAdamW::default()
            },
        )?;
        Ok(Self {
            policy,
            params,
            stats,
            optimizer,
            config,
            sampler: Sampler::new(seed ^ 0x5eed_f10e),
            step: 0,
        })
    }

    /// Steps taken.
    #[must_use]
    pub fn steps(&self) -> usize {
        self.step
    }

    /// The loss of `batch` (no update), drawing the prior and τ from the sampler.
    ///
    /// # Errors
    /// candle's.
    pub fn loss(&mut self, batch: &[TrainingSample]) -> Result<(Tensor, Losses)> {
        let config = self.policy.config().clone();
        let device = self.params.device().clone();
        let observations: Vec<Observation> = batch.iter().map(|s| s.observation.clone()).collect();
        let foreground: Vec<Vec<bool>> = batch
            .iter()
            .map(|s| s.foreground.iter().map(|q| *q >= 0.5).collect())
            .collect();
        let seed = self.sampler.uniform().to_bits();
        let (observed, _) =
            observation_tensors(&observations, &foreground, &config, seed, &device)?;
        let mut x = Vec::with_capacity(batch.len());
        let mut velocity: [Vec<f32>; 2] = Default::default();
        let mut mask = Vec::new();
        let mut taus = Vec::new();
        let mut poses = Vec::new();
        for sample in batch {
            let epsilon: Vec<Action10> = (0..config.horizon)
                .map(|_| {
                    std::array::from_fn(|_| {
                        #[allow(clippy::cast_possible_truncation)]
                        let v = self.sampler.normal() as f32;
                        v
                    })
                })
                .collect();
            let pose = sample.observation.world_from_ee;
            let (z_ego, z_world) = coupled_prior(&pose, &epsilon, &self.stats[1], &self.stats[0]);
            let a_world: Vec<Action10> = sample
                .targets
                .world
                .iter()
                .map(|a| self.stats[0].normalize(a))
                .collect();
            let a_ego: Vec<Action10> = sample
                .targets
                .ego
                .iter()
                .map(|a| self.stats[1].normalize(a))
                .collect();
            let tau = flow_time(&mut self.sampler);
            x.push([
                interpolate(&z_world, &a_world, tau),
                interpolate(&z_ego, &a_ego, tau),
            ]);
            velocity[0].extend(velocity_target(&z_world, &a_world).iter().flatten());
            velocity[1].extend(velocity_target(&z_ego, &a_ego).iter().flatten());
            mask.extend(
                sample
                    .targets
                    .mask
                    .iter()
                    .map(|m| if *m { 1f32 } else { 0.0 }),
            );
            taus.push(tau);
            poses.push(pose);
        }
        let flow = flow_tensors(
            &x,
            (&poses, &taus),
            &self.stats,
            config.coordinate_unit_m(),
            &device,
        )?;
        let encoded = self.policy.encode(&observed)?;
        let predicted = self.policy.velocity(&encoded, &flow)?;
        let shape = [batch.len(), config.horizon, 10];
        let mask = tensor(mask, &[batch.len(), config.horizon], &device)?;
        let [vw, ve] = velocity;
        let world = masked_mse(&predicted[0], &tensor(vw, &shape, &device)?, &mask)?;
        let ego = masked_mse(&predicted[1], &tensor(ve, &shape, &device)?, &mask)?;
        let cloud = batch.first().map_or(0, |s| s.observation.cloud_len());
        let logits = self
            .policy
            .prior_seg(&observed.seg_points)?
            .narrow(1, 0, cloud)?;
        let q: Vec<f32> = batch
            .iter()
            .flat_map(|s| s.foreground.iter().copied())
            .collect();
        let prior_seg = bce_with_logits(&logits, &tensor(q, &[batch.len(), cloud], &device)?)?;
        let total = ((&ego + (&world * self.config.world_weight)?)?
            + (&prior_seg * self.config.seg_weight)?)?;
        let losses = Losses {
            total: total.to_scalar::<f32>()?,
            ego: ego.to_scalar::<f32>()?,
            world: world.to_scalar::<f32>()?,
            prior_seg: prior_seg.to_scalar::<f32>()?,
        };
        Ok((total, losses))
    }

    /// One optimiser step on `batch`.
    ///
    /// # Errors
    /// candle's, or a non-finite loss.
    pub fn step(&mut self, batch: &[TrainingSample]) -> Result<Losses> {
        self.optimizer
            .set_learning_rate(self.config.schedule.rate(self.step));
        let (total, losses) = self.loss(batch)?;
        if !losses.total.is_finite() {
            return Err(candle_core::Error::Msg(format!(
                "the loss is not finite at step {}: {losses:?}",
                self.step
            )));
        }
        self.optimizer.backward_step(&total)?;
        self.step += 1;
        Ok(losses)
    }
}

#[cfg(test)]
#[allow(clippy::float_cmp)] // labels are exact small integers
mod tests {
    use super::{Trainer, TrainingConfig, TrainingSample, bce_with_logits, stream_statistics};
    use crate::episode::read_npz_file;
    use crate::policy::batch::Observation;
    use crate::policy::chunk_targets::chunk_targets;
    use crate::policy::config::PolicyConfig;
    use crate::policy::infer::{Inference, chunk_distance};
    use candle_core::{Device, Tensor};

    fn sample(config: &PolicyConfig, frame: usize) -> TrainingSample {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../assets/sample_lift.npz");
        let episode = read_npz_file(std::path::Path::new(path)).unwrap();
        let observation = Observation::from_episode(&episode, frame, config, 1);
        let labels = episode
            .layer("labels")
            .unwrap()
            .array
            .data
            .to_f64_vec()
            .unwrap();
        let n = episode.points_per_frame();
        let foreground = observation
            .cloud_indices
            .iter()
            .map(|&i| {
                if labels[frame * n + i] == 1.0 {
                    1.0
                } else {
                    0.0
                }
            })
            .collect();
        let targets = chunk_targets(
            episode.world_from_ee(),
            episode.gripper(),
            frame,
            config.horizon,
        )
        .unwrap();
        TrainingSample {
            observation,
            foreground,
            targets,
        }
    }

    #[test]
    fn every_parameter_learns() {
        // A gradient must reach every weight: a layer whose backward pass stops the gradient
        // leaves everything before it at its initial weights while the loss still falls
        // (the heads alone learn), which no loss curve shows.
        let config = PolicyConfig::tiny();
        let batch: Vec<TrainingSample> =
            [30, 90, 150].iter().map(|&t| sample(&config, t)).collect();
        let stats = stream_statistics(&batch).unwrap();
        let mut trainer = Trainer::new(&config, TrainingConfig::for_steps(10), stats, 3).unwrap();
        let (total, _) = trainer.loss(&batch).unwrap();
        let grads = total.backward().unwrap();
        for (name, tensor) in trainer.params.named_tensors() {
            let norm = grads.get(&tensor).map(|g| {
                g.sqr()
                    .unwrap()
                    .sum_all()
                    .unwrap()
                    .to_scalar::<f32>()
                    .unwrap()
            });
            assert!(
                norm.is_some_and(|n| n > 0.0),
                "no gradient reaches `{name}`: {norm:?}"
            );
        }
    }

    #[test]
    fn the_stable_cross_entropy_stays_finite_where_the_naive_one_does_not() {
        let logits = Tensor::new(&[[200f32, -200.0, 0.0]], &Device::Cpu).unwrap();
        let targets = Tensor::new(&[[1f32, 1.0, 0.0]], &Device::Cpu).unwrap();
        let loss = bce_with_logits(&logits, &targets)
            .unwrap()
            .to_scalar::<f32>()
            .unwrap();
        // (0 + 200 + ln 2) / 3.
        assert!((loss - (200.0 + 2f32.ln()) / 3.0).abs() < 1e-3, "{loss}");
    }

    #[test]
    #[allow(clippy::float_cmp, clippy::cast_precision_loss)]
    fn a_tiny_policy_overfits_one_chunk_and_the_same_seed_trains_the_same_way() {
        let config = PolicyConfig::tiny();
        let one = sample(&config, 60);
        // Statistics of the whole episode, so that the prior spreads over its motions (one
        // chunk's would be millimetres wide).
        let spread: Vec<TrainingSample> =
            (0..200).step_by(20).map(|t| sample(&config, t)).collect();
        let stats = stream_statistics(&spread).unwrap();
        let steps = 600;
        let mut training = TrainingConfig::for_steps(steps);
        training.schedule.peak = 3e-3;
        let mut trainer = Trainer::new(&config, training, stats, 7).unwrap();
        assert!(
            trainer.params.count() < 50_000,
            "{}",
            trainer.params.count()
        );
        let batch = vec![one.clone(); 4];
        let untrained = Inference::new(&trainer.policy, trainer.stats, one.observation.clone(), 3)
            .unwrap()
            .finish()
            .unwrap();
        let untrained = chunk_distance(&untrained.ego, &one.targets.ego);
        let losses: Vec<_> = (0..steps).map(|_| trainer.step(&batch).unwrap()).collect();
        let first = losses[0];
        let mean = |part: &[super::Losses], pick: fn(&super::Losses) -> f32| {
            part.iter().map(pick).sum::<f32>() / part.len() as f32
        };
        let (early, late) = (&losses[..20], &losses[steps - 20..]);
        for (name, pick) in [
            (
                "ego",
                (|l: &super::Losses| l.ego) as fn(&super::Losses) -> f32,
            ),
            ("world", |l| l.world),
            ("prior_seg", |l| l.prior_seg),
        ] {
            assert!(
                mean(late, pick) < 0.5 * mean(early, pick),
                "{name}: {} → {}",
                mean(early, pick),
                mean(late, pick)
            );
        }
        let prediction = Inference::new(&trainer.policy, trainer.stats, one.observation.clone(), 3)
            .unwrap()
            .finish()
            .unwrap();
        let error = chunk_distance(&prediction.ego, &one.targets.ego);
        // Trained on the one chunk, the flow lands near it from a prior spread over the whole
        // episode's motions (measured: 7.1 cm off untrained, 2.0 mm after these 600 steps; with
        // the gradient stopped at the last layer norm, as candle_nn's fused one did, 1.4 cm).
        assert!(error.translation_m < 0.005, "{error:?}");
        assert!(
            untrained.translation_m > 10.0 * error.translation_m,
            "{untrained:?} {error:?}"
        );
        assert_eq!(prediction.bridge_residuals.len(), 10);
        assert!(
            prediction.consistency.translation_m < 0.01,
            "{:?}",
            prediction.consistency
        );

        let mut again = Trainer::new(&config, training, stats, 7).unwrap();
        let repeat = again.step(&batch).unwrap();
        assert_eq!(repeat, first);
    }
}
