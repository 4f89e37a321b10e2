//! Encoding an episode as NPZ bytes: the episode's arrays in file order (the required keys,
//! the optional ones it has, its layers) as little-endian C-order `.npy` entries, then the
//! entries it kept verbatim, byte-identical to what numpy writes for the same arrays.
//!
//! [`write_npz_bytes_reusing`] writes the same entries faster when the episode was read from an
//! NPZ and most of it is unchanged (`umr segment` adds layers to an episode it read): an entry
//! whose `.npy` bytes are those of the source's entry of the same name (same size and CRC-32,
//! compressed as asked) is copied from the source still compressed, and the other entries are
//! compressed each into an archive of its own, in parallel with the `parallel` feature, then
//! copied in the same way; an entry that Deflate cannot shrink by an eighth is stored.

use std::io::Cursor;

use zip::{ZipArchive, ZipWriter};

use super::Compression;
use super::archive::{NpzWriter, compression_method, zip_error};
use crate::episode::model::{Episode, FloatPrecision};
use crate::episode::npy::{ArrayData, NpyArray, write_npy};
use crate::error::EpisodeErrorKind;

/// The arrays an episode is written as, in file order.
#[must_use]
pub fn episode_arrays(episode: &Episode) -> Vec<(String, NpyArray)> {
    let (t, n) = (episode.frames(), episode.points_per_frame());
    let mut out = vec![(
        "points".to_string(),
        NpyArray {
            shape: vec![t, n, 3],
            data: ArrayData::F32(episode.points().iter().flatten().copied().collect()),
        },
    )];
    if let Some(colors) = episode.colors() {
        out.push((
            "colors".into(),
            NpyArray {
                shape: vec![t, n, 3],
                data: ArrayData::U8(colors.iter().flatten().copied().collect()),
            },
        ));
    }
    let ee: Vec<f64> = episode
        .ee_pose_matrices()
        .iter()
        .flat_map(|m| m.transpose().iter().copied().collect::<Vec<_>>())
        .collect();
    out.push((
        "ee_pose".into(),
        NpyArray {
            shape: vec![t, 4, 4],
            data: ArrayData::F64(ee),
        },
    ));
    let gripper = match episode.parts().gripper_precision {
        FloatPrecision::F32 => {
            ArrayData::F32(episode.gripper().iter().map(|&g| g as f32).collect())
        }
        FloatPrecision::F64 => ArrayData::F64(episode.gripper().to_vec()),
    };
    out.push(("gripper".into(), NpyArray::vector(gripper)));
    out.push((
        "timestamps".into(),
        NpyArray::vector(ArrayData::F64(episode.timestamps_s().to_vec())),
    ));
    if let Some(text) = episode.instruction() {
        out.push(("instruction".into(), NpyArray::unicode_scalar(text)));
    }
    if let Some(k) = episode.camera_intrinsics() {
        out.push((
            "camera_intrinsics".into(),
            NpyArray {
                shape: vec![3, 3],
                data: ArrayData::F64(k.transpose().iter().copied().collect()),
            },
        ));
    }
    if let Some(e) = episode.camera_extrinsics() {
        out.push((
            "camera_extrinsics".into(),
            NpyArray {
                shape: vec![4, 4],
                data: ArrayData::F64(e.transpose().iter().copied().collect()),
            },
        ));
    }
    for layer in episode.layers() {
        out.push((layer.name.clone(), layer.array.clone()));
    }
    out
}

/// Serialise an episode as NPZ bytes.
pub fn write_npz_bytes(
    episode: &Episode,
    compression: Compression,
) -> Result<Vec<u8>, EpisodeErrorKind> {
    let mut npz = NpzWriter::new(compression);
    let mut buffer = Vec::new();
    for (key, array) in episode_arrays(episode) {
        buffer.clear();
        write_npy(&array, &mut buffer);
        npz.put(&key, &buffer)?;
    }
    for (key, raw) in episode.extras() {
        npz.put(key, raw)?;
    }
    npz.finish()
}

/// The `.npy` bytes of every entry of `episode`, in file order.
fn entry_bytes(episode: &Episode) -> Vec<(String, Vec<u8>)> {
    let mut out: Vec<(String, Vec<u8>)> = episode_arrays(episode)
        .into_iter()
        .map(|(key, array)| {
            let mut buffer = Vec::new();
            write_npy(&array, &mut buffer);
            (key, buffer)
        })
        .collect();
    out.extend(episode.extras().iter().cloned());
    out
}

