//! The manifest of a batch run: one JSON object per line and per input, saying what was read
//! (path and SHA-256), what was written (path and SHA-256), by which command, how it ended and
//! how long it took. It is both the run's record and its resume point.
//!
//! While a run works, each finished input's line is appended and synced, so a run that is
//! killed loses at most the input it was on. When the run ends, the manifest is rewritten
//! atomically with one line per input ([`merge`]). Lines an earlier, killed run left twice, or
//! a torn last line, are resolved the same way on the next run.

use std::collections::BTreeMap;
use std::io::Write as _;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use umr_core::fs::{FileError, write_atomic};

use super::content_hash::sha256_of;
use crate::AppError;

/// How an input ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Status {
    /// Its output was written.
    Ok,
    /// It failed; `error` says why.
    Failed,
}

/// One input's line.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ManifestLine {
    /// The input as the run saw it.
    pub input: String,
    /// Its path relative to the directory or glob it came from: the line's key.
    pub relative: String,
    /// The input's SHA-256 ([`super::content_hash`]).
    pub input_sha256: String,
    /// The output (a file, or a directory of them).
    pub output: String,
    /// The output's SHA-256; none when the input failed.
    pub output_sha256: Option<String>,
    /// The command (`segment`, `augment`, `convert`).
    pub command: String,
    /// The SHA-256 of the command's options and umr's version
    /// ([`super::BatchSettings::options_sha256`]): an output made with other options is not
    /// done.
    #[serde(default)]
    pub options_sha256: String,
    /// How it ended.
    pub status: Status,
    /// Seconds the input took (hashing included).
    pub seconds: f64,
    /// Why it failed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    /// The shard of the run that wrote it (`I/N`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shard: Option<String>,
}

impl ManifestLine {
    /// Whether the output this line records is there with the recorded hash.
    #[must_use]
    pub fn output_verifies(&self) -> bool {
        self.status == Status::Ok
            && self.output_sha256.as_deref().is_some_and(|want| {
                Path::new(&self.output).exists()
                    && sha256_of(Path::new(&self.output)).is_ok_and(|have| have == want)
            })
    }
}

/// A manifest's lines, and the numbers of the lines that did not parse (a killed writer's torn
/// last line; anything else that is not a line of a manifest).
#[derive(Debug, Default)]
pub struct ManifestRead {
    /// The lines that parsed, in file order.
    pub lines: Vec<ManifestLine>,
    /// The 1-based numbers of those that did not.
    pub unreadable: Vec<usize>,
}

/// Read the manifest at `path`; a missing file is an empty manifest.
///
/// # Errors
/// It exists and cannot be read.
pub fn read_manifest(path: &Path) -> Result<ManifestRead, AppError> {
    if !path.exists() {
        return Ok(ManifestRead::default());
    }
    let text = std::fs::read(path).map_err(FileError::at(path, "cannot read the manifest"))?;
    let text = String::from_utf8_lossy(&text);
    let mut read = ManifestRead::default();
    for (number, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        match serde_json::from_str(line) {
            Ok(parsed) => read.lines.push(parsed),
            Err(_) => read.unreadable.push(number + 1),
        }
    }
    Ok(read)
}

/// The manifests in `dir`: its `manifest*.jsonl` files, in name order.
#[must_use]
pub fn manifests_in(dir: &Path) -> Vec<PathBuf> {
    let Ok(listing) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut found: Vec<PathBuf> = listing
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| {
            p.is_file()
                && p.file_name().is_some_and(|n| {
                    let n = n.to_string_lossy();
                    n.starts_with("manifest") && n.ends_with(".jsonl")
                })
        })
        .collect();
    found.sort();
    found
}

/// One line per input (`command`, `relative`) of `lines`: the last whose output verifies, else
/// the last `ok` one, else the last; sorted by relative path.
#[must_use]
pub fn merge(lines: impl IntoIterator<Item = ManifestLine>) -> Vec<ManifestLine> {
    let mut by_input: BTreeMap<(String, String), Vec<ManifestLine>> = BTreeMap::new();
    for line in lines {
        by_input
            .entry((line.relative.clone(), line.command.clone()))
            .or_default()
            .push(line);
    }
    by_input
        .into_values()
        .filter_map(|mut candidates| {
            if candidates.len() == 1 {
                return candidates.pop();
            }
            let verified = candidates.iter().rposition(ManifestLine::output_verifies);
            let ok = candidates.iter().rposition(|l| l.status == Status::Ok);
            let pick = verified.or(ok).unwrap_or(candidates.len() - 1);
            Some(candidates.swap_remove(pick))
        })
        .collect()
}

/// Write `lines` as the manifest at `path`, atomically.
///
/// # Errors
/// It cannot be written.
pub fn write_manifest(path: &Path, lines: &[ManifestLine]) -> Result<(), AppError> {
    let mut text = String::new();
    for line in lines {
        text.push_str(&serde_json::to_string(line)?);
        text.push('\n');
    }
    write_atomic(path, text.as_bytes())?;
    Ok(())
}

