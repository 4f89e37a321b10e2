//! Decoding an episode from the arrays of an NPZ archive: the required keys (`points`,
//! `ee_pose` as (T, 4, 4) matrices or (T, 7) `[x, y, z, qx, qy, qz, qw]`, `gripper`), the optional
//! ones (`colors`, `timestamps`, `instruction`, the camera calibration), the layers and the
//! entries kept verbatim. Every error names the key, and the frame where there is one; the
//! model ([`Episode::new`]) then checks the invariants across keys.
//!
//! A human demonstration has `hand_keypoints` (T, 21, 3) instead of `ee_pose`: the pose, and
//! the gripper unless the file has one, come from the hand ([`crate::episode::hand`]). The
//! points labelled `hand_label` (the demonstrator's hand) are dropped, in any episode. The
//! keypoints stay in the episode as an entry kept verbatim.

use std::borrow::Cow;

use nalgebra::{Isometry3, Matrix3, Matrix4, Quaternion, Translation3, UnitQuaternion, Vector3};

use super::archive::{NpzEntry, read_npz_entries};
use crate::episode::hand::hand_points::drop_hand_points;
use crate::episode::hand::{
    HAND_KEYPOINTS, HAND_KEYPOINTS_KEY, HAND_LABEL_KEY, HAND_ORDER_KEY, HandOptions, HandOrder,
    virtual_gripper,
};
use crate::episode::layer_names::is_defined_layer;
use crate::episode::model::{Episode, EpisodeParts, FloatPrecision, Layer};
use crate::episode::npy::{ArrayData, NpyArray, f16_to_f32, parse_npy, split_npy};
use crate::error::EpisodeErrorKind;

/// How far a `(T, 7)` pose quaternion's norm may be from 1.
pub const QUATERNION_NORM_TOLERANCE: f64 = 1e-3;

fn bad(key: &str, message: impl Into<String>) -> EpisodeErrorKind {
    EpisodeErrorKind::BadArray {
        key: key.into(),
        message: message.into(),
    }
}

fn npy(key: &str) -> impl Fn(crate::episode::npy::NpyError) -> EpisodeErrorKind + '_ {
    move |error| EpisodeErrorKind::Npy {
        key: key.into(),
        error,
    }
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
    let (header, data) = split_npy(raw).map_err(npy("points"))?;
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
    let array = parse_npy(raw).map_err(npy("points"))?;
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
    let (header, data) = split_npy(raw).map_err(npy("colors"))?;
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
        match parse_npy(raw).map_err(npy("colors"))?.data {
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

fn take<'a>(entries: &mut Vec<NpzEntry<'a>>, key: &str) -> Option<Cow<'a, [u8]>> {
    let i = entries.iter().position(|(k, _)| k == key)?;
    Some(entries.remove(i).1)
}

fn parse_key(key: &str, raw: &[u8]) -> Result<NpyArray, EpisodeErrorKind> {
    parse_npy(raw).map_err(npy(key))
}

/// Decode an episode from NPZ bytes (errors without the file name; see
/// [`super::read_npz_bytes`]); a hand demonstration is read with the file's own hand keys.
pub fn decode_episode(bytes: &[u8]) -> Result<Episode, EpisodeErrorKind> {
    decode_episode_with(bytes, &HandOptions::default())
}

fn hand_keypoints(
    array: &NpyArray,
    t: usize,
) -> Result<Vec<[[f64; 3]; HAND_KEYPOINTS]>, EpisodeErrorKind> {
    let values = float_values(HAND_KEYPOINTS_KEY, array)?;
    match array.shape.as_slice() {
        [found, HAND_KEYPOINTS, 3] if *found != t => Err(EpisodeErrorKind::FrameCountMismatch {
            key: HAND_KEYPOINTS_KEY.into(),
            found: *found,
            expected: t,
        }),
        [_, HAND_KEYPOINTS, 3] => Ok(values
            .chunks_exact(HAND_KEYPOINTS * 3)
            .map(|frame| {
                std::array::from_fn(|j| [frame[3 * j], frame[3 * j + 1], frame[3 * j + 2]])
            })
            .collect()),
        other => Err(bad(
            HAND_KEYPOINTS_KEY,
            format!("expected shape ({t}, {HAND_KEYPOINTS}, 3), found {other:?}"),
        )),
    }
}

