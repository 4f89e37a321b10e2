//! The network: a compact WEPVLA (paper Sec. III-B, Fig. 2) in candle.
//!
//! - **`PriorSeg`** (eq. 6's student): a per-point foreground logit from the current frame alone,
//!   a PointNet-style head (shared point MLP, max-pooled global feature, point-plus-global MLP)
//!   on Ego coordinates, colour and the gripper flag.
//! - **Point encoders**, one per stream (World: coordinates in W, Ego: in `E_t`): a fine token
//!   per foreground centre and a coarse token per background centre, each a shared MLP on its
//!   neighbours' relative coordinates, colour and flag, max-pooled, plus an embedding of the
//!   centre. They do not depend on τ and run once per chunk ([`Policy::encode`]).
//! - **Point Action Adapter**, one per stream: H action tokens from `x_τ^s`, the flow-time
//!   embedding, a chunk-position embedding and the conjugate-bridge features of eq. 11, fused
//!   with the stream's fine tokens by bidirectional self-attention.
//! - **Point Action Expert**: one transformer over both streams' action tokens, both streams'
//!   coarse tokens and the instruction token (a hashed bag of words), predicting both
//!   velocities, H × 10 each (eq. 12).
//! - **Conditioning shortcuts**: the robot state (the gripper and `C_t`) embedded once and given
//!   to the expert as a context token, and, with each stream's mean fine token, added to every
//!   action token of the stream. Without them the network learnt to ignore the observation
//!   (the velocities of two frames' observations differed by 0.06 % of their size after
//!   12,000 steps): attention alone did not carry it to the action tokens.

use candle_core::{D, DType, Device, Result, Tensor};
use candle_nn::Module as _;

use super::config::{Activation, PolicyConfig};
use super::linear::Linear;
use super::params::Params;
use super::transformer::{Block, LayerNorm, layer_norm};
use crate::geometry::action10::ACTION_DIM;

/// Features of one point for the encoders and `PriorSeg`: xyz, rgb in [0, 1], gripper flag.
pub const POINT_FEATURES: usize = 7;
/// Features of a bridge pose: translation and rot6d.
pub const BRIDGE_FEATURES: usize = 9;
/// Sinusoidal features of the flow time τ.
pub const TAU_FEATURES: usize = 16;
/// Features of the robot state: the gripper, then `C_t`'s translation (in the coordinate unit)
/// and rot6d.
pub const STATE_FEATURES: usize = 10;

/// One stream's token inputs, batch-major.
pub struct StreamTokens {
    /// (B, F, k, 7): each fine token's neighbours, coordinates relative to the centre.
    pub fine_features: Tensor,
    /// (B, F, 3): the fine centres.
    pub fine_centres: Tensor,
    /// (B, F): 1 for a real fine token, 0 for padding.
    pub fine_mask: Tensor,
    /// (B, C, k, 7): each coarse token's neighbours.
    pub coarse_features: Tensor,
    /// (B, C, 3).
    pub coarse_centres: Tensor,
    /// (B, C).
    pub coarse_mask: Tensor,
}

/// What the network sees of a batch of observations (built by `super::batch`).
pub struct ObservationTensors {
    /// Index 0 World, 1 Ego.
    pub streams: [StreamTokens; 2],
    /// (B, N, 7): every point in Ego coordinates, for `PriorSeg`.
    pub seg_points: Tensor,
    /// (B, V): the instruction's hashed bag of words, rows summing to 1 (or 0).
    pub words: Tensor,
    /// (B, 10): the robot state ([`STATE_FEATURES`]).
    pub state: Tensor,
}

/// The flow state of one Euler step or one training sample.
pub struct FlowTensors {
    /// (B, H, 10), normalised, index 0 World, 1 Ego.
    pub x: [Tensor; 2],
    /// (B, H, 9): the conjugate bridges of eq. 11 from each stream's `x_τ`.
    pub bridges: [Tensor; 2],
    /// (B, 16): sinusoidal features of τ.
    pub tau: Tensor,
}

