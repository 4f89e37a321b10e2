//! Multi-head self-attention for candle, which has no such layer (Vaswani et al. 2017):
//!
//! ```text
//!   Q = X W_Qᵀ + b_Q,  K = X W_Kᵀ + b_K,  V = X W_Vᵀ + b_V      split into h heads of d/h
//!   A_h = softmax(Q_h K_hᵀ / √(d/h) + M)                         M = −1e9 on masked keys
//!   Y = concat_h(A_h V_h) W_Oᵀ + b_O
//! ```
//!
//! It is bidirectional (no causal mask): the Point Action Adapter fuses action tokens with point
//! tokens both ways, and the expert attends over all tokens of both streams. A key mask leaves
//! padded tokens (fewer foreground points than token centres) out of every query's softmax.

use candle_core::{Result, Tensor};
use candle_nn::Module as _;

use super::linear::Linear;
use super::params::Params;

/// The large negative number a masked key's score gets.
const MASKED_SCORE: f64 = -1e9;

/// Self-attention over tokens of width `dim` with `heads` heads.
pub struct MultiHeadAttention {
    query: Linear,
    key: Linear,
    value: Linear,
    out: Linear,
    heads: usize,
}

impl MultiHeadAttention {
    /// New layers `name.{query,key,value,out}` in `params`.
    ///
    /// # Errors
    /// When `dim` is not a multiple of `heads` (or either is zero).
    pub fn new(params: &mut Params, name: &str, dim: usize, heads: usize) -> Result<Self> {
        if heads == 0 || dim == 0 || !dim.is_multiple_of(heads) {
            return Err(candle_core::Error::Msg(format!(
                "attention `{name}`: width {dim} is not a positive multiple of {heads} heads"
            )));
        }
        Ok(Self {
            query: params.linear(&format!("{name}.query"), dim, dim)?,
            key: params.linear(&format!("{name}.key"), dim, dim)?,
            value: params.linear(&format!("{name}.value"), dim, dim)?,
            out: params.linear(&format!("{name}.out"), dim, dim)?,
            heads,
        })
    }

    /// Attend over `tokens` (B, L, d); `key_mask` (B, L), 1 for a real token and 0 for padding,
    /// leaves the padding out of every softmax. Returns (B, L, d).
    ///
    /// # Errors
    /// candle's, for mismatched shapes.
    #[allow(clippy::cast_precision_loss)]
    pub fn forward(&self, tokens: &Tensor, key_mask: Option<&Tensor>) -> Result<Tensor> {
        let (batch, length, dim) = tokens.dims3()?;
        let head_dim = dim / self.heads;
        let split = |t: Tensor| -> Result<Tensor> {
            t.reshape((batch, length, self.heads, head_dim))?
                .transpose(1, 2)?
                .contiguous()
        };
        let q = split(self.query.forward(tokens)?)?;
        let k = split(self.key.forward(tokens)?)?;
        let v = split(self.value.forward(tokens)?)?;
        let mut scores = (q.matmul(&k.t()?.contiguous()?)? / (head_dim as f64).sqrt())?;
        if let Some(mask) = key_mask {
            let bias = ((mask.to_dtype(scores.dtype())? - 1.0)? * (-MASKED_SCORE))?
                .reshape((batch, 1, 1, length))?;
            scores = scores.broadcast_add(&bias)?;
        }
        // Softmax from differentiable operations (candle_nn's fused one is not relied on for
        // gradients).
        let shifted = scores.broadcast_sub(&scores.max_keepdim(candle_core::D::Minus1)?)?;
        let exp = shifted.exp()?;
        let weights = exp.broadcast_div(&exp.sum_keepdim(candle_core::D::Minus1)?)?;
        let mixed = weights
            .matmul(&v)?
            .transpose(1, 2)?
            .contiguous()?
            .reshape((batch, length, dim))?;
        self.out.forward(&mixed)
    }
}

#[cfg(test)]
// Exact values are the point of these checks (the arithmetic is exact in f32), and counts
// become f64 for the statistics.
#[allow(clippy::float_cmp, clippy::cast_precision_loss)]
mod tests {
    use candle_core::{Device, Tensor};

    use super::MultiHeadAttention;
    use crate::policy::params::Params;
    use crate::policy::sampling::Sampler;

    type Matrix = Vec<Vec<f64>>;