/// The file's own hand keys: its joint order and the hand's label.
fn file_hand_keys(
    entries: &[NpzEntry<'_>],
) -> Result<(Option<HandOrder>, Option<i64>), EpisodeErrorKind> {
    let find = |key: &str| entries.iter().find(|(k, _)| k == key).map(|(_, raw)| raw);
    let order = find(HAND_ORDER_KEY)
        .map(|raw| {
            let array = parse_key(HAND_ORDER_KEY, raw)?;
            let text = array
                .as_text()
                .ok_or_else(|| bad(HAND_ORDER_KEY, "expected a 0-d string"))?;
            text.parse::<HandOrder>()
                .map_err(|e| bad(HAND_ORDER_KEY, e))
        })
        .transpose()?;
    let label = find(HAND_LABEL_KEY)
        .map(|raw| {
            let array = parse_key(HAND_LABEL_KEY, raw)?;
            match (array.shape.as_slice(), array.data.get_f64(0)) {
                #[allow(clippy::cast_possible_truncation)]
                ([], Some(v)) if v.fract() == 0.0 && v.abs() < 2f64.powi(53) => Ok(v as i64),
                _ => Err(bad(HAND_LABEL_KEY, "expected a 0-d integer")),
            }
        })
        .transpose()?;
    Ok((order, label))
}

/// The end-effector poses and the gripper, from `ee_pose` and `gripper`, or from the hand.
struct Motion {
    ee_pose: Vec<Matrix4<f64>>,
    gripper: Vec<f64>,
    gripper_precision: FloatPrecision,
    /// The instance whose points are dropped.
    hand_label: Option<i64>,
}

fn decode_motion(
    entries: &mut Vec<NpzEntry<'_>>,
    t: usize,
    hand: &HandOptions,
) -> Result<Motion, EpisodeErrorKind> {
    let ee_raw = take(entries, "ee_pose");
    let hand_raw = match &ee_raw {
        Some(_) => None,
        None => Some(
            entries
                .iter()
                .find(|(k, _)| k == HAND_KEYPOINTS_KEY)
                .map(|(_, raw)| raw.clone())
                .ok_or(EpisodeErrorKind::MissingKey("ee_pose"))?,
        ),
    };
    let gripper_raw = take(entries, "gripper");
    let (file_order, file_label) = file_hand_keys(entries)?;
    let (ee_pose, hand_gripper, hand_label) = match (ee_raw, hand_raw) {
        (Some(_), _) if hand.order.is_some() => {
            return Err(bad(
                "ee_pose",
                "the file has its own end-effector poses; a hand joint order applies only to \
                 a hand demonstration (`hand_keypoints` without `ee_pose`)",
            ));
        }
        (Some(raw), _) => (
            decode_ee_pose(&parse_key("ee_pose", &raw)?, t)?,
            None,
            hand.hand_label.or(file_label),
        ),
        (None, Some(raw)) => {
            let frames = hand_keypoints(&parse_key(HAND_KEYPOINTS_KEY, &raw)?, t)?;
            let order = hand.order.or(file_order).unwrap_or_default();
            let gripper =
                virtual_gripper(&frames, &order.joints(), &hand.gripper).map_err(|e| {
                    EpisodeErrorKind::HandFrame {
                        frame: e.frame,
                        order: order.name(),
                        message: e.message,
                    }
                })?;
            (
                gripper.world_from_ee,
                Some(gripper.gripper),
                hand.hand_label.or(file_label),
            )
        }
        (None, None) => return Err(EpisodeErrorKind::MissingKey("ee_pose")),
    };
    let (gripper, gripper_precision) = match (gripper_raw, hand_gripper) {
        (Some(raw), _) => {
            let gripper_array = parse_key("gripper", &raw)?;
            let precision = if matches!(gripper_array.data, ArrayData::F64(_)) {
                FloatPrecision::F64
            } else {
                FloatPrecision::F32
            };
            (decode_series("gripper", &gripper_array, t)?, precision)
        }
        (None, Some(from_hand)) => (from_hand, FloatPrecision::F64),
        (None, None) => return Err(EpisodeErrorKind::MissingKey("gripper")),
    };
    Ok(Motion {
        ee_pose,
        gripper,
        gripper_precision,
        hand_label,
    })
}

/// [`decode_episode`], reading a hand demonstration as `hand` says where it names something
/// (the file's own keys elsewhere).
pub fn decode_episode_with(bytes: &[u8], hand: &HandOptions) -> Result<Episode, EpisodeErrorKind> {
    let mut entries = read_npz_entries(bytes)?;
    let points_raw = take(&mut entries, "points").ok_or(EpisodeErrorKind::MissingKey("points"))?;
    let (t, n, points) = decode_points(&points_raw)?;
    drop(points_raw);
    if t == 0 {
        return Err(EpisodeErrorKind::Empty("the episode has no frames (T = 0)"));
    }
    // N = 0: a trajectory-only episode (`points` of shape (T, 0, 3)), shown as a path.
    let Motion {
        ee_pose,
        gripper,
        gripper_precision,
        hand_label,
    } = decode_motion(&mut entries, t, hand)?;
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
        if is_defined_layer(&key) {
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
            Ok(array) if Layer::admits(&key, &array, t, n) => {
                layers.push(Layer { name: key, array });
            }
            _ => extras.push((key, raw.into_owned())),
        }
    }
    let episode = Episode::new(EpisodeParts {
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
    })?;
    match hand_label {
        Some(label) => Ok(drop_hand_points(&episode, label)?.0),
        None => Ok(episode),
    }
}