/// The encoders' output, reused by every Euler step of a chunk.
pub struct Encoded {
    /// (B, F, d) per stream.
    fine: [Tensor; 2],
    fine_mask: [Tensor; 2],
    /// (B, 2C + 1, d): both coarse token sets and the instruction token, type-embedded.
    context: Tensor,
    context_mask: Tensor,
    /// (B, 1, d) per stream: the state embedding plus the stream's pooled fine tokens, added to
    /// every action token of the stream.
    conditioning: [Tensor; 2],
}

struct PointMlp {
    first: Linear,
    second: Linear,
    activation: Activation,
}

impl PointMlp {
    fn new(
        params: &mut Params,
        name: &str,
        (input, hidden, output): (usize, usize, usize),
        activation: Activation,
    ) -> Result<Self> {
        Ok(Self {
            first: params.linear(&format!("{name}.0"), input, hidden)?,
            second: params.linear(&format!("{name}.1"), hidden, output)?,
            activation,
        })
    }

    fn forward(&self, x: &Tensor) -> Result<Tensor> {
        self.second
            .forward(&self.activation.apply(&self.first.forward(x)?)?)
    }
}

struct GroupEncoder {
    points: PointMlp,
    centre: PointMlp,
}

impl GroupEncoder {
    fn new(params: &mut Params, name: &str, config: &PolicyConfig) -> Result<Self> {
        Ok(Self {
            points: PointMlp::new(
                params,
                &format!("{name}.points"),
                (POINT_FEATURES, config.point_width, config.width),
                config.activation,
            )?,
            centre: PointMlp::new(
                params,
                &format!("{name}.centre"),
                (3, config.point_width, config.width),
                config.activation,
            )?,
        })
    }

    /// (B, T, k, 7) and (B, T, 3) → (B, T, d).
    fn forward(&self, features: &Tensor, centres: &Tensor) -> Result<Tensor> {
        self.points.forward(features)?.max(2)? + self.centre.forward(centres)?
    }
}

struct StreamEncoder {
    fine: GroupEncoder,
    coarse: GroupEncoder,
}

struct Adapter {
    action: Linear,
    bridge: Linear,
    position: Tensor,
    blocks: Vec<Block>,
}

/// The policy network.
pub struct Policy {
    config: PolicyConfig,
    seg_points: PointMlp,
    seg_head: PointMlp,
    encoders: [StreamEncoder; 2],
    adapters: [Adapter; 2],
    tau: PointMlp,
    words: Tensor,
    state: Linear,
    types: Tensor,
    expert: Vec<Block>,
    final_norm: LayerNorm,
    heads: [Linear; 2],
}

/// Stream names in parameter names, index 0 World, 1 Ego.
pub const STREAMS: [&str; 2] = ["world", "ego"];

