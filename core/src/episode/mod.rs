//! Episode data: the [`Episode`] model, the NPY/NPZ codec, the gripper's closed runs and
//! events, human hand demonstrations read as a virtual gripper, the place window around a
//! release, the layer names, which points World Flow carries, ground truth, summaries,
//! subsampling and one frame as PLY.

pub mod foreground;
pub mod gripper;
pub mod hand;
pub mod layer;
pub mod layer_names;
pub mod model;
pub mod npy;
pub mod npz;
pub mod place_window;
pub mod ply;
pub mod subsample;
pub mod summary;
pub mod truth;
pub mod validation;

pub use model::{Episode, EpisodeParts, FloatPrecision, Layer, LayerKind};
pub use npz::{Compression, read_npz_bytes, read_npz_file, write_npz_bytes, write_npz_file};
pub use summary::EpisodeSummary;
