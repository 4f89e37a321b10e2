//! Encoding an episode as NPZ bytes: the episode's arrays in file order (the required keys,
//! the optional ones it has, its layers) as little-endian C-order `.npy` entries, then the
//! entries it kept verbatim, byte-identical to what numpy writes for the same arrays.

use super::Compression;
use super::archive::NpzWriter;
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
