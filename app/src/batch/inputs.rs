//! The inputs of a batch run: files, directories and globs expanded into a sorted list of
//! inputs, each with the relative path that its outputs mirror and its shard is chosen by.
//!
//! - A directory is walked recursively in name order; its inputs are named relative to it.
//!   Hidden entries (`.name`, such as an interrupted write's temporary file) are skipped.
//! - A glob (`data/**/*.npz`, quoted so that `umr` expands it) is named relative to the
//!   directory before its first wildcard (`data`); a directory it matches is walked.
//! - A file named as it is is taken as it is, named by its file name.
//! - A dataset directory (a zarr group, a `LeRobot` dataset) is one input and is not looked
//!   into: [`InputKind::Datasets`] takes it, [`InputKind::Episodes`] skips it.
//!
//! Two inputs with the same relative path (the same file name given from two folders) would
//! write the same output, and are refused.

use std::path::{Component, Path, PathBuf};

use umr_core::import::dir_is_dataset;

use crate::AppError;

/// What a command takes from a directory or glob.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InputKind {
    /// Episode NPZs (`*.npz`, not `*.truth.npz`).
    Episodes,
    /// Episode NPZs, HDF5 files (`*.hdf5`, `*.h5`) and dataset directories.
    Datasets,
}

impl InputKind {
    fn takes_file(self, path: &Path) -> bool {
        let extension = path.extension().map(|e| e.to_string_lossy().to_lowercase());
        let truth = path
            .file_stem()
            .is_some_and(|s| s.to_string_lossy().to_lowercase().ends_with(".truth"));
        match (self, extension.as_deref()) {
            (_, Some("npz")) => !truth,
            (Self::Datasets, Some("hdf5" | "h5" | "zip")) => true,
            _ => false,
        }
    }
}

/// One input of a batch run.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BatchInput {
    /// The file or dataset directory.
    pub path: PathBuf,
    /// Its path relative to the directory or glob it came from, `/`-separated: the key of its
    /// manifest line, of its shard, and of its outputs' place under the output directory.
    pub relative: String,
}

impl BatchInput {
    /// The relative path without its extension (`a/b.npz` → `a/b`): the name of a directory
    /// of outputs made from it.
    #[must_use]
    pub fn relative_stem(&self) -> String {
        match self.relative.rsplit_once('.') {
            Some((stem, _)) if !stem.is_empty() && !stem.ends_with('/') => stem.to_string(),
            _ => self.relative.clone(),
        }
    }
}

/// Whether `arg` is a glob rather than a path: it has a wildcard and names nothing.
#[must_use]
pub fn is_pattern(arg: &Path) -> bool {
    !arg.exists() && arg.to_string_lossy().contains(['*', '?', '['])
}

/// Whether the command line `args` asks for a batch run: several inputs, a glob, or a
/// directory that is not itself one dataset.
#[must_use]
pub fn is_batch(args: &[PathBuf], kind: InputKind) -> bool {
    args.len() > 1
        || args.iter().any(|arg| {
            is_pattern(arg)
                || (arg.is_dir() && !(kind == InputKind::Datasets && dir_is_dataset(arg)))
        })
}

/// The directories that `args` name inputs under (a directory, a glob's literal prefix): an
/// output directory inside one of them would become its own input on the next run.
#[must_use]
pub fn roots(args: &[PathBuf]) -> Vec<PathBuf> {
    args.iter()
        .filter_map(|arg| {
            if is_pattern(arg) {
                Some(literal_prefix(arg))
            } else if arg.is_dir() {
                Some(arg.clone())
            } else {
                None
            }
        })
        .collect()
}

/// The directory before a glob's first wildcard (`.` when it starts with one).
fn literal_prefix(pattern: &Path) -> PathBuf {
    let mut prefix = PathBuf::new();
    for component in pattern.components() {
        if component
            .as_os_str()
            .to_string_lossy()
            .contains(['*', '?', '['])
        {
            break;
        }
        prefix.push(component);
    }
    if prefix.as_os_str().is_empty() {
        PathBuf::from(".")
    } else {
        prefix
    }
}

