//! A trained policy on disk: `model.safetensors` (every parameter by name, f32) and
//! `config.json` ([`CheckpointMeta`]: the sizes, both streams' normalisation, and how it was
//! trained). Both are written atomically; loading checks every tensor's name and shape against
//! the configuration, so a checkpoint of another size or a damaged file is a clear error.
//! The browser loads the same two files from bytes ([`load_bytes`]).

use std::path::Path;

use candle_core::Device;
use serde::{Deserialize, Serialize};

use super::config::PolicyConfig;
use super::coupling::Normalization;
use super::model::Policy;
use super::params::Params;
use crate::fs::{FileError, read_bytes, write_atomic};

/// The weights' file in a checkpoint directory.
pub const WEIGHTS_FILE: &str = "model.safetensors";
/// The configuration's file in a checkpoint directory.
pub const CONFIG_FILE: &str = "config.json";

/// What `config.json` holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CheckpointMeta {
    /// The network's sizes.
    pub policy: PolicyConfig,
    /// World stream statistics.
    pub world: Normalization,
    /// Ego stream statistics.
    pub ego: Normalization,
    /// How it was trained (the command, steps, seed, data), free-form.
    pub training: serde_json::Value,
}

impl CheckpointMeta {
    /// The statistics as the trainer and inference index them (0 World, 1 Ego).
    #[must_use]
    pub fn stats(&self) -> [Normalization; 2] {
        [self.world, self.ego]
    }
}

/// Why a checkpoint could not be written or read.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    /// A file could not be read or written.
    #[error(transparent)]
    File(#[from] FileError),
    /// `config.json` is not a checkpoint configuration.
    #[error("{file}: not a policy configuration: {message}")]
    Config {
        /// The file.
        file: String,
        /// What is wrong.
        message: String,
    },
    /// The weights do not fit the configuration, or are not safetensors.
    #[error("{file}: {message}")]
    Weights {
        /// The file.
        file: String,
        /// What is wrong.
        message: String,
    },
}

/// Write `params` and `meta` into `dir` (created if missing), each file atomically.
///
/// # Errors
/// [`CheckpointError`] naming the file.
pub fn save(dir: &Path, params: &Params, meta: &CheckpointMeta) -> Result<(), CheckpointError> {
    std::fs::create_dir_all(dir).map_err(FileError::at(dir, "cannot create the directory"))?;
    let weights = dir.join(WEIGHTS_FILE);
    let bytes = safetensors::serialize(params.named_tensors(), None).map_err(|e| {
        CheckpointError::Weights {
            file: weights.display().to_string(),
            message: format!("cannot serialise the weights: {e}"),
        }
    })?;
    write_atomic(&weights, &bytes)?;
    let config = dir.join(CONFIG_FILE);
    let json = serde_json::to_vec_pretty(meta).map_err(|e| CheckpointError::Config {
        file: config.display().to_string(),
        message: e.to_string(),
    })?;
    write_atomic(&config, &json)?;
    Ok(())
}

/// A policy from the bytes of its two files (`names` says what to call them in errors).
///
/// # Errors
/// [`CheckpointError`] naming the file and what does not fit.
pub fn load_bytes(
    config_json: &[u8],
    weights: &[u8],
    names: (&str, &str),
) -> Result<(Policy, Params, CheckpointMeta), CheckpointError> {
    let meta: CheckpointMeta =
        serde_json::from_slice(config_json).map_err(|e| CheckpointError::Config {
            file: names.0.to_string(),
            message: e.to_string(),
        })?;
    meta.policy
        .validate()
        .map_err(|e| CheckpointError::Config {
            file: names.0.to_string(),
            message: e.to_string(),
        })?;
    let weights_error = |message: String| CheckpointError::Weights {
        file: names.1.to_string(),
        message,
    };
    let tensors = candle_core::safetensors::load_buffer(weights, &Device::Cpu)
        .map_err(|e| weights_error(format!("not a safetensors file: {e}")))?;
    let mut params = Params::new(0);
    let policy =
        Policy::new(&mut params, &meta.policy).map_err(|e| weights_error(e.to_string()))?;
    params.load(&tensors).map_err(weights_error)?;
    Ok((policy, params, meta))
}

