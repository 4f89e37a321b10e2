//! A dataset laid out as files under a root, read by key (`data/state/.zarray`,
//! `meta/info.json`): a directory on disk, or a zip of one — as `zarr.ZipStore` writes it, or as
//! the browser's upload of a directory arrives, with the root in a folder of the archive.

use std::borrow::Cow;
use std::collections::HashMap;
use std::path::PathBuf;

use crate::episode::npz::read_npz_entries;
use crate::error::EpisodeErrorKind;

/// Where a dataset's keys live.
#[derive(Debug)]
pub enum KeyStore<'a> {
    /// A directory on disk (native only).
    Dir(PathBuf),
    /// The entries of a zip archive, with the folder above the root stripped.
    Zip(HashMap<String, Cow<'a, [u8]>>),
}

impl<'a> KeyStore<'a> {
    /// The dataset in the zip archive `bytes` whose root holds one of `markers` (a file name
    /// such as `.zgroup` or `meta/info.json`): the shallowest marker gives the prefix stripped
    /// from every key.
    pub fn zip(bytes: &'a [u8], markers: &[&str]) -> Result<Self, EpisodeErrorKind> {
        let entries = read_npz_entries(bytes)?;
        let prefix = entries
            .iter()
            .filter_map(|(name, _)| markers.iter().find_map(|m| name.strip_suffix(m)))
            .filter(|prefix| prefix.is_empty() || prefix.ends_with('/'))
            .min_by_key(|prefix| prefix.matches('/').count())
            .ok_or_else(|| {
                EpisodeErrorKind::Archive(format!(
                    "no {} in the archive",
                    markers
                        .iter()
                        .map(|m| format!("`{m}`"))
                        .collect::<Vec<_>>()
                        .join(" or ")
                ))
            })?
            .to_owned();
        Ok(Self::Zip(
            entries
                .into_iter()
                .filter_map(|(name, data)| {
                    name.strip_prefix(&prefix).map(|key| (key.to_owned(), data))
                })
                .collect(),
        ))
    }

    fn path(root: &std::path::Path, key: &str) -> PathBuf {
        key.split('/')
            .fold(root.to_path_buf(), |p, part| p.join(part))
    }

    /// The bytes of `key`, `None` when absent.
    pub fn get(&self, key: &str) -> Result<Option<Cow<'_, [u8]>>, EpisodeErrorKind> {
        match self {
            Self::Dir(root) => match std::fs::read(Self::path(root, key)) {
                Ok(bytes) => Ok(Some(Cow::Owned(bytes))),
                Err(error) if error.kind() == std::io::ErrorKind::NotFound => Ok(None),
                Err(error) => Err(EpisodeErrorKind::Io {
                    action: "cannot read a dataset file",
                    error,
                }),
            },
            Self::Zip(entries) => Ok(entries.get(key).map(|b| Cow::Borrowed(b.as_ref()))),
        }
    }

    /// Whether the store holds `key`.
    #[must_use]
    pub fn contains(&self, key: &str) -> bool {
        match self {
            Self::Dir(root) => Self::path(root, key).exists(),
            Self::Zip(entries) => entries.contains_key(key),
        }
    }

    /// Every key under the folder `folder` (recursively), sorted.
    pub fn keys_under(&self, folder: &str) -> Result<Vec<String>, EpisodeErrorKind> {
        let prefix = format!("{}/", folder.trim_end_matches('/'));
        let mut keys = match self {
            Self::Dir(root) => {
                let mut keys = Vec::new();
                let mut pending = vec![Self::path(root, folder)];
                while let Some(dir) = pending.pop() {
                    let entries = match std::fs::read_dir(&dir) {
                        Ok(entries) => entries,
                        Err(error) if error.kind() == std::io::ErrorKind::NotFound => continue,
                        Err(error) => {
                            return Err(EpisodeErrorKind::Io {
                                action: "cannot list a dataset folder",
                                error,
                            });
                        }
                    };
                    for entry in entries.flatten() {
                        let path = entry.path();
                        if path.is_dir() {
                            pending.push(path);
                        } else if let Ok(relative) = path.strip_prefix(root) {
                            let parts: Vec<String> = relative
                                .components()
                                .map(|c| c.as_os_str().to_string_lossy().into_owned())
                                .collect();
                            keys.push(parts.join("/"));
                        }
                    }
                }
                keys
            }
            Self::Zip(entries) => entries
                .keys()
                .filter(|k| k.starts_with(&prefix))
                .cloned()
                .collect(),
        };
        keys.sort();
        Ok(keys)
    }
}