    fn weights(params: &Params, name: &str) -> (Matrix, Vec<f64>) {
        let tensors = params.named_tensors();
        let w = tensors[&format!("{name}.weight")].to_vec2::<f32>().unwrap();
        let b = tensors[&format!("{name}.bias")].to_vec1::<f32>().unwrap();
        (
            w.into_iter()
                .map(|r| r.into_iter().map(f64::from).collect())
                .collect(),
            b.into_iter().map(f64::from).collect(),
        )
    }

    fn linear(x: &Matrix, (w, b): &(Matrix, Vec<f64>)) -> Matrix {
        x.iter()
            .map(|row| {
                w.iter()
                    .zip(b)
                    .map(|(wr, bi)| wr.iter().zip(row).map(|(a, c)| a * c).sum::<f64>() + bi)
                    .collect()
            })
            .collect()
    }

    /// The layer written out with loops, in f64, for one batch element.
    fn reference(params: &Params, x: &Matrix, heads: usize, valid: &[bool]) -> Matrix {
        let q = linear(x, &weights(params, "att.query"));
        let k = linear(x, &weights(params, "att.key"));
        let v = linear(x, &weights(params, "att.value"));
        let dim = x[0].len();
        let hd = dim / heads;
        let mut mixed = vec![vec![0.0; dim]; x.len()];
        for h in 0..heads {
            for i in 0..x.len() {
                let scores: Vec<f64> = (0..x.len())
                    .map(|j| {
                        let s: f64 = (0..hd).map(|c| q[i][h * hd + c] * k[j][h * hd + c]).sum();
                        if valid[j] {
                            s / (hd as f64).sqrt()
                        } else {
                            f64::NEG_INFINITY
                        }
                    })
                    .collect();
                let top = scores.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                let e: Vec<f64> = scores.iter().map(|s| (s - top).exp()).collect();
                let sum: f64 = e.iter().sum();
                for c in 0..hd {
                    mixed[i][h * hd + c] =
                        (0..x.len()).map(|j| e[j] / sum * v[j][h * hd + c]).sum();
                }
            }
        }
        linear(&mixed, &weights(params, "att.out"))
    }

    #[test]
    fn matches_a_loop_implementation_and_ignores_masked_keys() {
        let mut params = Params::new(9);
        let attention = MultiHeadAttention::new(&mut params, "att", 8, 2).unwrap();
        let mut sampler = Sampler::new(4);
        let (length, dim) = (5, 8);
        let x = sampler.normals_f32(2 * length * dim);
        let tokens = Tensor::from_vec(x.clone(), (2, length, dim), &Device::Cpu).unwrap();
        let mask_values = [1f32, 1.0, 1.0, 0.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0];
        let mask = Tensor::from_vec(mask_values.to_vec(), (2, length), &Device::Cpu).unwrap();
        let out = attention
            .forward(&tokens, Some(&mask))
            .unwrap()
            .to_vec3::<f32>()
            .unwrap();
        for b in 0..2 {
            let rows: Matrix = (0..length)
                .map(|i| {
                    (0..dim)
                        .map(|c| f64::from(x[(b * length + i) * dim + c]))
                        .collect()
                })
                .collect();
            let valid: Vec<bool> = mask_values[b * length..(b + 1) * length]
                .iter()
                .map(|m| *m > 0.5)
                .collect();
            let expected = reference(&params, &rows, 2, &valid);
            for i in 0..length {
                for c in 0..dim {
                    let (got, want) = (f64::from(out[b][i][c]), expected[i][c]);
                    assert!(
                        (got - want).abs() < 1e-4 * (1.0 + want.abs()),
                        "{b} {i} {c}: {got} {want}"
                    );
                }
            }
        }
        // Changing a masked token's values leaves the other tokens' outputs as they were.
        let mut changed = x.clone();
        for c in 0..dim {
            changed[3 * dim + c] += 10.0;
        }
        let tokens = Tensor::from_vec(changed, (2, length, dim), &Device::Cpu).unwrap();
        let again = attention
            .forward(&tokens, Some(&mask))
            .unwrap()
            .to_vec3::<f32>()
            .unwrap();
        for i in [0, 1, 2, 4] {
            for c in 0..dim {
                assert!((again[0][i][c] - out[0][i][c]).abs() < 1e-5);
            }
        }
        assert!(MultiHeadAttention::new(&mut params, "bad", 6, 4).is_err());
    }
}