/// A policy from a checkpoint directory.
///
/// # Errors
/// [`CheckpointError`] naming the file and what does not fit.
pub fn load(dir: &Path) -> Result<(Policy, Params, CheckpointMeta), CheckpointError> {
    let (config, weights) = (dir.join(CONFIG_FILE), dir.join(WEIGHTS_FILE));
    load_bytes(
        &read_bytes(&config)?,
        &read_bytes(&weights)?,
        (
            &config.display().to_string(),
            &weights.display().to_string(),
        ),
    )
}

#[cfg(test)]
mod tests {
    use super::{CheckpointMeta, load, save};
    use crate::policy::config::PolicyConfig;
    use crate::policy::coupling::Normalization;
    use crate::policy::model::Policy;
    use crate::policy::params::Params;

    fn meta(policy: PolicyConfig) -> CheckpointMeta {
        let stats = Normalization {
            mean: [0.1; 10],
            std: [0.5; 10],
        };
        CheckpointMeta {
            policy,
            world: stats,
            ego: stats,
            training: serde_json::json!({ "seed": 3 }),
        }
    }

    #[test]
    fn a_checkpoint_round_trips_bit_for_bit_and_a_mismatch_is_an_error() {
        let dir = tempfile::tempdir().unwrap();
        let config = PolicyConfig::tiny();
        let mut params = Params::new(3);
        Policy::new(&mut params, &config).unwrap();
        save(dir.path(), &params, &meta(config.clone())).unwrap();
        let (_, loaded, loaded_meta) = load(dir.path()).unwrap();
        assert_eq!(loaded_meta, meta(config.clone()));
        let (a, b) = (params.named_tensors(), loaded.named_tensors());
        assert_eq!(a.len(), b.len());
        for (name, tensor) in &a {
            let x = tensor.flatten_all().unwrap().to_vec1::<f32>().unwrap();
            let y = b[name].flatten_all().unwrap().to_vec1::<f32>().unwrap();
            assert!(
                x.iter().zip(&y).all(|(p, q)| p.to_bits() == q.to_bits()),
                "{name}"
            );
        }

        // Another width: the first tensor whose shape differs is named.
        let other = dir.path().join("other");
        std::fs::create_dir_all(&other).unwrap();
        std::fs::copy(
            dir.path().join("model.safetensors"),
            other.join("model.safetensors"),
        )
        .unwrap();
        let wider = PolicyConfig {
            width: 64,
            ..config.clone()
        };
        std::fs::write(
            other.join("config.json"),
            serde_json::to_vec(&meta(wider)).unwrap(),
        )
        .unwrap();
        let error = load(&other).err().unwrap().to_string();
        assert!(
            error.contains("model.safetensors") && error.contains("has shape"),
            "{error}"
        );

        // A cut weights file and a broken configuration.
        let bytes = std::fs::read(dir.path().join("model.safetensors")).unwrap();
        std::fs::write(other.join("model.safetensors"), &bytes[..bytes.len() / 2]).unwrap();
        std::fs::write(
            other.join("config.json"),
            serde_json::to_vec(&meta(config)).unwrap(),
        )
        .unwrap();
        let error = load(&other).err().unwrap().to_string();
        assert!(error.contains("not a safetensors file"), "{error}");
        std::fs::write(other.join("config.json"), b"{\"policy\": 1}").unwrap();
        let error = load(&other).err().unwrap().to_string();
        assert!(
            error.contains("config.json: not a policy configuration"),
            "{error}"
        );
        assert!(load(&dir.path().join("missing")).is_err());
    }
}
