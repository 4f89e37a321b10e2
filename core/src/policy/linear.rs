//! The dense layer `y = x Wᵀ + b` and the per-column gain and bias of a layer norm, with
//! backward passes that sum over rows by a matrix product.
//!
//! candle adds a bias by broadcasting it over every leading dimension; the gradient of a
//! broadcast is a sum over those dimensions, which candle's CPU backend computes with integer
//! divisions per element (its fast path sums only trailing dimensions). In training that sum was
//! the largest single cost (perf: 45 % of a training step, most of it the biases of the point
//! encoders and `PriorSeg`, applied to every neighbour of every token). Here the two
//! operations are candle custom ops on `x` (…, d) seen as R rows of d:
//! - [`add_bias`], `y = x + 1_R bᵀ`: the forward pass is the broadcast's own sum, element by
//!   element, so inference costs what it did; the gradients are `∂x = G` and `∂b = Gᵀ 1_R`, the
//!   latter as a 1 × R by R × d product;
//! - [`scale_columns`], `y = x diag(g)`: `∂x = G diag(g)`, `∂g = (G ⊙ X)ᵀ 1_R`.
//!
//! The values are the broadcasts' exactly (the same one addition or product per element); only
//! the order in which the gradients are summed differs. The weights and the checkpoint's names
//! are unchanged (`name.weight` (out, in), `name.bias` (out)).

use candle_core::{CpuStorage, CustomOp2, DType, Layout, Result, Shape, Tensor};
use candle_nn::Module;

/// The f32 values of a contiguous operand, or an error naming the op.
fn contiguous_f32<'a>(op: &str, storage: &'a CpuStorage, layout: &Layout) -> Result<&'a [f32]> {
    let CpuStorage::F32(values) = storage else {
        return Err(candle_core::Error::Msg(format!("{op}: f32 tensors only")));
    };
    let Some((start, end)) = layout.contiguous_offsets() else {
        return Err(candle_core::Error::Msg(format!(
            "{op}: the operands must be contiguous"
        )));
    };
    Ok(&values[start..end])
}

/// `x` (…, d) and `row` (d) as slices, checked to fit; the result's shape is `x`'s.
fn operands<'a>(
    op: &str,
    (x, x_layout): (&'a CpuStorage, &Layout),
    (row, row_layout): (&'a CpuStorage, &Layout),
) -> Result<(&'a [f32], &'a [f32])> {
    let d = x_layout.shape().dims().last().copied().unwrap_or(0);
    if row_layout.shape().dims() != [d] || d == 0 {
        return Err(candle_core::Error::Msg(format!(
            "{op}: a row of shape {:?} does not fit a tensor of shape {:?}",
            row_layout.shape().dims(),
            x_layout.shape().dims()
        )));
    }
    Ok((
        contiguous_f32(op, x, x_layout)?,
        contiguous_f32(op, row, row_layout)?,
    ))
}

/// `f(x[r, j], row[j])` for every row r of `x` (…, d) and `row` (d); the result has `x`'s shape.
fn map_rows(
    op: &str,
    x: (&CpuStorage, &Layout),
    row: (&CpuStorage, &Layout),
    f: impl Fn(f32, f32) -> f32,
) -> Result<(CpuStorage, Shape)> {
    let shape = x.1.shape().clone();
    let (x, row) = operands(op, x, row)?;
    let mut out = Vec::with_capacity(x.len());
    for values in x.chunks_exact(row.len()) {
        out.extend(values.iter().zip(row).map(|(&v, &r)| f(v, r)));
    }
    Ok((CpuStorage::F32(out), shape))
}

/// `Σ_r m[r, :]` of `m` (…, d): `1_Rᵀ M` as a matrix product, (d).
fn column_sums(m: &Tensor) -> Result<Tensor> {
    let d = m.dim(candle_core::D::Minus1)?;
    let rows = m.elem_count() / d.max(1);
    Tensor::ones((1, rows), DType::F32, m.device())?
        .matmul(&m.reshape((rows, d))?)?
        .squeeze(0)
}

struct BiasRows;

impl CustomOp2 for BiasRows {
    fn name(&self) -> &'static str {
        "bias-rows"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        map_rows(self.name(), (s1, l1), (s2, l2), |v, b| v + b)
    }

    fn bwd(
        &self,
        _x: &Tensor,
        _bias: &Tensor,
        _res: &Tensor,
        grad: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>)> {
        Ok((Some(grad.clone()), Some(column_sums(&grad.contiguous()?)?)))
    }
}

