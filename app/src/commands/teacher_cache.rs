//! The foreground q (T·N) that `umr train` and `umr eval` need for every episode: the file's own
//! `foreground` layer when it has one, else the segmentation teacher's, which takes seconds per
//! episode and is therefore cached on disk.
//!
//! A cache entry is `<dir>/<key>.npz` holding one float32 array `foreground` (frames, points);
//! the key is the SHA-256 of the program version, the teacher's settings (JSON) and the episode
//! file's bytes, so an edited file, other settings or another build never read a stale entry.
//! Entries are written atomically; an entry of the wrong shape or one that cannot be read is
//! recomputed and replaced; a cache that cannot be written only costs the recomputation next
//! time (the reason is reported, the run goes on). The directory is `$UMR_CACHE_DIR/teacher`,
//! else `$XDG_CACHE_HOME/umr/teacher`, else `~/.cache/umr/teacher`.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use sha2::{Digest as _, Sha256};
use umr_core::episode::layer_names::FOREGROUND;
use umr_core::episode::npy::{ArrayData, NpyArray};
use umr_core::episode::npz::{read_npz_arrays_file, write_npz_arrays_file};
use umr_core::episode::{Compression, Episode};
use umr_core::error::InFile;
use umr_core::segmentation::{TeacherConfig, segment};

use crate::AppError;

/// Where an episode's foreground came from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ForegroundSource {
    /// The file's `foreground` layer.
    Layer,
    /// A cache entry of an earlier teacher run.
    Cache,
    /// The teacher ran now; `cache_error` says why its result could not be cached, if so.
    Teacher {
        /// The reason the entry was not written.
        cache_error: Option<String>,
    },
}

impl ForegroundSource {
    /// A one-word name for reports: `layer`, `cache` or `teacher`.
    #[must_use]
    pub fn name(&self) -> &'static str {
        match self {
            Self::Layer => "layer",
            Self::Cache => "cache",
            Self::Teacher { .. } => "teacher",
        }
    }
}

/// The teacher's results on disk (or nowhere, when `dir` is `None`).
#[derive(Debug, Clone)]
pub struct TeacherCache {
    dir: Option<PathBuf>,
    config: TeacherConfig,
}

impl TeacherCache {
    /// The place window's radius of the teacher settings (the one definition of "the place").
    #[must_use]
    pub fn place_radius_m(&self) -> f64 {
        self.config.place_radius_m
    }

    /// A cache in `dir` (`None`: always run the teacher) for the default teacher settings.
    #[must_use]
    pub fn new(dir: Option<PathBuf>) -> Self {
        Self {
            dir,
            config: TeacherConfig::default(),
        }
    }

    /// The default directory from the environment (see the module docs), if there is a home.
    #[must_use]
    pub fn default_dir() -> Option<PathBuf> {
        let var = |name: &str| std::env::var_os(name).filter(|v| !v.is_empty());
        if let Some(dir) = var("UMR_CACHE_DIR") {
            return Some(PathBuf::from(dir).join("teacher"));
        }
        let base = var("XDG_CACHE_HOME")
            .map(PathBuf::from)
            .or_else(|| var("HOME").map(|home| PathBuf::from(home).join(".cache")))?;
        Some(base.join("umr").join("teacher"))
    }

    /// The directory, if caching.
    #[must_use]
    pub fn dir(&self) -> Option<&Path> {
        self.dir.as_deref()
    }

    /// The entry for the episode file `file`, if caching.
    ///
    /// # Errors
    /// The file cannot be read.
    pub fn entry(&self, file: &Path) -> Result<Option<PathBuf>, AppError> {
        let Some(dir) = &self.dir else {
            return Ok(None);
        };
        let bytes = std::fs::read(file)
            .map_err(|e| AppError::InvalidArgument(format!("{}: {e}", file.display())))?;
        let mut hash = Sha256::new();
        hash.update(env!("CARGO_PKG_VERSION").as_bytes());
        hash.update([0]);
        hash.update(serde_json::to_vec(&self.config)?);
        hash.update([0]);
        hash.update(&bytes);
        let mut key = String::with_capacity(32);
        for byte in hash.finalize().iter().take(16) {
            let _ = write!(key, "{byte:02x}");
        }
        Ok(Some(dir.join(format!("{key}.npz"))))
    }

