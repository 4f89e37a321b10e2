//! A pre-norm transformer block, `x ← x + MHA(LN(x))`, `x ← x + MLP(LN(x))` with an MLP of four
//! times the width (the configured activation); the Point Action Adapter and the Point Action
//! Expert stack these.

use candle_core::{D, Result, Tensor};
use candle_nn::Module as _;

use super::attention::MultiHeadAttention;
use super::config::Activation;
use super::linear::{Linear, add_bias, scale_columns};
use super::params::Params;

/// Layer-norm ε.
pub const LAYER_NORM_EPS: f64 = 1e-5;

/// A layer norm over the last dimension, `(x − mean) / sqrt(var + ε) · weight + bias`, built from
/// candle's differentiable tensor operations. (`candle_nn::LayerNorm` takes a fused kernel for
/// contiguous inputs whose gradient does not reach its input, so everything before it stayed
/// at its initial weights; `every_parameter_learns` checks this.)
pub struct LayerNorm {
    weight: Tensor,
    bias: Tensor,
}

impl LayerNorm {
    /// Normalise `x` (…, d).
    ///
    /// # Errors
    /// candle's.
    pub fn forward(&self, x: &Tensor) -> Result<Tensor> {
        let mean = x.mean_keepdim(D::Minus1)?;
        let centred = x.broadcast_sub(&mean)?;
        let variance = centred.sqr()?.mean_keepdim(D::Minus1)?;
        let normalised = centred.broadcast_div(&(variance + LAYER_NORM_EPS)?.sqrt()?)?;
        add_bias(&scale_columns(&normalised, &self.weight)?, &self.bias)
    }
}

/// A layer norm `name` (`name.weight` ones, `name.bias` zeros) of width `dim`.
///
/// # Errors
/// candle's.
pub fn layer_norm(params: &mut Params, name: &str, dim: usize) -> Result<LayerNorm> {
    let weight = params.constant(&format!("{name}.weight"), &[dim], 1.0)?;
    let bias = params.constant(&format!("{name}.bias"), &[dim], 0.0)?;
    Ok(LayerNorm { weight, bias })
}

/// One pre-norm block.
pub struct Block {
    norm_attention: LayerNorm,
    attention: MultiHeadAttention,
    norm_mlp: LayerNorm,
    hidden: Linear,
    output: Linear,
    activation: Activation,
}

impl Block {
    /// New block `name` of width `dim` with `heads` heads.
    ///
    /// # Errors
    /// candle's, or a width that is not a multiple of the heads.
    pub fn new(
        params: &mut Params,
        name: &str,
        (dim, heads): (usize, usize),
        activation: Activation,
    ) -> Result<Self> {
        Ok(Self {
            norm_attention: layer_norm(params, &format!("{name}.norm1"), dim)?,
            attention: MultiHeadAttention::new(params, &format!("{name}.attention"), dim, heads)?,
            norm_mlp: layer_norm(params, &format!("{name}.norm2"), dim)?,
            hidden: params.linear(&format!("{name}.mlp1"), dim, 4 * dim)?,
            output: params.linear(&format!("{name}.mlp2"), 4 * dim, dim)?,
            activation,
        })
    }

    /// Apply to `tokens` (B, L, d) with an optional key mask (B, L).
    ///
    /// # Errors
    /// candle's, for mismatched shapes.
    pub fn forward(&self, tokens: &Tensor, key_mask: Option<&Tensor>) -> Result<Tensor> {
        let attended = self
            .attention
            .forward(&self.norm_attention.forward(tokens)?, key_mask)?;
        let x = (tokens + attended)?;
        let mlp = self.output.forward(
            &self
                .activation
                .apply(&self.hidden.forward(&self.norm_mlp.forward(&x)?)?)?,
        )?;
        x + mlp
    }
}
