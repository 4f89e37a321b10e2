//! Reading and writing the UMR episode NPZ format (`docs/episode-format.md`): a zip archive of
//! `.npy` arrays, stored or Deflate-compressed, as numpy's `np.savez` / `np.savez_compressed`
//! write it.
//!
//! Reading works from bytes (the browser) or a path; every error names the file and the key.
//! Writing goes to a temporary file beside the target that is renamed over it, so a crash never
//! leaves a half-written episode, and [`check_not_source`] refuses to overwrite the input.

use std::borrow::Cow;
use std::io::{Cursor, Write};
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};

use flate2::{Decompress, FlushDecompress, Status};
use nalgebra::{Isometry3, Matrix3, Matrix4, Quaternion, Translation3, UnitQuaternion, Vector3};
use zip::write::SimpleFileOptions;
use zip::{CompressionMethod, ZipArchive, ZipWriter};

use super::model::{Episode, EpisodeParts, FloatPrecision, Layer, RESERVED_KEYS};
use super::npy::{ArrayData, NpyArray, f16_to_f32, parse_npy, split_npy, write_npy};
use crate::error::{EpisodeError, EpisodeErrorKind};

/// How far a `(T, 7)` pose quaternion's norm may be from 1.
pub const QUATERNION_NORM_TOLERANCE: f64 = 1e-3;

/// Zip compression of the written entries.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Compression {
    /// Stored (`np.savez`): largest file, fastest to read and write.
    Stored,
    /// Deflate (`np.savez_compressed`).
    #[default]
    Deflated,
}

fn bad(key: &str, message: impl Into<String>) -> EpisodeErrorKind {
    EpisodeErrorKind::BadArray {
        key: key.into(),
        message: message.into(),
    }
}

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
    let archive_error = |e: zip::result::ZipError| EpisodeErrorKind::Archive(e.to_string());
    let mut archive = ZipArchive::new(Cursor::new(bytes)).map_err(archive_error)?;
    let mut entries = Vec::with_capacity(archive.len());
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
        let data: Cow<'_, [u8]> = match method {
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
        entries.push((key, data));
    }
    Ok(entries)
}

/// Every array of an NPZ archive, parsed.
pub fn read_npz_arrays(bytes: &[u8]) -> Result<Vec<(String, NpyArray)>, EpisodeErrorKind> {
    read_npz_entries(bytes)?
        .into_iter()
        .map(|(key, raw)| {
            parse_npy(&raw)
                .map(|a| (key.clone(), a))
                .map_err(|m| bad(&key, m))
        })
        .collect()
}

fn float_values(key: &str, array: &NpyArray) -> Result<Vec<f64>, EpisodeErrorKind> {
    match &array.data {
        ArrayData::F16(_) | ArrayData::F32(_) | ArrayData::F64(_) => array
            .data
            .to_f64_vec()
            .ok_or_else(|| bad(key, "not numeric")),
        other => Err(bad(
            key,
            format!("expected a float dtype, found {}", other.descr()),
        )),
    }
}

fn expect_shape(
    key: &str,
    array: &NpyArray,
    expected: &[usize],
    text: &str,
) -> Result<(), EpisodeErrorKind> {
    if array.shape == expected {
        Ok(())
    } else {
        Err(bad(
            key,
            format!("expected shape {text}, found {:?}", array.shape),
        ))
    }
}

fn frame_of_non_finite(
    key: &str,
    values: &[f64],
    per_frame: usize,
) -> Result<(), EpisodeErrorKind> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(i) => Err(EpisodeErrorKind::NonFinite {
            key: key.into(),
            frame: i / per_frame.max(1),
            value: values[i],
        }),
        None => Ok(()),
    }
}

