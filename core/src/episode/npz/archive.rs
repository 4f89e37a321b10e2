//! The NPZ container: a zip archive of `.npy` entries, stored or Deflate-compressed, as numpy's
//! `np.savez` / `np.savez_compressed` write it. Reading slices every entry out of the bytes (no
//! copy for stored entries), inflates it in one call into a buffer of its declared size and
//! checks its CRC-32; writing puts entries into a zip in the order given.

use std::borrow::Cow;
use std::io::{Cursor, Write};

use flate2::{Decompress, FlushDecompress, Status};
use zip::write::SimpleFileOptions;
use zip::{CompressionMethod, ZipArchive, ZipWriter};

use super::Compression;
use crate::episode::npy::{NpyArray, parse_npy};
use crate::error::EpisodeErrorKind;

/// One archive entry: its key (`.npy` stripped) and its raw `.npy` bytes.
pub type NpzEntry<'a> = (String, Cow<'a, [u8]>);

/// Deflate never expands data by more than about 1032:1; a larger declared size is a lie.
const MAX_DEFLATE_RATIO: usize = 1032;

/// Inflate a raw Deflate stream whose uncompressed size is declared as `size`, in one call.
fn inflate(raw: &[u8], size: usize, name: &str) -> Result<Vec<u8>, EpisodeErrorKind> {
    if size
        > raw
            .len()
            .saturating_mul(MAX_DEFLATE_RATIO)
            .saturating_add(1024)
    {
        return Err(EpisodeErrorKind::Archive(format!(
            "entry `{name}` declares {size} bytes from {} compressed bytes, which Deflate cannot produce",
            raw.len()
        )));
    }
    let mut out = Vec::with_capacity(size);
    let mut decoder = Decompress::new(false);
    let status = decoder
        .decompress_vec(raw, &mut out, FlushDecompress::Finish)
        .map_err(|e| {
            EpisodeErrorKind::Archive(format!("entry `{name}`: corrupt Deflate data: {e}"))
        })?;
    if status != Status::StreamEnd || out.len() != size {
        return Err(EpisodeErrorKind::Archive(format!(
            "entry `{name}`: Deflate data does not match its declared size of {size} bytes"
        )));
    }
    Ok(out)
}

/// Every entry of an NPZ archive: `(key, raw .npy bytes)`, in archive order, `.npy` stripped.
///
/// Entries are sliced straight out of `bytes` (no copy for stored entries) and inflated in one
/// call into a buffer of their declared size; the CRC-32 of every entry is checked.
pub fn read_npz_entries(bytes: &[u8]) -> Result<Vec<NpzEntry<'_>>, EpisodeErrorKind> {
    let mut archive = ZipArchive::new(Cursor::new(bytes)).map_err(zip_error)?;
    let mut raw_entries = Vec::with_capacity(archive.len());
    for i in 0..archive.len() {
        let file = archive
            .by_index_raw(i)
            .map_err(|e| EpisodeErrorKind::Archive(format!("entry {i}: {e}")))?;
        if file.is_dir() {
            continue;
        }
        let name = file
            .name()
            .map_err(|e| EpisodeErrorKind::Archive(format!("entry {i}: {e}")))?
            .into_owned();
        if file.encrypted() {
            return Err(EpisodeErrorKind::Archive(format!(
                "entry `{name}` is encrypted"
            )));
        }
        let method = file.compression();
        let crc = file.crc32();
        let to_usize = |v: u64| usize::try_from(v).unwrap_or(usize::MAX);
        let (start, compressed, size) = (
            file.data_start().map_or(usize::MAX, to_usize),
            to_usize(file.compressed_size()),
            to_usize(file.size()),
        );
        drop(file);
        let raw = start
            .checked_add(compressed)
            .and_then(|end| bytes.get(start..end))
            .ok_or_else(|| EpisodeErrorKind::Archive(format!("entry `{name}` is truncated")))?;
        raw_entries.push(RawEntry {
            name,
            method,
            crc,
            size,
            raw,
        });
    }
    // Inflating is most of a read: the entries in parallel, with the `parallel` feature.
    #[cfg(feature = "parallel")]
    let entries = {
        use rayon::prelude::*;
        raw_entries.into_par_iter().map(RawEntry::decode).collect()
    };
    #[cfg(not(feature = "parallel"))]
    let entries = raw_entries.into_iter().map(RawEntry::decode).collect();
    entries
}

