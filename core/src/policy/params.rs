//! The policy's trainable parameters, created from the project's seeded generator (candle's CPU
//! generator cannot be seeded): the same seed gives the same weights, bit for bit, natively and
//! in the browser. Linear layers start as `PyTorch`'s do, weight and bias uniform in
//! `±1/√fan_in`. The named tensors are what a checkpoint (safetensors) holds.

use std::collections::HashMap;

use candle_core::{DType, Device, Result, Tensor, Var};

use super::linear::Linear;
use super::sampling::Sampler;

/// Named trainable tensors and the generator that initialises them.
pub struct Params {
    vars: Vec<(String, Var)>,
    sampler: Sampler,
    device: Device,
}

impl Params {
    /// An empty set whose tensors will be drawn from `seed`, on the CPU.
    #[must_use]
    pub fn new(seed: u64) -> Self {
        Self {
            vars: Vec::new(),
            sampler: Sampler::new(seed),
            device: Device::Cpu,
        }
    }

    /// The device the tensors live on.
    #[must_use]
    pub fn device(&self) -> &Device {
        &self.device
    }

    /// A new tensor `name` of `shape`, uniform in `±bound`.
    ///
    /// # Errors
    /// candle's, for a shape it cannot build.
    #[allow(clippy::cast_possible_truncation)] // f32 weights by design
    pub fn uniform(&mut self, name: &str, shape: &[usize], bound: f64) -> Result<Tensor> {
        let count = shape.iter().product();
        let values: Vec<f32> = (0..count)
            .map(|_| ((2.0 * self.sampler.uniform() - 1.0) * bound) as f32)
            .collect();
        self.add(name, &Tensor::from_vec(values, shape, &self.device)?)
    }

    /// A new tensor `name` of `shape`, normal with standard deviation `std`.
    ///
    /// # Errors
    /// candle's, for a shape it cannot build.
    #[allow(clippy::cast_possible_truncation)]
    pub fn normal(&mut self, name: &str, shape: &[usize], std: f64) -> Result<Tensor> {
        let count = shape.iter().product();
        let values: Vec<f32> = (0..count)
            .map(|_| (self.sampler.normal() * std) as f32)
            .collect();
        self.add(name, &Tensor::from_vec(values, shape, &self.device)?)
    }

    /// A new tensor `name` of `shape` filled with `value` (e.g. a layer norm's gain).
    ///
    /// # Errors
    /// candle's, for a shape it cannot build.
    pub fn constant(&mut self, name: &str, shape: &[usize], value: f32) -> Result<Tensor> {
        let tensor = (Tensor::ones(shape, DType::F32, &self.device)? * f64::from(value))?;
        self.add(name, &tensor)
    }

    /// A linear layer `name` (`name.weight` (out, in), `name.bias` (out)).
    ///
    /// # Errors
    /// candle's, for a zero dimension.
    #[allow(clippy::cast_precision_loss)]
    pub fn linear(&mut self, name: &str, in_dim: usize, out_dim: usize) -> Result<Linear> {
        let bound = 1.0 / (in_dim.max(1) as f64).sqrt();
        let weight = self.uniform(&format!("{name}.weight"), &[out_dim, in_dim], bound)?;
        let bias = self.uniform(&format!("{name}.bias"), &[out_dim], bound)?;
        Ok(Linear::new(weight, bias))
    }

    fn add(&mut self, name: &str, tensor: &Tensor) -> Result<Tensor> {
        if self.vars.iter().any(|(n, _)| n == name) {
            return Err(candle_core::Error::Msg(format!(
                "parameter `{name}` is defined twice"
            )));
        }
        let var = Var::from_tensor(tensor)?;
        let tensor = var.as_tensor().clone();
        self.vars.push((name.to_string(), var));
        Ok(tensor)
    }

    /// Every trainable variable, in creation order (for the optimiser).
    #[must_use]
    pub fn vars(&self) -> Vec<Var> {
        self.vars.iter().map(|(_, v)| v.clone()).collect()
    }

    /// The tensors by name (what a checkpoint saves).
    #[must_use]
    pub fn named_tensors(&self) -> HashMap<String, Tensor> {
        self.vars
            .iter()
            .map(|(n, v)| (n.clone(), v.as_tensor().clone()))
            .collect()
    }

    /// Replace every tensor by the one of the same name in `tensors` (a checkpoint's); every
    /// name must be there with the same shape, and no other name.
    ///
    /// # Errors
    /// What does not match, naming the tensor.
    pub fn load(&mut self, tensors: &HashMap<String, Tensor>) -> std::result::Result<(), String> {
        for (name, var) in &self.vars {
            let tensor = tensors
                .get(name)
                .ok_or_else(|| format!("tensor `{name}` is missing"))?;
            if tensor.dims() != var.as_tensor().dims() {
                return Err(format!(
                    "tensor `{name}` has shape {:?}, the configuration needs {:?}",
                    tensor.dims(),
                    var.as_tensor().dims()
                ));
            }
            tensor
                .to_dtype(DType::F32)
                .and_then(|t| var.set(&t))
                .map_err(|e| format!("tensor `{name}`: {e}"))?;
        }
        if let Some(extra) = tensors
            .keys()
            .filter(|k| !self.vars.iter().any(|(n, _)| n == *k))
            .min()
        {
            return Err(format!(
                "tensor `{extra}` is not part of this configuration"
            ));
        }
        Ok(())
    }

    /// Number of scalar parameters.
    #[must_use]
    pub fn count(&self) -> usize {
        self.vars
            .iter()
            .map(|(_, v)| v.as_tensor().elem_count())
            .sum()
    }
}

#[cfg(test)]
// Exact values are the point of these checks (the arithmetic is exact in f32), and counts
// become f64 for the statistics.
#[allow(clippy::float_cmp, clippy::cast_precision_loss)]
mod tests {
    use super::Params;

    #[test]
    fn the_same_seed_gives_the_same_weights_and_names_are_unique() {
        let build = |seed| {
            let mut params = Params::new(seed);
            params.linear("a", 3, 4).unwrap();
            params.normal("b", &[2, 2], 0.02).unwrap();
            params.constant("c", &[3], 1.0).unwrap();
            let mut tensors: Vec<_> = params
                .named_tensors()
                .into_iter()
                .map(|(n, t)| (n, t.flatten_all().unwrap().to_vec1::<f32>().unwrap()))
                .collect();
            tensors.sort_by(|a, b| a.0.cmp(&b.0));
            (tensors, params.count())
        };
        let (first, count) = build(5);
        assert_eq!(count, 12 + 4 + 4 + 3);
        assert_eq!(first, build(5).0);
        assert_ne!(first, build(6).0);
        let weight = &first.iter().find(|(n, _)| n == "a.weight").unwrap().1;
        assert!(weight.iter().all(|w| w.abs() <= 1.0 / 3f32.sqrt()));
        let mut params = Params::new(1);
        params.linear("x", 2, 2).unwrap();
        let error = params.linear("x", 2, 2).err().unwrap();
        assert!(
            error.to_string().contains("`x.weight` is defined twice"),
            "{error}"
        );
    }
}
