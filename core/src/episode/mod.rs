//! Episode data: the [`Episode`] model, the NPY/NPZ codec, summaries and subsampling.

pub mod model;
pub mod npy;
pub mod npz;
pub mod subsample;
pub mod summary;

pub use model::{Episode, EpisodeParts, FloatPrecision, Layer, LayerKind};
pub use npz::{Compression, read_npz_bytes, read_npz_file, write_npz_bytes, write_npz_file};
pub use summary::EpisodeSummary;