/// The manifest a run appends to while it works.
pub struct ManifestJournal {
    path: PathBuf,
    file: std::fs::File,
}

impl ManifestJournal {
    /// Open `path` for appending (created when missing).
    ///
    /// # Errors
    /// It cannot be opened.
    pub fn open(path: &Path) -> Result<Self, AppError> {
        let file = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(path)
            .map_err(FileError::at(path, "cannot open the manifest"))?;
        Ok(Self {
            path: path.to_path_buf(),
            file,
        })
    }

    /// Append `line` (one write of the whole line, then a sync).
    ///
    /// # Errors
    /// It cannot be written.
    pub fn append(&mut self, line: &ManifestLine) -> Result<(), AppError> {
        let mut text = serde_json::to_string(line)?;
        text.push('\n');
        self.file
            .write_all(text.as_bytes())
            .and_then(|()| self.file.sync_data())
            .map_err(FileError::at(&self.path, "cannot append to the manifest"))?;
        Ok(())
    }
}

/// What `umr manifest merge` did.
#[derive(Debug)]
pub struct MergeReport {
    /// Lines read, over all manifests.
    pub read: usize,
    /// Lines that did not parse, as `file:line`.
    pub unreadable: Vec<String>,
    /// The merged lines.
    pub lines: Vec<ManifestLine>,
}

/// Merge the manifests `inputs` (files, or directories whose `manifest*.jsonl` are read,
/// except `out`) into `out`, atomically.
///
/// # Errors
/// A manifest cannot be read, or `out` cannot be written.
pub fn merge_files(out: &Path, inputs: &[PathBuf]) -> Result<MergeReport, AppError> {
    let mut files = Vec::new();
    for input in inputs {
        if input.is_dir() {
            files.extend(
                manifests_in(input)
                    .into_iter()
                    .filter(|p| !umr_core::fs::is_same_file(p, out)),
            );
        } else if input.exists() {
            files.push(input.clone());
        } else {
            return Err(AppError::InvalidArgument(format!(
                "{}: no such manifest",
                input.display()
            )));
        }
    }
    let mut all = Vec::new();
    let mut unreadable = Vec::new();
    for file in &files {
        let read = read_manifest(file)?;
        all.extend(read.lines);
        unreadable.extend(
            read.unreadable
                .iter()
                .map(|n| format!("{}:{n}", file.display())),
        );
    }
    let count = all.len();
    let lines = merge(all);
    write_manifest(out, &lines)?;
    Ok(MergeReport {
        read: count,
        unreadable,
        lines,
    })
}

#[cfg(test)]
mod tests {
    use super::{ManifestJournal, ManifestLine, Status, merge, read_manifest, write_manifest};

    fn line(relative: &str, output: &str, hash: Option<&str>, status: Status) -> ManifestLine {
        ManifestLine {
            input: format!("data/{relative}"),
            relative: relative.into(),
            input_sha256: "00".into(),
            output: output.into(),
            output_sha256: hash.map(Into::into),
            command: "segment".into(),
            options_sha256: "11".into(),
            status,
            seconds: 1.0,
            error: (status == Status::Failed).then(|| "bad".into()),
            shard: None,
        }
    }

    #[test]
    fn merging_keeps_one_line_per_input_preferring_a_verified_output_and_torn_lines_are_skipped() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("a.npz");
        std::fs::write(&out, b"abc").unwrap();
        let good = "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad";
        let out_s = out.display().to_string();
        let merged = merge([
            line("a.npz", &out_s, Some(good), Status::Ok),
            line("a.npz", &out_s, Some("ff"), Status::Ok),
            line("a.npz", &out_s, None, Status::Failed),
            line("b.npz", "nowhere", None, Status::Failed),
            line("c.npz", "nowhere", Some("ee"), Status::Ok),
            line("c.npz", "nowhere", None, Status::Failed),
        ]);
        assert_eq!(merged.len(), 3);
        assert_eq!(merged[0].output_sha256.as_deref(), Some(good));
        assert_eq!(merged[1].status, Status::Failed);
        assert_eq!(merged[2].status, Status::Ok);
        assert!(merged[0].output_verifies() && !merged[2].output_verifies());

        let path = dir.path().join("manifest.jsonl");
        write_manifest(&path, &merged).unwrap();
        let mut journal = ManifestJournal::open(&path).unwrap();
        journal
            .append(&line("d.npz", "x", None, Status::Failed))
            .unwrap();
        drop(journal);
        // A writer killed mid-line.
        let mut bytes = std::fs::read(&path).unwrap();
        bytes.extend_from_slice(b"{\"input\": \"data/e.n");
        std::fs::write(&path, bytes).unwrap();
        let read = read_manifest(&path).unwrap();
        assert_eq!(read.lines.len(), 4);
        assert_eq!(read.lines[..3], merged[..]);
        assert_eq!(read.unreadable, vec![5]);
        assert!(
            read_manifest(&dir.path().join("none.jsonl"))
                .unwrap()
                .lines
                .is_empty()
        );
    }
}