/// `path` relative to `root`, `/`-separated; an error when it is not valid UTF-8 (it could not
/// be a manifest's key).
fn relative_to(path: &Path, root: &Path) -> Result<String, AppError> {
    let tail = path.strip_prefix(root).unwrap_or(path);
    let mut parts = Vec::new();
    for component in tail.components() {
        match component {
            Component::Normal(part) => parts.push(part.to_str().ok_or_else(|| {
                AppError::InvalidArgument(format!(
                    "{}: the path is not valid UTF-8, so it cannot name a manifest line",
                    path.display()
                ))
            })?),
            Component::CurDir => {}
            _ => {
                return Err(AppError::InvalidArgument(format!(
                    "{}: not below {}",
                    path.display(),
                    root.display()
                )));
            }
        }
    }
    Ok(parts.join("/"))
}

fn hidden(path: &Path) -> bool {
    path.file_name()
        .is_some_and(|n| n.to_string_lossy().starts_with('.'))
}

/// Walk `dir` (recursively, in name order) and push its inputs, named relative to `root`.
fn walk(
    dir: &Path,
    root: &Path,
    kind: InputKind,
    found: &mut Vec<BatchInput>,
) -> Result<(), AppError> {
    let listing = std::fs::read_dir(dir).map_err(|e| {
        AppError::InvalidArgument(format!("{}: cannot list the directory: {e}", dir.display()))
    })?;
    let mut entries: Vec<PathBuf> = listing
        .filter_map(Result::ok)
        .map(|entry| entry.path())
        .collect();
    entries.sort();
    for path in entries {
        if hidden(&path) {
            continue;
        }
        if path.is_dir() {
            if dir_is_dataset(&path) {
                if kind == InputKind::Datasets {
                    found.push(BatchInput {
                        relative: relative_to(&path, root)?,
                        path,
                    });
                }
            } else {
                walk(&path, root, kind, found)?;
            }
        } else if kind.takes_file(&path) {
            found.push(BatchInput {
                relative: relative_to(&path, root)?,
                path,
            });
        }
    }
    Ok(())
}

/// The inputs that `args` (files, directories, globs) name, sorted by relative path.
///
/// # Errors
/// As [`collect`]; two inputs with the same relative path.
pub fn discover(args: &[PathBuf], kind: InputKind) -> Result<Vec<BatchInput>, AppError> {
    let found = collect(args, kind)?;
    if let Some(pair) = found.windows(2).find(|w| w[0].relative == w[1].relative) {
        return Err(AppError::InvalidArgument(format!(
            "{} and {} would both be {:?} in the output: give their common parent directory \
             (or a quoted glob) instead",
            pair[0].path.display(),
            pair[1].path.display(),
            pair[0].relative
        )));
    }
    Ok(found)
}

