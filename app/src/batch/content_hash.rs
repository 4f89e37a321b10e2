//! The SHA-256 of an input or an output, as a manifest records it (lower-case hex).
//!
//! A file's hash is `sha256sum`'s. A directory's (a dataset directory, a folder of augmented
//! episodes) is the SHA-256 of one line `<relative path>\t<file's SHA-256>\n` per file, in
//! byte order of the `/`-separated relative paths; an interrupted write's temporary files
//! (`.name.tmp-…`) are not part of it.

use std::io::Read as _;
use std::path::Path;

use sha2::{Digest as _, Sha256};
use umr_core::fs::FileError;

fn hex(bytes: &[u8]) -> String {
    use std::fmt::Write as _;
    bytes.iter().fold(String::with_capacity(64), |mut out, b| {
        let _ = write!(out, "{b:02x}");
        out
    })
}

/// The SHA-256 of `bytes`, lower-case hex.
#[must_use]
pub fn sha256_hex(bytes: &[u8]) -> String {
    hex(&Sha256::digest(bytes))
}

/// Whether a file name is one of [`umr_core::fs::write_atomic`]'s temporary files.
#[must_use]
pub fn is_temporary(name: &str) -> bool {
    name.starts_with('.') && name.contains(".tmp-")
}

fn file_sha256(path: &Path) -> Result<String, FileError> {
    let mut file = std::fs::File::open(path).map_err(FileError::at(path, "cannot open"))?;
    let mut hash = Sha256::new();
    let mut buffer = vec![0_u8; 1 << 16];
    loop {
        let read = file
            .read(&mut buffer)
            .map_err(FileError::at(path, "cannot read the file"))?;
        if read == 0 {
            break;
        }
        hash.update(&buffer[..read]);
    }
    Ok(hex(&hash.finalize()))
}

fn files_under(
    dir: &Path,
    prefix: &str,
    files: &mut Vec<(String, std::path::PathBuf)>,
) -> Result<(), FileError> {
    for entry in std::fs::read_dir(dir).map_err(FileError::at(dir, "cannot list the directory"))? {
        let entry = entry.map_err(FileError::at(dir, "cannot list the directory"))?;
        let name = entry.file_name().to_string_lossy().into_owned();
        if is_temporary(&name) {
            continue;
        }
        let relative = if prefix.is_empty() {
            name
        } else {
            format!("{prefix}/{name}")
        };
        let path = entry.path();
        if path.is_dir() {
            files_under(&path, &relative, files)?;
        } else {
            files.push((relative, path));
        }
    }
    Ok(())
}

/// The SHA-256 of the file or directory at `path` (see the module docs).
///
/// # Errors
/// It cannot be opened, listed or read.
pub fn sha256_of(path: &Path) -> Result<String, FileError> {
    if !path.is_dir() {
        return file_sha256(path);
    }
    let mut files = Vec::new();
    files_under(path, "", &mut files)?;
    files.sort();
    let mut hash = Sha256::new();
    for (relative, file) in files {
        hash.update(format!("{relative}\t{}\n", file_sha256(&file)?).as_bytes());
    }
    Ok(hex(&hash.finalize()))
}

/// Remove what an interrupted write left at `output`: its temporary files beside it, and for a
/// directory of outputs, those inside it. Only the writer of `output` calls this (each output
/// belongs to one input, and each input to one shard).
pub fn remove_temporaries(output: &Path) {
    let mut dirs = vec![];
    if let (Some(parent), Some(name)) = (output.parent(), output.file_name()) {
        let prefix = format!(".{}.tmp-", name.to_string_lossy());
        dirs.push((parent.to_path_buf(), Some(prefix)));
    }
    if output.is_dir() {
        dirs.push((output.to_path_buf(), None));
    }
    for (dir, prefix) in dirs {
        let Ok(listing) = std::fs::read_dir(&dir) else {
            continue;
        };
        for entry in listing.filter_map(Result::ok) {
            let name = entry.file_name().to_string_lossy().into_owned();
            let ours = prefix
                .as_ref()
                .map_or(is_temporary(&name), |p| name.starts_with(p));
            if ours {
                let _ = std::fs::remove_file(entry.path());
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::{remove_temporaries, sha256_of};

    #[test]
    fn files_hash_as_sha256sum_and_directories_by_their_files_without_temporaries() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("a.txt");
        std::fs::write(&file, b"abc").unwrap();
        assert_eq!(
            sha256_of(&file).unwrap(),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
        let out = dir.path().join("out");
        std::fs::create_dir_all(out.join("sub")).unwrap();
        std::fs::write(out.join("x.npz"), b"1").unwrap();
        std::fs::write(out.join("sub/y.npz"), b"2").unwrap();
        let before = sha256_of(&out).unwrap();
        std::fs::write(out.join(".x.npz.tmp-9-0"), b"partial").unwrap();
        assert_eq!(sha256_of(&out).unwrap(), before);
        std::fs::write(out.join("sub/y.npz"), b"3").unwrap();
        let changed = sha256_of(&out).unwrap();
        assert_ne!(changed, before);
        std::fs::write(dir.path().join(".out.tmp-1-2"), b"partial").unwrap();
        remove_temporaries(&out);
        assert!(!out.join(".x.npz.tmp-9-0").exists());
        assert!(!dir.path().join(".out.tmp-1-2").exists());
        assert!(out.join("x.npz").exists() && file.exists());
        assert!(sha256_of(&dir.path().join("missing")).is_err());
    }
}