/// An entry as it lies in the archive.
struct RawEntry<'a> {
    name: String,
    method: CompressionMethod,
    crc: u32,
    size: usize,
    raw: &'a [u8],
}

impl<'a> RawEntry<'a> {
    /// Its key and `.npy` bytes, inflated and checked against its CRC-32.
    fn decode(self) -> Result<NpzEntry<'a>, EpisodeErrorKind> {
        let Self {
            name,
            method,
            crc,
            size,
            raw,
        } = self;
        let compressed = raw.len();
        let data: Cow<'a, [u8]> = match method {
            CompressionMethod::Stored if compressed == size => Cow::Borrowed(raw),
            CompressionMethod::Stored => {
                return Err(EpisodeErrorKind::Archive(format!(
                    "stored entry `{name}` declares {size} bytes but holds {compressed}"
                )));
            }
            CompressionMethod::Deflated => Cow::Owned(inflate(raw, size, &name)?),
            other => {
                return Err(EpisodeErrorKind::Archive(format!(
                    "entry `{name}` uses unsupported compression {other:?} (use np.savez or np.savez_compressed)"
                )));
            }
        };
        if crc32fast::hash(&data) != crc {
            return Err(EpisodeErrorKind::Archive(format!(
                "entry `{name}` is corrupted (CRC-32 mismatch)"
            )));
        }
        let key = name.strip_suffix(".npy").unwrap_or(&name).to_string();
        Ok((key, data))
    }
}

/// Every array of an NPZ archive, parsed.
pub fn read_npz_arrays(bytes: &[u8]) -> Result<Vec<(String, NpyArray)>, EpisodeErrorKind> {
    read_npz_entries(bytes)?
        .into_iter()
        .map(|(key, raw)| {
            parse_npy(&raw)
                .map(|a| (key.clone(), a))
                .map_err(|error| EpisodeErrorKind::Npy {
                    key: key.clone(),
                    error,
                })
        })
        .collect()
}

/// Writes an NPZ archive entry by entry (`key.npy`), so that an episode's arrays are encoded
/// one at a time into a reused buffer.
pub struct NpzWriter {
    zip: ZipWriter<Cursor<Vec<u8>>>,
    method: CompressionMethod,
}

impl NpzWriter {
    /// An empty archive whose entries are compressed as `compression` says.
    #[must_use]
    pub fn new(compression: Compression) -> Self {
        Self {
            zip: ZipWriter::new(Cursor::new(Vec::new())),
            method: compression_method(compression),
        }
    }

    /// Add the entry `key.npy` holding `data`.
    pub fn put(&mut self, key: &str, data: &[u8]) -> Result<(), EpisodeErrorKind> {
        let options = SimpleFileOptions::default()
            .compression_method(self.method)
            .large_file(data.len() as u64 >= u64::from(u32::MAX));
        self.zip
            .start_file(format!("{key}.npy"), options)
            .map_err(zip_error)?;
        self.zip
            .write_all(data)
            .map_err(|error| EpisodeErrorKind::Io {
                action: "cannot write an archive entry",
                error,
            })
    }

    /// The archive's bytes.
    pub fn finish(self) -> Result<Vec<u8>, EpisodeErrorKind> {
        Ok(self.zip.finish().map_err(zip_error)?.into_inner())
    }
}

/// The zip method of a [`Compression`].
#[must_use]
pub fn compression_method(compression: Compression) -> CompressionMethod {
    match compression {
        Compression::Stored => CompressionMethod::Stored,
        Compression::Deflated => CompressionMethod::Deflated,
    }
}

/// An error of the zip crate as an archive error.
// Passed by value: it is the `map_err` of the zip crate's results.
#[allow(clippy::needless_pass_by_value)]
pub(crate) fn zip_error(error: zip::result::ZipError) -> EpisodeErrorKind {
    EpisodeErrorKind::Archive(error.to_string())
}