/// Bytes of each sample [`deflate_pays`] compresses, and how many samples it takes.
const SAMPLE_BYTES: usize = 16 * 1024;
/// See [`SAMPLE_BYTES`].
const SAMPLES: usize = 4;

/// Whether Deflate shrinks `data` by at least an eighth, judged on [`SAMPLES`] samples of
/// [`SAMPLE_BYTES`] spread over it (entries shorter than all the samples together always
/// are deflated). Dense float arrays (the co-motion evidence g) shrink by about a tenth at
/// several times the cost of the others; zip tools store what Deflate cannot shrink.
fn deflate_pays(data: &[u8]) -> bool {
    if data.len() < SAMPLES * SAMPLE_BYTES {
        return true;
    }
    let stride = (data.len() - SAMPLE_BYTES) / (SAMPLES - 1);
    let mut compressed = 0u64;
    for k in 0..SAMPLES {
        let sample = &data[k * stride..k * stride + SAMPLE_BYTES];
        let mut deflate = flate2::Compress::new(flate2::Compression::default(), false);
        let mut out = Vec::with_capacity(SAMPLE_BYTES + 64);
        if deflate
            .compress_vec(sample, &mut out, flate2::FlushCompress::Finish)
            .is_err()
        {
            return true;
        }
        compressed += deflate.total_out();
    }
    compressed * 8 <= (SAMPLES * SAMPLE_BYTES) as u64 * 7
}

/// Serialise an episode as NPZ bytes, copying the entries it shares unchanged with `source`
/// (the bytes of the NPZ it was read from) as they are and compressing the others in parallel
/// (see the module docs). The archive holds the entries [`write_npz_bytes`] writes, in the
/// same order, and decodes to the same arrays; `source` may be any bytes (nothing is copied
/// from what is not a zip archive).
pub fn write_npz_bytes_reusing(
    episode: &Episode,
    compression: Compression,
    source: &[u8],
) -> Result<Vec<u8>, EpisodeErrorKind> {
    let method = compression_method(compression);
    let entries = entry_bytes(episode);
    let mut source = ZipArchive::new(Cursor::new(source)).ok();
    let reused: Vec<Option<usize>> = entries
        .iter()
        .map(|(key, data)| {
            let archive = source.as_mut()?;
            let index = archive.index_for_name(&format!("{key}.npy"))?;
            let file = archive.by_index_raw(index).ok()?;
            let same = file.compression() == method
                && file.size() == data.len() as u64
                && file.crc32() == crc32fast::hash(data);
            same.then_some(index)
        })
        .collect();
    let compress = |(key, data): &(String, Vec<u8>)| -> Result<Vec<u8>, EpisodeErrorKind> {
        let own = if compression == Compression::Deflated && !deflate_pays(data) {
            Compression::Stored
        } else {
            compression
        };
        let mut single = NpzWriter::new(own);
        single.put(key, data)?;
        single.finish()
    };
    let single = |k: usize| reused[k].is_none().then(|| compress(&entries[k]));
    #[cfg(feature = "parallel")]
    let singles: Vec<Option<Result<Vec<u8>, EpisodeErrorKind>>> = {
        use rayon::prelude::*;
        (0..entries.len()).into_par_iter().map(single).collect()
    };
    #[cfg(not(feature = "parallel"))]
    let singles: Vec<Option<Result<Vec<u8>, EpisodeErrorKind>>> =
        (0..entries.len()).map(single).collect();
    let mut zip = ZipWriter::new(Cursor::new(Vec::new()));
    for (reuse, single) in reused.iter().zip(singles) {
        match (reuse, single, source.as_mut()) {
            (Some(index), _, Some(archive)) => {
                let file = archive.by_index_raw(*index).map_err(zip_error)?;
                zip.raw_copy_file(file).map_err(zip_error)?;
            }
            (_, Some(bytes), _) => {
                let bytes = bytes?;
                let mut archive =
                    ZipArchive::new(Cursor::new(bytes.as_slice())).map_err(zip_error)?;
                let file = archive.by_index_raw(0).map_err(zip_error)?;
                zip.raw_copy_file(file).map_err(zip_error)?;
            }
            _ => {
                return Err(EpisodeErrorKind::Archive(
                    "an entry was neither copied nor compressed".into(),
                ));
            }
        }
    }
    Ok(zip.finish().map_err(zip_error)?.into_inner())
}