struct ScaleColumns;

impl CustomOp2 for ScaleColumns {
    fn name(&self) -> &'static str {
        "scale-columns"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        map_rows(self.name(), (s1, l1), (s2, l2), |v, g| v * g)
    }

    fn bwd(
        &self,
        x: &Tensor,
        gain: &Tensor,
        _res: &Tensor,
        grad: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>)> {
        let grad_x = grad.broadcast_mul(gain)?;
        let grad_gain = column_sums(&(grad * x)?)?;
        Ok((Some(grad_x), Some(grad_gain)))
    }
}

/// `x + bias` for `x` (…, d) and `bias` (d).
///
/// # Errors
/// candle's, or shapes that do not fit, or a dtype other than f32.
pub fn add_bias(x: &Tensor, bias: &Tensor) -> Result<Tensor> {
    x.contiguous()?.apply_op2(&bias.contiguous()?, BiasRows)
}

/// `x · gain` per column for `x` (…, d) and `gain` (d).
///
/// # Errors
/// candle's, or shapes that do not fit, or a dtype other than f32.
pub fn scale_columns(x: &Tensor, gain: &Tensor) -> Result<Tensor> {
    x.contiguous()?.apply_op2(&gain.contiguous()?, ScaleColumns)
}

/// A dense layer: `weight` (out, in), `bias` (out).
#[derive(Clone, Debug)]
pub struct Linear {
    weight: Tensor,
    bias: Tensor,
}

impl Linear {
    /// The layer of these tensors.
    #[must_use]
    pub fn new(weight: Tensor, bias: Tensor) -> Self {
        Self { weight, bias }
    }

    /// (out, in).
    #[must_use]
    pub fn weight(&self) -> &Tensor {
        &self.weight
    }

    /// (out).
    #[must_use]
    pub fn bias(&self) -> &Tensor {
        &self.bias
    }
}

impl Module for Linear {
    /// `x` (…, in) → (…, out): the leading dimensions flattened into one matrix product.
    fn forward(&self, x: &Tensor) -> Result<Tensor> {
        let x = x.contiguous()?;
        let dims = x.dims();
        let Some((&input, leading)) = dims.split_last() else {
            return Err(candle_core::Error::Msg(
                "a dense layer needs at least one dimension".into(),
            ));
        };
        let rows = leading.iter().product::<usize>();
        let y = x.reshape((rows, input))?.matmul(&self.weight.t()?)?;
        let mut out_dims = leading.to_vec();
        out_dims.push(y.dim(1)?);
        add_bias(&y, &self.bias)?.reshape(out_dims)
    }
}

#[cfg(test)]
mod tests {
    use candle_core::{Device, Var};

    use super::*;

    fn tensor(values: &[f32], shape: &[usize]) -> Tensor {
        Tensor::from_vec(values.to_vec(), shape, &Device::Cpu).unwrap()
    }

    fn values(t: &Tensor) -> Vec<f32> {
        t.flatten_all().unwrap().to_vec1::<f32>().unwrap()
    }

    fn close(a: &[f32], b: &[f32]) {
        assert_eq!(a.len(), b.len());
        for (x, y) in a.iter().zip(b) {
            assert!(
                (x - y).abs() <= 1e-5 * (1.0 + y.abs()),
                "{a:?} against {b:?}"
            );
        }
    }

