//! The policy (paper Sec. III-B, eqs. 9–12): a compact WEPVLA trained by coupled flow matching
//! over the World and Ego streams, built on candle's CPU backend so that it runs natively and in
//! the browser alike.
//!
//! This module holds the parts the network is built from and trained with, each small and
//! tested on its own:
//! - [`sampling`]: normal, Gamma and Beta draws from the project's seeded generator (candle's
//!   CPU generator cannot be seeded), for weights, the prior and the flow time.
//! - [`schedule`]: the learning rate, a linear warm-up into a cosine decay.
//! - [`batch_draw`]: which sample each batch slot takes, optionally a fixed share from the
//!   source demonstrations against their DES variants.
//! - [`coupling`]: `Φ_C` as the affine map it is on the 10-D action (eq. 9), the per-stream
//!   normalisation, and the coupled prior `z^W = Φ_C(z^E)`.
//! - [`chunk_targets`]: the Ego and World target chunks of a frame (`a^E`, `a^W = Φ_C(a^E)`),
//!   padded past the episode's end and masked.
//! - [`flow_matching`]: flow time, interpolation `x_τ`, the velocity target and Euler steps.
//! - [`params`]: the trainable tensors, drawn from a seed.
//! - [`linear`]: dense layers and a layer norm's gain and bias whose gradients are matrix
//!   products (candle's broadcast gradients were most of a training step).
//! - [`attention`]: multi-head attention for candle (which has no such layer).

/// candle's error, which the network's functions return.
pub use candle_core::Error as CandleError;

pub mod attention;
pub mod batch;
pub mod batch_draw;
pub mod checkpoint;
pub mod chunk_targets;
pub mod config;
pub mod coupling;
pub mod dataset;
pub mod evaluation;
pub mod flow_matching;
pub mod infer;
pub mod linear;
pub mod model;
pub mod observation;
pub mod params;
pub mod place_target;
pub mod sampling;
pub mod schedule;
pub mod trace;
pub mod train;
pub mod transformer;