    /// q per point and frame (T·N) of `episode`, read from `file`.
    ///
    /// # Errors
    /// The teacher's, naming the file; the file cannot be read for its key.
    pub fn foreground(
        &self,
        episode: &Episode,
        file: &Path,
    ) -> Result<(Vec<f32>, ForegroundSource), AppError> {
        if let Some(values) = episode
            .layer(FOREGROUND)
            .and_then(|l| l.array.data.to_f64_vec())
        {
            #[allow(clippy::cast_possible_truncation)]
            let values = values.into_iter().map(|v| v as f32).collect();
            return Ok((values, ForegroundSource::Layer));
        }
        let shape = vec![episode.frames(), episode.points_per_frame()];
        let entry = self.entry(file)?;
        if let Some(values) = entry.as_deref().and_then(|e| read_entry(e, &shape)) {
            return Ok((values, ForegroundSource::Cache));
        }
        let values = segment(Arc::new(episode.clone()), &self.config, &mut |_, _| true)
            .map_err(|e| InFile::new(file.display(), e))?
            .foreground;
        let cache_error = match &entry {
            Some(entry) => write_entry(entry, &shape, &values).err(),
            None => None,
        };
        Ok((values, ForegroundSource::Teacher { cache_error }))
    }
}

fn read_entry(entry: &Path, shape: &[usize]) -> Option<Vec<f32>> {
    let arrays = read_npz_arrays_file(entry).ok()?;
    let (_, array) = arrays.into_iter().find(|(name, _)| name == FOREGROUND)?;
    match array.data {
        ArrayData::F32(values)
            if array.shape == shape && values.len() == shape.iter().product::<usize>() =>
        {
            Some(values)
        }
        _ => None,
    }
}

fn write_entry(entry: &Path, shape: &[usize], values: &[f32]) -> Result<(), String> {
    if let Some(dir) = entry.parent() {
        std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    }
    let array = NpyArray {
        shape: shape.to_vec(),
        data: ArrayData::F32(values.to_vec()),
    };
    write_npz_arrays_file(
        entry,
        &[(FOREGROUND.to_string(), array)],
        Compression::Stored,
    )
    .map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::{ForegroundSource, TeacherCache};
    use umr_core::episode::read_npz_file;

    #[test]
    fn runs_the_teacher_once_then_reads_the_cache_and_recomputes_a_corrupt_entry() {
        // The bundled sample has labels but no foreground layer.
        let source = Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/sample_lift.npz");
        let episode = read_npz_file(&source).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let cache = TeacherCache::new(Some(dir.path().join("teacher")));
        let (first, how) = cache.foreground(&episode, &source).unwrap();
        assert_eq!(how, ForegroundSource::Teacher { cache_error: None });
        assert_eq!(first.len(), episode.frames() * episode.points_per_frame());
        let (second, how) = cache.foreground(&episode, &source).unwrap();
        assert_eq!(how, ForegroundSource::Cache);
        assert_eq!(first, second);

        let entry = cache.entry(&source).unwrap().unwrap();
        std::fs::write(&entry, b"not an npz").unwrap();
        let (third, how) = cache.foreground(&episode, &source).unwrap();
        assert_eq!(how.name(), "teacher");
        assert_eq!(first, third);
        assert_eq!(
            cache.foreground(&episode, &source).unwrap().1.name(),
            "cache"
        );

        // Another file (here: the same episode under another name with other bytes) has
        // another key; no cache at all always runs the teacher.
        let copy = dir.path().join("copy.npz");
        let mut bytes = std::fs::read(&source).unwrap();
        bytes.extend_from_slice(b"trailing");
        std::fs::write(&copy, bytes).unwrap();
        assert_ne!(cache.entry(&copy).unwrap(), Some(entry));
        let none = TeacherCache::new(None);
        assert_eq!(none.entry(&source).unwrap(), None);
    }
}