/// Decode `points`; little-endian C-order float32 (what numpy writes) goes straight from the
/// bytes into `[f32; 3]` without an intermediate array. Finiteness is checked by the model.
fn decode_points(raw: &[u8]) -> Result<(usize, usize, Vec<[f32; 3]>), EpisodeErrorKind> {
    let (header, data) = split_npy(raw).map_err(|m| bad("points", m))?;
    if header.shape.len() != 3 || header.shape[2] != 3 {
        return Err(bad(
            "points",
            format!("expected shape (T, N, 3), found {:?}", header.shape),
        ));
    }
    let (t, n) = (header.shape[0], header.shape[1]);
    if header.kind == 'f' && header.size == 4 && header.little_endian && !header.fortran_order {
        let points = data
            .chunks_exact(12)
            .map(|c| {
                let f = |i: usize| f32::from_le_bytes([c[i], c[i + 1], c[i + 2], c[i + 3]]);
                [f(0), f(4), f(8)]
            })
            .collect();
        return Ok((t, n, points));
    }
    let array = parse_npy(raw).map_err(|m| bad("points", m))?;
    let points: Vec<[f32; 3]> = match &array.data {
        ArrayData::F32(v) => v.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect(),
        ArrayData::F64(v) => v
            .chunks_exact(3)
            .map(|c| [c[0] as f32, c[1] as f32, c[2] as f32])
            .collect(),
        ArrayData::F16(v) => v
            .chunks_exact(3)
            .map(|c| [f16_to_f32(c[0]), f16_to_f32(c[1]), f16_to_f32(c[2])])
            .collect(),
        other => {
            return Err(bad(
                "points",
                format!(
                    "expected float16, float32 or float64, found {}",
                    other.descr()
                ),
            ));
        }
    };
    Ok((t, n, points))
}

fn decode_colors(raw: &[u8], t: usize, n: usize) -> Result<Vec<[u8; 3]>, EpisodeErrorKind> {
    let (header, data) = split_npy(raw).map_err(|m| bad("colors", m))?;
    if header.kind != 'u' || header.size != 1 {
        return Err(bad(
            "colors",
            format!("expected uint8, found {}{}", header.kind, header.size),
        ));
    }
    if header.shape.len() != 3 || header.shape[2] != 3 {
        return Err(bad(
            "colors",
            format!("expected shape ({t}, {n}, 3), found {:?}", header.shape),
        ));
    }
    if header.shape[0] != t {
        return Err(EpisodeErrorKind::FrameCountMismatch {
            key: "colors".into(),
            found: header.shape[0],
            expected: t,
        });
    }
    if header.shape[1] != n {
        return Err(bad(
            "colors",
            format!("expected shape ({t}, {n}, 3), found {:?}", header.shape),
        ));
    }
    let colors = if header.fortran_order {
        match parse_npy(raw).map_err(|m| bad("colors", m))?.data {
            ArrayData::U8(v) => v.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect(),
            _ => return Err(bad("colors", "expected uint8")),
        }
    } else {
        data.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect()
    };
    Ok(colors)
}

fn decode_ee_pose(array: &NpyArray, t: usize) -> Result<Vec<Matrix4<f64>>, EpisodeErrorKind> {
    let values = float_values("ee_pose", array)?;
    let found = array.shape.first().copied().unwrap_or(0);
    match array.shape.as_slice() {
        [_, 4, 4] | [_, 7] if found != t => Err(EpisodeErrorKind::FrameCountMismatch {
            key: "ee_pose".into(),
            found,
            expected: t,
        }),
        [_, 4, 4] => {
            frame_of_non_finite("ee_pose", &values, 16)?;
            Ok(values
                .chunks_exact(16)
                .map(Matrix4::from_row_slice)
                .collect())
        }
        [_, 7] => {
            frame_of_non_finite("ee_pose", &values, 7)?;
            values
                .chunks_exact(7)
                .enumerate()
                .map(|(frame, p)| {
                    let q = Quaternion::new(p[6], p[3], p[4], p[5]);
                    let norm = q.norm();
                    if (norm - 1.0).abs() > QUATERNION_NORM_TOLERANCE {
                        return Err(EpisodeErrorKind::BadPose {
                            frame,
                            message: format!("quaternion [qx, qy, qz, qw] = {:?} has norm {norm}, not 1 (+/- {QUATERNION_NORM_TOLERANCE})", &p[3..7]),
                        });
                    }
                    let pose = Isometry3::from_parts(
                        Translation3::from(Vector3::new(p[0], p[1], p[2])),
                        UnitQuaternion::from_quaternion(q),
                    );
                    Ok(pose.to_homogeneous())
                })
                .collect()
        }
        other => Err(bad(
            "ee_pose",
            format!("expected shape ({t}, 4, 4) or ({t}, 7), found {other:?}"),
        )),
    }
}

fn decode_series(key: &str, array: &NpyArray, t: usize) -> Result<Vec<f64>, EpisodeErrorKind> {
    let values = float_values(key, array)?;
    match array.shape.as_slice() {
        [found] if *found != t => Err(EpisodeErrorKind::FrameCountMismatch {
            key: key.into(),
            found: *found,
            expected: t,
        }),
        [_] => Ok(values),
        other => Err(bad(key, format!("expected shape ({t},), found {other:?}"))),
    }
}