    /// (2, 3, 2) inputs, a 2 → 3 layer.
    fn inputs() -> (Tensor, Tensor, Tensor) {
        let x = tensor(
            &[
                0.5, -1.0, 2.0, 0.25, -0.75, 1.5, 3.0, -2.0, 0.0, 1.0, -0.5, 0.125,
            ],
            &[2, 3, 2],
        );
        let weight = tensor(&[1.0, 2.0, -1.0, 0.5, 0.25, -3.0], &[3, 2]);
        let bias = tensor(&[0.1, -0.2, 0.3], &[3]);
        (x, weight, bias)
    }

    #[test]
    fn forward_is_x_times_weight_transposed_plus_bias() {
        let (x, weight, bias) = inputs();
        let y = Linear::new(weight.clone(), bias.clone())
            .forward(&x)
            .unwrap();
        assert_eq!(y.dims(), &[2, 3, 3]);
        let xs = values(&x);
        let w = values(&weight);
        let b = values(&bias);
        let mut expected = Vec::new();
        for row in xs.chunks(2) {
            for o in 0..3 {
                expected.push(row[0] * w[2 * o] + row[1] * w[2 * o + 1] + b[o]);
            }
        }
        close(&values(&y), &expected);
    }

    #[test]
    fn gradients_match_candles_broadcasts() {
        let (x, weight, bias) = inputs();
        let upstream = tensor(
            &(0..18u8)
                .map(|i| (f32::from(i) * 0.37).sin())
                .collect::<Vec<_>>(),
            &[2, 3, 3],
        );
        let run = |ours: bool| {
            let (xv, wv, bv) = (
                Var::from_tensor(&x).unwrap(),
                Var::from_tensor(&weight).unwrap(),
                Var::from_tensor(&bias).unwrap(),
            );
            let y = if ours {
                Linear::new(wv.as_tensor().clone(), bv.as_tensor().clone())
                    .forward(xv.as_tensor())
                    .unwrap()
            } else {
                candle_nn::Linear::new(wv.as_tensor().clone(), Some(bv.as_tensor().clone()))
                    .forward(xv.as_tensor())
                    .unwrap()
            };
            let grads = (y * &upstream)
                .unwrap()
                .sum_all()
                .unwrap()
                .backward()
                .unwrap();
            [xv, wv, bv].map(|v| values(grads.get(v.as_tensor()).unwrap()))
        };
        let (ours, theirs) = (run(true), run(false));
        for (a, b) in ours.iter().zip(&theirs) {
            close(a, b);
        }
    }

    #[test]
    fn bias_and_gain_match_broadcasts_with_their_gradients() {
        let (x, _, _) = inputs();
        let gain = tensor(&[1.5, -0.5], &[2]);
        let bias = tensor(&[0.25, 2.0], &[2]);
        let run = |ours: bool| {
            let (xv, gv, bv) = (
                Var::from_tensor(&x).unwrap(),
                Var::from_tensor(&gain).unwrap(),
                Var::from_tensor(&bias).unwrap(),
            );
            let y = if ours {
                add_bias(
                    &scale_columns(xv.as_tensor(), gv.as_tensor()).unwrap(),
                    bv.as_tensor(),
                )
                .unwrap()
            } else {
                xv.as_tensor()
                    .broadcast_mul(gv.as_tensor())
                    .unwrap()
                    .broadcast_add(bv.as_tensor())
                    .unwrap()
            };
            let loss = y.sqr().unwrap().sum_all().unwrap();
            let grads = loss.backward().unwrap();
            let mut out = vec![values(&y)];
            out.extend([xv, gv, bv].map(|v| values(grads.get(v.as_tensor()).unwrap())));
            out
        };
        let (ours, theirs) = (run(true), run(false));
        for (a, b) in ours.iter().zip(&theirs) {
            close(a, b);
        }
    }

    #[test]
    fn a_scalar_input_is_an_error() {
        let (_, weight, bias) = inputs();
        let scalar = Tensor::new(1.0_f32, &Device::Cpu).unwrap();
        assert!(Linear::new(weight, bias).forward(&scalar).is_err());
    }
}