/// The inputs that `args` name, sorted by relative path, each file once; relative paths may
/// repeat (for reading, such as training data, where no output mirrors them).
///
/// # Errors
/// A glob that does not parse, a directory that cannot be listed, a path that is not UTF-8,
/// or no input at all.
pub fn collect(args: &[PathBuf], kind: InputKind) -> Result<Vec<BatchInput>, AppError> {
    let mut found = Vec::new();
    for arg in args {
        if is_pattern(arg) {
            let root = literal_prefix(arg);
            let pattern = arg.to_string_lossy();
            let matches = glob::glob(&pattern).map_err(|e| {
                AppError::InvalidArgument(format!("{pattern}: not a valid glob: {e}"))
            })?;
            for path in matches {
                let path = path.map_err(|e| {
                    AppError::InvalidArgument(format!("{pattern}: cannot read a match: {e}"))
                })?;
                if path.is_dir() && !dir_is_dataset(&path) {
                    walk(&path, &root, kind, &mut found)?;
                } else if (path.is_dir() && kind == InputKind::Datasets)
                    || (path.is_file() && kind.takes_file(&path))
                {
                    found.push(BatchInput {
                        relative: relative_to(&path, &root)?,
                        path,
                    });
                }
            }
        } else if arg.is_dir() && !(kind == InputKind::Datasets && dir_is_dataset(arg)) {
            walk(arg, arg, kind, &mut found)?;
        } else {
            let name = arg.file_name().ok_or_else(|| {
                AppError::InvalidArgument(format!("{}: not a file", arg.display()))
            })?;
            found.push(BatchInput {
                relative: relative_to(Path::new(name), Path::new(""))?,
                path: arg.clone(),
            });
        }
    }
    found.sort_by(|a, b| a.relative.cmp(&b.relative));
    // The same file given twice (a glob and its directory) is one input.
    found.dedup_by(|a, b| a.path == b.path);
    if found.is_empty() {
        let names: Vec<String> = args.iter().map(|a| a.display().to_string()).collect();
        return Err(AppError::InvalidArgument(format!(
            "no inputs: {} hold(s) no {}",
            names.join(", "),
            match kind {
                InputKind::Episodes => "episode NPZ (*.npz, not *.truth.npz)",
                InputKind::Datasets => "episode NPZ, HDF5 file, zip or dataset directory",
            }
        )));
    }
    Ok(found)
}

#[cfg(test)]
mod tests {
    use std::path::PathBuf;

    use super::{InputKind, discover, is_batch, literal_prefix};

    fn touch(path: &std::path::Path) {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(path, b"x").unwrap();
    }

    #[test]
    fn directories_and_globs_give_sorted_relative_inputs_and_collisions_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let root = dir.path().join("data");
        for name in [
            "b/ep1.npz",
            "a/ep1.npz",
            "a/ep1.truth.npz",
            "a/.ep2.npz.tmp-1-0",
            "a/notes.txt",
            "c/d.hdf5",
            "z.zarr/.zgroup",
            "z.zarr/data/0.0",
        ] {
            touch(&root.join(name));
        }
        let episodes = discover(std::slice::from_ref(&root), InputKind::Episodes).unwrap();
        let names: Vec<&str> = episodes.iter().map(|i| i.relative.as_str()).collect();
        assert_eq!(names, ["a/ep1.npz", "b/ep1.npz"]);
        assert_eq!(episodes[0].path, root.join("a/ep1.npz"));
        let datasets = discover(std::slice::from_ref(&root), InputKind::Datasets).unwrap();
        let names: Vec<&str> = datasets.iter().map(|i| i.relative.as_str()).collect();
        assert_eq!(names, ["a/ep1.npz", "b/ep1.npz", "c/d.hdf5", "z.zarr"]);
        assert_eq!(datasets[3].relative_stem(), "z");

        let pattern = root.join("*/ep1.npz");
        assert!(is_batch(
            std::slice::from_ref(&pattern),
            InputKind::Episodes
        ));
        assert_eq!(literal_prefix(&pattern), root);
        let globbed = discover(&[pattern], InputKind::Episodes).unwrap();
        assert_eq!(globbed, episodes);

        // Two files given by name with the same file name collide.
        let error = discover(
            &[root.join("a/ep1.npz"), root.join("b/ep1.npz")],
            InputKind::Episodes,
        )
        .unwrap_err()
        .to_string();
        assert!(error.contains("\"ep1.npz\""), "{error}");
        let error = discover(&[root.join("nothing/*.npz")], InputKind::Episodes)
            .unwrap_err()
            .to_string();
        assert!(error.contains("no inputs"), "{error}");
        assert!(!is_batch(&[root.join("a/ep1.npz")], InputKind::Episodes));
        assert!(!is_batch(&[root.join("z.zarr")], InputKind::Datasets));
        assert!(is_batch(
            &[PathBuf::from("x.npz"), PathBuf::from("y.npz")],
            InputKind::Episodes
        ));
    }
}