fn decode_matrix<const R: usize>(
    key: &str,
    array: &NpyArray,
) -> Result<Vec<f64>, EpisodeErrorKind> {
    let values = float_values(key, array)?;
    expect_shape(key, array, &[R, R], &format!("({R}, {R})"))?;
    Ok(values)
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

/// The bytes of a file, with an error that names it.
pub fn read_file_bytes(path: &Path) -> Result<Vec<u8>, EpisodeError> {
    std::fs::read(path).map_err(|error| {
        EpisodeError::new(
            path.display().to_string(),
            EpisodeErrorKind::Io {
                action: "cannot read the file",
                error,
            },
        )
    })
}

/// Read an episode file.
pub fn read_npz_file(path: &Path) -> Result<Episode, EpisodeError> {
    let bytes = read_file_bytes(path)?;
    read_npz_bytes(&path.display().to_string(), &bytes)
}

fn take<'a>(entries: &mut Vec<NpzEntry<'a>>, key: &str) -> Option<Cow<'a, [u8]>> {
    let i = entries.iter().position(|(k, _)| k == key)?;
    Some(entries.remove(i).1)
}

fn parse_key(key: &str, raw: &[u8]) -> Result<NpyArray, EpisodeErrorKind> {
    parse_npy(raw).map_err(|m| bad(key, m))
}

/// `labels`, `foreground` and `cue_*`: layers by definition, so a wrong shape is an error rather
/// than an opaque extra entry.
fn is_known_layer(key: &str) -> bool {
    key == "labels" || key == "foreground" || key.starts_with("cue_")
}

fn decode_episode(bytes: &[u8]) -> Result<Episode, EpisodeErrorKind> {
    let mut entries = read_npz_entries(bytes)?;
    let points_raw = take(&mut entries, "points").ok_or(EpisodeErrorKind::MissingKey("points"))?;
    let ee_raw = take(&mut entries, "ee_pose").ok_or(EpisodeErrorKind::MissingKey("ee_pose"))?;
    let gripper_raw =
        take(&mut entries, "gripper").ok_or(EpisodeErrorKind::MissingKey("gripper"))?;
    let (t, n, points) = decode_points(&points_raw)?;
    drop(points_raw);
    if t == 0 {
        return Err(EpisodeErrorKind::Empty("the episode has no frames (T = 0)"));
    }
    if n == 0 {
        return Err(EpisodeErrorKind::Empty(
            "point clouds are empty (N = 0 points per frame)",
        ));
    }
    let ee_pose = decode_ee_pose(&parse_key("ee_pose", &ee_raw)?, t)?;
    let gripper_array = parse_key("gripper", &gripper_raw)?;
    let gripper_precision = if matches!(gripper_array.data, ArrayData::F64(_)) {
        FloatPrecision::F64
    } else {
        FloatPrecision::F32
    };
    let gripper = decode_series("gripper", &gripper_array, t)?;
    let colors = take(&mut entries, "colors")
        .map(|raw| decode_colors(&raw, t, n))
        .transpose()?;
    let timestamps_s = take(&mut entries, "timestamps")
        .map(|raw| decode_series("timestamps", &parse_key("timestamps", &raw)?, t))
        .transpose()?;
    let instruction = take(&mut entries, "instruction")
        .map(|raw| {
            let array = parse_key("instruction", &raw)?;
            array.as_text().ok_or_else(|| {
                bad(
                    "instruction",
                    format!(
                        "expected a 0-d string, found dtype {} shape {:?}",
                        array.data.descr(),
                        array.shape
                    ),
                )
            })
        })
        .transpose()?;
    let camera_intrinsics = take(&mut entries, "camera_intrinsics")
        .map(|raw| {
            decode_matrix::<3>("camera_intrinsics", &parse_key("camera_intrinsics", &raw)?)
                .map(|v| Matrix3::from_row_slice(&v))
        })
        .transpose()?;
    let camera_extrinsics = take(&mut entries, "camera_extrinsics")
        .map(|raw| {
            decode_matrix::<4>("camera_extrinsics", &parse_key("camera_extrinsics", &raw)?)
                .map(|v| Matrix4::from_row_slice(&v))
        })
        .transpose()?;
    let mut layers = Vec::new();
    let mut extras = Vec::new();
    for (key, raw) in entries {
        if is_known_layer(&key) {
            // Keys the pipeline defines as layers must have a layer's shape.
            let array = parse_key(&key, &raw)?;
            if array.shape.first().is_some_and(|&f| f != t) {
                return Err(EpisodeErrorKind::FrameCountMismatch {
                    key,
                    found: array.shape[0],
                    expected: t,
                });
            }
            layers.push(Layer { name: key, array });
            continue;
        }
        match parse_npy(&raw) {
            Ok(array)
                if array.data.is_numeric()
                    && !RESERVED_KEYS.contains(&key.as_str())
                    && (array.shape == [t, n] || array.shape == [t]) =>
            {
                layers.push(Layer { name: key, array });
            }
            _ => extras.push((key, raw.into_owned())),
        }
    }
    Episode::new(EpisodeParts {
        points_per_frame: n,
        points,
        colors,
        ee_pose,
        gripper,
        gripper_precision,
        timestamps_s,
        instruction,
        camera_intrinsics,
        camera_extrinsics,
        layers,
        extras,
    })
}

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
    let method = match compression {
        Compression::Stored => CompressionMethod::Stored,
        Compression::Deflated => CompressionMethod::Deflated,
    };
    let zip_error = |e: zip::result::ZipError| EpisodeErrorKind::Archive(e.to_string());
    let mut zip = ZipWriter::new(Cursor::new(Vec::new()));
    let mut buffer = Vec::new();
    let put = |zip: &mut ZipWriter<Cursor<Vec<u8>>>,
               key: &str,
               data: &[u8]|
     -> Result<(), EpisodeErrorKind> {
        let options = SimpleFileOptions::default()
            .compression_method(method)
            .large_file(data.len() as u64 >= u64::from(u32::MAX));
        zip.start_file(format!("{key}.npy"), options)
            .map_err(zip_error)?;
        zip.write_all(data).map_err(|error| EpisodeErrorKind::Io {
            action: "cannot write an archive entry",
            error,
        })
    };
    for (key, array) in episode_arrays(episode) {
        buffer.clear();
        write_npy(&array, &mut buffer);
        put(&mut zip, &key, &buffer)?;
    }
    for (key, raw) in episode.extras() {
        put(&mut zip, key, raw)?;
    }
    Ok(zip.finish().map_err(zip_error)?.into_inner())
}

