//! Inference (paper eq. 12): `PriorSeg` picks the foreground (a robot has no future frames, so the
//! teacher never runs here), the encoders run once, then [`EULER_STEPS`] Euler steps carry both
//! streams jointly from the coupled prior at τ = 0 to the chunk at τ = 1. [`Inference::step`]
//! exposes every intermediate state: both streams' `x_τ` and the bridge residual, the largest
//! distance over k between the two streams' bridges `G^E` and `G^W` (zero when they agree).
//! Only the Ego chunk is executed; the World–Ego consistency of the result is the largest
//! distance over k between `Φ_C(ego_k)` and `world_k`.

use std::ops::Deref;

use candle_core::{Device, Result};
use candle_nn::ops::sigmoid;

use super::batch::{Observation, flow_tensors, observation_tensors, pose_of, seg_points_tensor};
use super::coupling::{Action10, Normalization, coupled_prior, phi};
use super::flow_matching::{EULER_STEPS, euler_step};
use super::model::{Encoded, Policy};
use super::observation::TokenGroups;
use super::sampling::Sampler;
use crate::geometry::se3::{rotation_distance_rad, translation_distance_m};

/// How far apart two chunks are: the largest translation (m) and rotation (rad) distance over
/// the steps.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ChunkDistance {
    /// Metres.
    pub translation_m: f64,
    /// Radians.
    pub rotation_rad: f64,
}

/// The largest distance over k between the poses of two physical chunks.
#[must_use]
pub fn chunk_distance(a: &[Action10], b: &[Action10]) -> ChunkDistance {
    a.iter()
        .zip(b)
        .fold(ChunkDistance::default(), |acc, (x, y)| {
            let (p, q) = (pose_of(x), pose_of(y));
            ChunkDistance {
                translation_m: acc.translation_m.max(translation_distance_m(&p, &q)),
                rotation_rad: acc.rotation_rad.max(rotation_distance_rad(&p, &q)),
            }
        })
}

/// A finished prediction, in physical units.
#[derive(Debug, Clone, PartialEq)]
pub struct Prediction {
    /// The Ego chunk (what is executed).
    pub ego: Vec<Action10>,
    /// The World chunk.
    pub world: Vec<Action10>,
    /// `PriorSeg`'s foreground probability per cloud point of the observation.
    pub foreground: Vec<f32>,
    /// The bridge residual after each Euler step.
    pub bridge_residuals: Vec<ChunkDistance>,
    /// World–Ego consistency: `Φ_C(ego)` against `world`.
    pub consistency: ChunkDistance,
}

/// The state after one Euler step (or the prior, step 0), in physical units, for display.
#[derive(Debug, Clone, PartialEq)]
pub struct FlowState {
    /// τ of the state.
    pub tau: f64,
    /// The chunks (index 0 World, 1 Ego).
    pub physical: [Vec<Action10>; 2],
    /// The bridge residual of the state.
    pub residual: ChunkDistance,
}

/// One prediction in progress.
pub struct Inference<P: Deref<Target = Policy>> {
    policy: P,
    stats: [Normalization; 2],
    observation: Observation,
    encoded: Encoded,
    groups: TokenGroups,
    logits: Vec<f32>,
    foreground: Vec<f32>,
    /// Normalised `x_τ`, index 0 World, 1 Ego.
    x: [Vec<Action10>; 2],
    step: usize,
    residuals: Vec<ChunkDistance>,
    device: Device,
}

impl<P: Deref<Target = Policy>> Inference<P> {
    /// Start predicting for `observation`: `PriorSeg`, the encoders, and the prior from `seed`.
    ///
    /// # Errors
    /// candle's; a message for an observation without points.
    pub fn new(
        policy: P,
        stats: [Normalization; 2],
        observation: Observation,
        seed: u64,
    ) -> Result<Self> {
        if observation.cloud_len() == 0 {
            return Err(candle_core::Error::Msg(
                "the observation has no points (a trajectory-only episode, or an empty cloud): the policy observes point clouds".into(),
            ));
        }
        let device = Device::Cpu;
        let config = policy.config().clone();
        let mut sampler = Sampler::new(seed);
        let seg_points = seg_points_tensor(
            std::slice::from_ref(&observation),
            config.coordinate_unit_m(),
            &device,
        )?;
        let cloud = observation.cloud_len();
        let logits = policy.prior_seg(&seg_points)?;
        let foreground: Vec<f32> = sigmoid(&logits.narrow(1, 0, cloud)?)?
            .squeeze(0)?
            .to_vec1()?;
        let logits: Vec<f32> = logits.squeeze(0)?.to_vec1()?;
        let mask = vec![foreground.iter().map(|p| *p >= 0.5).collect::<Vec<bool>>()];
        let (observed, mut groups) = observation_tensors(
            std::slice::from_ref(&observation),
            &mask,
            &config,
            seed,
            &device,
        )?;
        let encoded = policy.encode(&observed)?;
        let epsilon: Vec<Action10> = (0..config.horizon)
            .map(|_| {
                let mut v = [0f32; 10];
                v.copy_from_slice(&sampler.normals_f32(10));
                v
            })
            .collect();
        let (z_ego, z_world) =
            coupled_prior(&observation.world_from_ee, &epsilon, &stats[1], &stats[0]);
        Ok(Self {
            policy,
            stats,
            observation,
            encoded,
            groups: groups.pop().unwrap_or_default(),
            logits,
            foreground,
            x: [z_world, z_ego],
            step: 0,
            residuals: Vec::new(),
            device,
        })
    }

