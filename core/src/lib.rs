//! `umr_core`: the UMR math (World Flow, Ego Trajectory and their SE(3) conjugation), the
//! episode data model with its NPZ reader and writer, and the algorithms built on them.
//!
//! Layers, bottom up: [`geometry`] (SE(3), the 6-D rotation, the UMR chunk), [`rng`], [`fs`]
//! and [`cloud`] (point clouds of any origin: bounds, spacing, clusters, exact nearest
//! search), [`episode`] (the data) and [`import`] (other datasets' formats read into episodes), then the algorithms [`segmentation`] and [`des`], which
//! use the layers below and not each other.
//!
//! No GUI, no async runtime and no threads: the crate builds for `wasm32-unknown-unknown`, so
//! the native app and the browser run the same code.
//!
//! ```
//! use nalgebra::{Isometry3, Vector3};
//! use umr_core::geometry::UmrChunk;
//! let poses: Vec<_> = (0..5)
//!     .map(|i| Isometry3::new(Vector3::new(0.1 * f64::from(i), 0.0, 0.3), Vector3::new(0.0, 0.0, 0.2 * f64::from(i))))
//!     .collect();
//! let chunk = UmrChunk::new(&poses, &[0.0; 5], 1, 4).unwrap();
//! assert!(chunk.conjugation_residual.translation_m < 1e-12);
//! ```

pub mod cloud;
pub mod des;
pub mod episode;
pub mod error;
pub mod fs;
pub mod geometry;
pub mod import;
pub mod policy;
pub mod rng;
pub mod robot;
pub mod segmentation;

pub use error::{ConfigError, EpisodeError, EpisodeErrorKind, GeometryError};