static TEMP_COUNTER: AtomicU64 = AtomicU64::new(0);

/// Write `bytes` to `path` atomically: a temporary file in the same directory, synced, then
/// renamed over the target.
pub fn write_file_atomic(path: &Path, bytes: &[u8]) -> Result<(), EpisodeError> {
    let name = path.display().to_string();
    let io = |action: &'static str| {
        let name = name.clone();
        move |error| EpisodeError::new(name, EpisodeErrorKind::Io { action, error })
    };
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let file_name = path
        .file_name()
        .map_or_else(|| "episode".into(), |f| f.to_string_lossy().into_owned());
    // No process ids in the browser (where files are not written anyway).
    #[cfg(target_arch = "wasm32")]
    let pid = 0;
    #[cfg(not(target_arch = "wasm32"))]
    let pid = std::process::id();
    let temp = dir.join(format!(
        ".{file_name}.tmp-{pid}-{}",
        TEMP_COUNTER.fetch_add(1, Ordering::Relaxed)
    ));
    let result = (|| {
        {
            let mut file =
                std::fs::File::create(&temp).map_err(io("cannot create a temporary file"))?;
            file.write_all(bytes).map_err(io("cannot write"))?;
            file.sync_all().map_err(io("cannot sync"))?;
        }
        std::fs::rename(&temp, path).map_err(io("cannot rename the temporary file into place"))
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&temp);
    }
    result
}

/// Write an episode to `path` atomically.
pub fn write_npz_file(
    path: &Path,
    episode: &Episode,
    compression: Compression,
) -> Result<(), EpisodeError> {
    let bytes = write_npz_bytes(episode, compression)
        .map_err(|kind| EpisodeError::new(path.display().to_string(), kind))?;
    write_file_atomic(path, &bytes)
}

/// Refuse to write `target` when it is the same file as `source` (the demonstration read).
pub fn check_not_source(source: &Path, target: &Path) -> Result<(), EpisodeError> {
    let same = match (std::fs::canonicalize(source), std::fs::canonicalize(target)) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    };
    if same {
        return Err(EpisodeError::new(
            target.display().to_string(),
            EpisodeErrorKind::WouldOverwriteSource(source.display().to_string()),
        ));
    }
    Ok(())
}