    /// The network's sizes.
    #[must_use]
    pub fn config(&self) -> &super::config::PolicyConfig {
        self.policy.config()
    }

    /// The observation predicted for.
    #[must_use]
    pub fn observation(&self) -> &Observation {
        &self.observation
    }

    /// The token centres and neighbours chosen (the fine ones among `PriorSeg`'s foreground).
    #[must_use]
    pub fn token_groups(&self) -> &TokenGroups {
        &self.groups
    }

    /// `PriorSeg`'s logit for every point of the observation, the gripper's included.
    #[must_use]
    pub fn prior_seg_logits(&self) -> &[f32] {
        &self.logits
    }

    /// `PriorSeg`'s foreground probability per cloud point.
    #[must_use]
    pub fn foreground(&self) -> &[f32] {
        &self.foreground
    }

    /// The current state, normalised (index 0 World, 1 Ego).
    #[must_use]
    pub fn normalized(&self) -> &[Vec<Action10>; 2] {
        &self.x
    }

    /// The streams' statistics.
    #[must_use]
    pub fn stats(&self) -> &[Normalization; 2] {
        &self.stats
    }

    /// The network's velocities at the current state (normalised, index 0 World, 1 Ego),
    /// without stepping.
    ///
    /// # Errors
    /// candle's.
    pub fn velocity(&self) -> Result<[Vec<Action10>; 2]> {
        let flow = flow_tensors(
            std::slice::from_ref(&self.x),
            (&[self.observation.world_from_ee], &[self.tau()]),
            &self.stats,
            self.policy.config().coordinate_unit_m(),
            &self.device,
        )?;
        let velocity = self.policy.velocity(&self.encoded, &flow)?;
        let mut out: [Vec<Action10>; 2] = Default::default();
        for (s, v) in velocity.iter().enumerate() {
            let rows: Vec<Vec<f32>> = v.squeeze(0)?.to_vec2()?;
            out[s] = rows
                .iter()
                .map(|r| std::array::from_fn(|d| r.get(d).copied().unwrap_or(0.0)))
                .collect();
        }
        Ok(out)
    }

    /// Euler steps taken (of [`EULER_STEPS`]).
    #[must_use]
    pub fn steps_taken(&self) -> usize {
        self.step
    }

    /// The current flow time τ.
    #[must_use]
    #[allow(clippy::cast_precision_loss)]
    pub fn tau(&self) -> f64 {
        self.step as f64 / EULER_STEPS as f64
    }

    /// The current chunks in physical units (index 0 World, 1 Ego).
    #[must_use]
    pub fn physical(&self) -> [Vec<Action10>; 2] {
        [0, 1].map(|s| {
            self.x[s]
                .iter()
                .map(|v| self.stats[s].denormalize(v))
                .collect()
        })
    }

    /// The bridge residual of the current state: the largest distance over k between `G^E`
    /// and `G^W`.
    #[must_use]
    pub fn bridge_residual(&self) -> ChunkDistance {
        let [world, ego] = self.physical();
        let as_world: Vec<Action10> = ego
            .iter()
            .map(|e| phi(&self.observation.world_from_ee, e))
            .collect();
        // G^W = W C⁻¹, and G^E = C B C⁻¹ = Φ_C(B) C⁻¹.
        let inverse = self.observation.world_from_ee.inverse();
        world
            .iter()
            .zip(&as_world)
            .fold(ChunkDistance::default(), |acc, (w, e)| {
                let (gw, ge) = (pose_of(w) * inverse, pose_of(e) * inverse);
                ChunkDistance {
                    translation_m: acc.translation_m.max(translation_distance_m(&gw, &ge)),
                    rotation_rad: acc.rotation_rad.max(rotation_distance_rad(&gw, &ge)),
                }
            })
    }

    /// One Euler step; `false` once all steps are taken.
    ///
    /// # Errors
    /// candle's.
    pub fn step(&mut self) -> Result<bool> {
        if self.step >= EULER_STEPS {
            return Ok(false);
        }
        let velocity = self.velocity()?;
        for (x, v) in self.x.iter_mut().zip(&velocity) {
            euler_step(x, v, 1.0 / EULER_STEPS as f64);
        }
        self.step += 1;
        self.residuals.push(self.bridge_residual());
        Ok(true)
    }

    /// The current state for display.
    #[must_use]
    pub fn state(&self) -> FlowState {
        FlowState {
            tau: self.tau(),
            physical: self.physical(),
            residual: self.bridge_residual(),
        }
    }

    /// Take the remaining steps, keeping every state from the current one on (the prior first
    /// when no step was taken yet), and return them with the prediction.
    ///
    /// # Errors
    /// candle's.
    pub fn finish_with_history(mut self) -> Result<(Vec<FlowState>, Prediction)> {
        let mut states = vec![self.state()];
        while self.step()? {
            states.push(self.state());
        }
        Ok((states, self.finish()?))
    }

    /// Take the remaining steps and return the prediction.
    ///
    /// # Errors
    /// candle's.
    pub fn finish(mut self) -> Result<Prediction> {
        while self.step()? {}
        let [world, ego] = self.physical();
        let as_world: Vec<Action10> = ego
            .iter()
            .map(|e| phi(&self.observation.world_from_ee, e))
            .collect();
        Ok(Prediction {
            consistency: chunk_distance(&as_world, &world),
            ego,
            world,
            foreground: self.foreground,
            bridge_residuals: self.residuals,
        })
    }
}
