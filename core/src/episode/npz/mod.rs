//! The UMR episode NPZ format (`docs/episode-format.md`): a zip archive of `.npy` arrays,
//! stored or Deflate-compressed, as numpy's `np.savez` / `np.savez_compressed` write it.
//!
//! [`archive`] is the container (entries in and out of a zip), [`decode`] turns its arrays into
//! an [`Episode`] and [`encode`] an episode into arrays. Reading works from bytes (the browser)
//! or a path; every error names the file and the key. Files are written through
//! [`crate::fs::write_atomic`], so a crash never leaves a half-written episode.

pub mod archive;
pub mod decode;
pub mod encode;

use std::path::Path;

pub use archive::{NpzEntry, NpzWriter, read_npz_arrays, read_npz_entries};
pub use decode::{QUATERNION_NORM_TOLERANCE, decode_episode, decode_episode_with};
pub use encode::{episode_arrays, write_npz_bytes, write_npz_bytes_reusing};

use super::hand::HandOptions;
use super::model::Episode;
use super::npy::{NpyArray, write_npy};
use crate::error::{EpisodeError, EpisodeErrorKind};
use crate::fs::{read_bytes, write_atomic};

/// Zip compression of the written entries.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Compression {
    /// Stored (`np.savez`): largest file, fastest to read and write.
    Stored,
    /// Deflate (`np.savez_compressed`).
    #[default]
    Deflated,
}

/// Decode an episode from NPZ bytes; `name` is used in errors (the file name or URL).
///
/// ```
/// use umr_core::episode::{npz, Episode, EpisodeParts};
/// use nalgebra::Matrix4;
/// let episode = Episode::new(EpisodeParts {
///     points_per_frame: 2,
///     points: vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
///     ee_pose: vec![Matrix4::identity(); 2],
///     gripper: vec![0.0, 1.0],
///     ..EpisodeParts::default()
/// }).unwrap();
/// let bytes = npz::write_npz_bytes(&episode, npz::Compression::Stored).unwrap();
/// assert_eq!(npz::read_npz_bytes("mem.npz", &bytes).unwrap(), episode);
/// assert!(npz::read_npz_bytes("mem.npz", &bytes[..bytes.len() / 2]).is_err());
/// ```
pub fn read_npz_bytes(name: &str, bytes: &[u8]) -> Result<Episode, EpisodeError> {
    decode_episode(bytes).map_err(|kind| EpisodeError::new(name, kind))
}

/// Read an episode file.
pub fn read_npz_file(path: &Path) -> Result<Episode, EpisodeError> {
    read_npz_file_with(path, &HandOptions::default())
}

/// Read an episode file; a hand demonstration is read as `hand` says (the file's own hand
/// keys where it names nothing).
pub fn read_npz_file_with(path: &Path, hand: &HandOptions) -> Result<Episode, EpisodeError> {
    let name = path.display().to_string();
    let bytes = read_bytes(path)?;
    decode_episode_with(&bytes, hand).map_err(|kind| EpisodeError::new(name, kind))
}

/// Write an episode to `path` atomically.
pub fn write_npz_file(
    path: &Path,
    episode: &Episode,
    compression: Compression,
) -> Result<(), EpisodeError> {
    let bytes = write_npz_bytes(episode, compression)
        .map_err(|kind| EpisodeError::new(path.display().to_string(), kind))?;
    Ok(write_atomic(path, &bytes)?)
}

/// Write an episode read from `source` (its bytes) to `path` atomically, copying the entries
/// it shares with it unchanged ([`write_npz_bytes_reusing`]).
pub fn write_npz_file_reusing(
    path: &Path,
    episode: &Episode,
    compression: Compression,
    source: &[u8],
) -> Result<(), EpisodeError> {
    let bytes = write_npz_bytes_reusing(episode, compression, source)
        .map_err(|kind| EpisodeError::new(path.display().to_string(), kind))?;
    Ok(write_atomic(path, &bytes)?)
}

/// Every array of the NPZ file at `path` (any arrays, not only an episode's).
pub fn read_npz_arrays_file(path: &Path) -> Result<Vec<(String, NpyArray)>, EpisodeError> {
    let bytes = read_bytes(path)?;
    read_npz_arrays(&bytes).map_err(|kind| EpisodeError::new(path.display().to_string(), kind))
}

/// `arrays` as NPZ bytes, in the order given.
pub fn write_npz_arrays_bytes(
    arrays: &[(String, NpyArray)],
    compression: Compression,
) -> Result<Vec<u8>, EpisodeErrorKind> {
    let mut npz = NpzWriter::new(compression);
    let mut buffer = Vec::new();
    for (key, array) in arrays {
        buffer.clear();
        write_npy(array, &mut buffer);
        npz.put(key, &buffer)?;
    }
    npz.finish()
}

/// Write `arrays` as an NPZ file at `path`, atomically, in the order given.
pub fn write_npz_arrays_file(
    path: &Path,
    arrays: &[(String, NpyArray)],
    compression: Compression,
) -> Result<(), EpisodeError> {
    let bytes = write_npz_arrays_bytes(arrays, compression)
        .map_err(|kind| EpisodeError::new(path.display().to_string(), kind))?;
    Ok(write_atomic(path, &bytes)?)
}