impl Policy {
    /// A new network with weights drawn into `params`.
    ///
    /// # Errors
    /// candle's, or sizes that do not fit (validate the config first).
    pub fn new(params: &mut Params, config: &PolicyConfig) -> Result<Self> {
        let d = config.width;
        let pw = config.point_width;
        let mut encoders = Vec::new();
        let mut adapters = Vec::new();
        for stream in STREAMS {
            encoders.push(StreamEncoder {
                fine: GroupEncoder::new(params, &format!("{stream}.fine"), config)?,
                coarse: GroupEncoder::new(params, &format!("{stream}.coarse"), config)?,
            });
            let blocks = (0..config.adapter_layers)
                .map(|i| {
                    Block::new(
                        params,
                        &format!("{stream}.adapter.{i}"),
                        (d, config.heads),
                        config.activation,
                    )
                })
                .collect::<Result<Vec<_>>>()?;
            adapters.push(Adapter {
                action: params.linear(&format!("{stream}.action"), ACTION_DIM, d)?,
                bridge: params.linear(&format!("{stream}.bridge"), BRIDGE_FEATURES, d)?,
                position: params.normal(
                    &format!("{stream}.position"),
                    &[config.horizon, d],
                    0.02,
                )?,
                blocks,
            });
        }
        let [world_encoder, ego_encoder]: [StreamEncoder; 2] = encoders
            .try_into()
            .map_err(|_| candle_core::Error::Msg("two stream encoders".into()))?;
        let [world_adapter, ego_adapter]: [Adapter; 2] = adapters
            .try_into()
            .map_err(|_| candle_core::Error::Msg("two stream adapters".into()))?;
        let expert = (0..config.expert_layers)
            .map(|i| {
                Block::new(
                    params,
                    &format!("expert.{i}"),
                    (d, config.heads),
                    config.activation,
                )
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(Self {
            seg_points: PointMlp::new(
                params,
                "prior_seg.points",
                (POINT_FEATURES, pw, pw),
                config.activation,
            )?,
            seg_head: PointMlp::new(params, "prior_seg.head", (2 * pw, pw, 1), config.activation)?,
            encoders: [world_encoder, ego_encoder],
            adapters: [world_adapter, ego_adapter],
            tau: PointMlp::new(params, "tau", (TAU_FEATURES, d, d), config.activation)?,
            words: params.normal("instruction.words", &[config.vocabulary, d], 0.02)?,
            state: params.linear("state", STATE_FEATURES, d)?,
            types: params.normal("expert.types", &[6, d], 0.02)?,
            expert,
            final_norm: layer_norm(params, "expert.norm", d)?,
            heads: [
                params.linear("world.velocity", d, ACTION_DIM)?,
                params.linear("ego.velocity", d, ACTION_DIM)?,
            ],
            config: config.clone(),
        })
    }

    /// The sizes it was built with.
    #[must_use]
    pub fn config(&self) -> &PolicyConfig {
        &self.config
    }

    /// `PriorSeg`'s foreground logits (B, N) for every point of the observations, from their
    /// `seg_points` (B, N, 7).
    ///
    /// # Errors
    /// candle's, for inputs of the wrong shape.
    pub fn prior_seg(&self, seg_points: &Tensor) -> Result<Tensor> {
        let per_point = self
            .config
            .activation
            .apply(&self.seg_points.forward(seg_points)?)?;
        let (_, n, _) = per_point.dims3()?;
        let global = per_point.max_keepdim(1)?.repeat((1, n, 1))?;
        self.seg_head
            .forward(&Tensor::cat(&[&per_point, &global], D::Minus1)?)?
            .squeeze(D::Minus1)
    }

    fn type_embedding(&self, index: usize) -> Result<Tensor> {
        self.types.narrow(0, index, 1)?.unsqueeze(0)
    }

    /// Run the encoders (once per chunk).
    ///
    /// # Errors
    /// candle's, for inputs of the wrong shape.
    pub fn encode(&self, observation: &ObservationTensors) -> Result<Encoded> {
        let mut fine = Vec::new();
        let mut fine_mask = Vec::new();
        let mut context = Vec::new();
        let mut context_mask = Vec::new();
        for (s, (encoder, tokens)) in self.encoders.iter().zip(&observation.streams).enumerate() {
            fine.push(
                encoder
                    .fine
                    .forward(&tokens.fine_features, &tokens.fine_centres)?,
            );
            fine_mask.push(tokens.fine_mask.clone());
            let coarse = encoder
                .coarse
                .forward(&tokens.coarse_features, &tokens.coarse_centres)?
                .broadcast_add(&self.type_embedding(2 + s)?)?;
            context.push(coarse);
            context_mask.push(tokens.coarse_mask.clone());
        }
        let batch = observation.words.dim(0)?;
        let instruction = observation
            .words
            .matmul(&self.words)?
            .unsqueeze(1)?
            .broadcast_add(&self.type_embedding(4)?)?;
        context.push(instruction);
        let one = Tensor::ones((batch, 1), DType::F32, observation.words.device())?;
        context_mask.push(one.clone());
        let state = self.state.forward(&observation.state)?.unsqueeze(1)?;
        context.push(state.broadcast_add(&self.type_embedding(5)?)?);
        context_mask.push(one);
        // Each stream's scene summary: the mean of its real fine tokens.
        let mut pooled = Vec::new();
        for (tokens, mask) in fine.iter().zip(&fine_mask) {
            let mask = mask.unsqueeze(2)?;
            let count = mask.sum_keepdim(1)?.clamp(1.0, f64::INFINITY)?;
            pooled.push(
                tokens
                    .broadcast_mul(&mask)?
                    .sum_keepdim(1)?
                    .broadcast_div(&count)?,
            );
        }
        let [fine_world, fine_ego]: [Tensor; 2] = fine
            .try_into()
            .map_err(|_| candle_core::Error::Msg("two streams".into()))?;
        let [mask_world, mask_ego]: [Tensor; 2] = fine_mask
            .try_into()
            .map_err(|_| candle_core::Error::Msg("two streams".into()))?;
        Ok(Encoded {
            fine: [fine_world, fine_ego],
            fine_mask: [mask_world, mask_ego],
            context: Tensor::cat(&context, 1)?,
            context_mask: Tensor::cat(&context_mask, 1)?,
            conditioning: [
                pooled[0].broadcast_add(&state)?,
                pooled[1].broadcast_add(&state)?,
            ],
        })
    }

    /// Both streams' velocities (B, H, 10), index 0 World, 1 Ego, at one flow state.
    ///
    /// # Errors
    /// candle's, for inputs of the wrong shape.
    pub fn velocity(&self, encoded: &Encoded, flow: &FlowTensors) -> Result<[Tensor; 2]> {
        let horizon = self.config.horizon;
        let tau = self.tau.forward(&flow.tau)?.unsqueeze(1)?;
        let mut actions = Vec::new();
        for s in 0..2 {
            let adapter = &self.adapters[s];
            let tokens = adapter
                .action
                .forward(&flow.x[s])?
                .add(&adapter.bridge.forward(&flow.bridges[s])?)?
                .broadcast_add(&tau)?
                .broadcast_add(&encoded.conditioning[s])?
                .broadcast_add(&adapter.position.unsqueeze(0)?)?;
            let batch = tokens.dim(0)?;
            let mut sequence = Tensor::cat(&[&tokens, &encoded.fine[s]], 1)?;
            let mask = Tensor::cat(
                &[
                    &Tensor::ones((batch, horizon), DType::F32, tokens.device())?,
                    &encoded.fine_mask[s],
                ],
                1,
            )?;
            for block in &adapter.blocks {
                sequence = block.forward(&sequence, Some(&mask))?;
            }
            actions.push(
                sequence
                    .narrow(1, 0, horizon)?
                    .broadcast_add(&self.type_embedding(s)?)?,
            );
        }
        let batch = actions[0].dim(0)?;
        let device = actions[0].device().clone();
        let mut sequence = Tensor::cat(&[&actions[0], &actions[1], &encoded.context], 1)?;
        let mask = Tensor::cat(
            &[
                &Tensor::ones((batch, 2 * horizon), DType::F32, &device)?,
                &encoded.context_mask,
            ],
            1,
        )?;
        for block in &self.expert {
            sequence = block.forward(&sequence, Some(&mask))?;
        }
        let sequence = self.final_norm.forward(&sequence)?;
        let out = [
            self.heads[0].forward(&sequence.narrow(1, 0, horizon)?)?,
            self.heads[1].forward(&sequence.narrow(1, horizon, horizon)?)?,
        ];
        Ok(out)
    }
}

/// The sinusoidal features of τ: `sin(2^i π τ)`, `cos(2^i π τ)` for i = 0..8.
#[must_use]
#[allow(clippy::cast_possible_truncation, clippy::cast_possible_wrap)]
pub fn tau_features(tau: f64) -> [f32; TAU_FEATURES] {
    std::array::from_fn(|j| {
        let angle = std::f64::consts::PI * tau * f64::from(1u32 << (j / 2));
        (if j % 2 == 0 { angle.sin() } else { angle.cos() }) as f32
    })
}

/// A (B, …) tensor from rows of f32.
///
/// # Errors
/// candle's, when the values do not fill the shape.
pub fn tensor(values: Vec<f32>, shape: &[usize], device: &Device) -> Result<Tensor> {
    Tensor::from_vec(values, shape, device)
}
