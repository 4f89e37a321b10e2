//! robomimic and LIBERO HDF5 datasets (read with `hdf5-pure`, pure Rust): a group `data` with
//! one group per demonstration, `demo_0`, `demo_1`, … (taken in the order of their numbers), each
//! holding `actions` (T, A), `states` (T, S) and `obs/…`; `data`'s attributes `env_args`
//! (robomimic) and `problem_info` (LIBERO) are JSON strings.
//!
//! The end-effector pose comes from the observation keys the two formats name: robomimic's
//! `obs/robot0_eef_pos` (T, 3) and `obs/robot0_eef_quat` (T, 4, x y z w), or LIBERO's
//! `obs/ee_pos` (T, 3) and `obs/ee_ori` (T, 3, a rotation vector), all in robosuite's world
//! frame. The gripper is the last column of the 7-D OSC action, −1 open … +1 closed, mapped to
//! 0 … 1, unless `--action-layout` says otherwise; a dataset whose actions are not 7-D needs it.
//! The rate is `env_args.env_kwargs.control_freq` when given, else 20 Hz; LIBERO's
//! `problem_info.language_instruction` becomes the instruction. `actions` and `states` stay in
//! the episode as entries of those names.
//!
//! Neither format stores camera parameters, so the episodes are trajectory-only (no points;
//! `docs/episode-format.md`) unless the user gives the camera of a depth observation
//! ([`super::depth_cloud`]: `obs/<camera>_depth`, coloured by `obs/<camera>_image` or
//! `_rgb`); LIBERO's images are stored upside down and flipped, robomimic's are taken as
//! stored unless the camera says otherwise. Each frame keeps the fewest valid pixels any frame
//! has, picked evenly (N is fixed).

use hdf5_pure::{AttrValue, File, Group};
use nalgebra::Matrix4;
use serde_json::Value;

use super::bad;
use super::depth_cloud::{CameraSpec, even_subsets};
use super::state_layout::StateLayout;
use super::{ImportOptions, Imported};
use crate::episode::npy::{ArrayData, NpyArray, write_npy};
use crate::episode::{Episode, EpisodeParts};
use crate::error::{EpisodeError, EpisodeErrorKind};

/// A robomimic / LIBERO file, opened.
pub struct RobomimicFile {
    data: Group,
    demos: Vec<String>,
    control_freq_hz: Option<f64>,
    instruction: Option<String>,
}

fn attr_text(value: &AttrValue) -> Option<&str> {
    match value {
        AttrValue::String(s)
        | AttrValue::AsciiString(s)
        | AttrValue::VarLenString(s)
        | AttrValue::VarLenAsciiString(s) => Some(s),
        AttrValue::StringSized { value, .. } | AttrValue::AsciiStringSized { value, .. } => {
            Some(value)
        }
        _ => None,
    }
}

impl RobomimicFile {
    /// Open the file in `bytes` and list its demonstrations.
    pub fn open(bytes: Vec<u8>) -> Result<Self, EpisodeErrorKind> {
        let file = File::from_bytes(bytes)
            .map_err(|e| EpisodeErrorKind::Archive(format!("not a readable HDF5 file: {e}")))?;
        let data = file.group("data").map_err(|e| {
            bad(
                "data",
                format!("missing: not a robomimic/LIBERO file (no group `data`: {e})"),
            )
        })?;
        let mut demos: Vec<(u64, String)> = data
            .groups()
            .map_err(|e| bad("data", e.to_string()))?
            .into_iter()
            .filter_map(|name| {
                let number = name.strip_prefix("demo_")?.parse().ok()?;
                Some((number, name))
            })
            .collect();
        demos.sort();
        if demos.is_empty() {
            return Err(bad("data", "holds no `demo_K` group"));
        }
        let attrs = data.attrs().unwrap_or_default();
        let json = |key: &str| -> Result<Option<Value>, EpisodeErrorKind> {
            attrs
                .get(key)
                .and_then(attr_text)
                .map(|text| {
                    serde_json::from_str(text)
                        .map_err(|e| bad(&format!("data.attrs[{key}]"), format!("not JSON: {e}")))
                })
                .transpose()
        };
        let control_freq_hz = json("env_args")?
            .and_then(|v| {
                v.pointer("/env_kwargs/control_freq")
                    .and_then(Value::as_f64)
            })
            .filter(|f| *f > 0.0 && f.is_finite());
        let instruction = json("problem_info")?.and_then(|v| {
            v.get("language_instruction")
                .and_then(Value::as_str)
                .map(str::to_owned)
        });
        Ok(Self {
            data,
            demos: demos.into_iter().map(|(_, name)| name).collect(),
            control_freq_hz,
            instruction,
        })
    }

    /// The number of demonstrations.
    #[must_use]
    pub fn episodes(&self) -> usize {
        self.demos.len()
    }

    /// The name of demonstration `k` (`demo_3`).
    #[must_use]
    pub fn demo_name(&self, k: usize) -> Option<&str> {
        self.demos.get(k).map(String::as_str)
    }

    /// Demonstration `k` as a trajectory-only [`Episode`].
    pub fn episode(&self, k: usize, options: &ImportOptions) -> Result<Episode, EpisodeErrorKind> {
        let Some(name) = self.demos.get(k) else {
            return Err(bad(
                "data",
                format!(
                    "episode {k} does not exist: the file has {} (0..={})",
                    self.demos.len(),
                    self.demos.len().saturating_sub(1)
                ),
            ));
        };
        let demo = self
            .data
            .group(name)
            .map_err(|e| bad(&format!("data/{name}"), e.to_string()))?;
        let key = |path: &str| format!("data/{name}/{path}");
        let ee_pose = poses(&demo, &key)?;
        let frames = ee_pose.len();
        let libero = demo.dataset("obs/ee_pos").is_ok();
        let (points_per_frame, points, colors) = match &options.camera {
            Some(camera) => clouds(&demo, &key, frames, camera, libero)?,
            None => (0, Vec::new(), None),
        };
        let gripper = gripper(&demo, &key, frames, options)?;
        #[allow(clippy::cast_precision_loss)]
        let timestamps_s = self
            .control_freq_hz
            .map(|hz| (0..frames).map(|t| t as f64 / hz).collect());
        let mut extras = Vec::new();
        for path in ["actions", "states"] {
            if let Some(Rows { shape, values }) = float_rows(&demo, path, &key(path))? {
                let mut bytes = Vec::new();
                write_npy(
                    &NpyArray {
                        shape,
                        data: ArrayData::F64(values),
                    },
                    &mut bytes,
                );
                extras.push((path.to_owned(), bytes));
            }
        }
        Episode::new(EpisodeParts {
            points_per_frame,
            points,
            colors,
            camera_intrinsics: options.camera.as_ref().map(|c| c.intrinsics),
            camera_extrinsics: options.camera.as_ref().map(|c| c.world_from_camera),
            ee_pose,
            gripper,
            timestamps_s,
            instruction: self.instruction.clone(),
            extras,
            ..EpisodeParts::default()
        })
    }
}

/// A float dataset: its shape and values (C order).
struct Rows {
    shape: Vec<usize>,
    values: Vec<f64>,
}

impl Rows {
    /// The row count, checked to be (T, `width`) with T ≥ 1.
    fn frames(&self, key: &str, width: usize) -> Result<usize, EpisodeErrorKind> {
        if self.shape.len() == 2 && self.shape[1] == width && self.shape[0] > 0 {
            Ok(self.shape[0])
        } else {
            Err(bad(
                key,
                format!(
                    "expected shape (T, {width}) with T >= 1, found {:?}",
                    self.shape
                ),
            ))
        }
    }
}

/// The float dataset `path` of a demo, `None` when it is absent; `key` names it in errors.
fn float_rows(demo: &Group, path: &str, key: &str) -> Result<Option<Rows>, EpisodeErrorKind> {
    let Ok(dataset) = demo.dataset(path) else {
        return Ok(None);
    };
    let shape: Vec<usize> = dataset
        .shape()
        .map_err(|e| bad(key, e.to_string()))?
        .into_iter()
        .map(|d| usize::try_from(d).unwrap_or(usize::MAX))
        .collect();
    let values = dataset.read_f64().map_err(|e| bad(key, e.to_string()))?;
    if let Some(i) = values.iter().position(|v| !v.is_finite()) {
        return Err(EpisodeErrorKind::NonFinite {
            key: key.into(),
            frame: i / shape.get(1).copied().unwrap_or(1).max(1),
            value: values[i],
        });
    }
    Ok(Some(Rows { shape, values }))
}

type Cloud = (usize, Vec<[f32; 3]>, Option<Vec<[u8; 3]>>);

/// The clouds of `camera`'s depth images (and colours of its RGB images) for `frames` frames.
fn clouds(
    demo: &Group,
    key: &dyn Fn(&str) -> String,
    frames: usize,
    camera: &CameraSpec,
    libero: bool,
) -> Result<Cloud, EpisodeErrorKind> {
    let depth_path = format!("obs/{}_depth", camera.name);
    let depth = float_rows(demo, &depth_path, &key(&depth_path))?.ok_or_else(|| {
        bad(
            &key(&depth_path),
            "missing: the camera given has no depth images in this demo",
        )
    })?;
    let shape = &depth.shape;
    let plain = shape.len() == 3 || (shape.len() == 4 && shape[3] == 1);
    if !plain || shape[0] != frames {
        return Err(bad(
            &key(&depth_path),
            format!("expected shape ({frames}, H, W) or ({frames}, H, W, 1), found {shape:?}"),
        ));
    }
    let (height, width) = (shape[1], shape[2]);
    let pixels = height * width;
    let image = ["image", "rgb"].iter().find_map(|suffix| {
        let path = format!("obs/{}_{suffix}", camera.name);
        let dataset = demo.dataset(&path).ok()?;
        let fits = dataset.shape().ok()?
            == [frames, height, width, 3].map(|d| u64::try_from(d).unwrap_or(u64::MAX));
        fits.then(|| dataset.read_u8().ok()).flatten()
    });
    let flip = camera.flip_vertical.unwrap_or(libero);
    let per_frame: Vec<_> = (0..frames)
        .map(|t| {
            camera.back_project(
                &depth.values[t * pixels..(t + 1) * pixels],
                image
                    .as_ref()
                    .map(|rgb| &rgb[t * pixels * 3..(t + 1) * pixels * 3]),
                (height, width),
                flip,
            )
        })
        .collect();
    let keep = per_frame.iter().map(|(p, _)| p.len()).min().unwrap_or(0);
    if keep == 0 {
        let t = per_frame
            .iter()
            .position(|(p, _)| p.is_empty())
            .unwrap_or(0);
        return Err(bad(
            &key(&depth_path),
            format!("frame {t} has no pixel with a depth inside the camera's range"),
        ));
    }
    let (points, colors) = even_subsets(per_frame, keep);
    Ok((keep, points, image.is_some().then_some(colors)))
}

/// `world_from_ee` per frame from robomimic's or LIBERO's observation keys.
fn poses(
    demo: &Group,
    key: &dyn Fn(&str) -> String,
) -> Result<Vec<Matrix4<f64>>, EpisodeErrorKind> {
    let read = |path: &str| float_rows(demo, path, &key(path));
    let (position, rotation, layout, rotation_path) = if let Some(position) =
        read("obs/robot0_eef_pos")?
    {
        let path = "obs/robot0_eef_quat";
        let quat = read(path)?
            .ok_or_else(|| bad(&key(path), "missing (robomimic's orientation, x y z w)"))?;
        (position, quat, "pos3,quat_xyzw4", path)
    } else if let Some(position) = read("obs/ee_pos")? {
        let path = "obs/ee_ori";
        let ori = read(path)?.ok_or_else(|| {
            bad(
                &key(path),
                "missing (LIBERO's orientation, a rotation vector)",
            )
        })?;
        (position, ori, "pos3,axis_angle3", path)
    } else {
        return Err(bad(
            &key("obs"),
            "no end-effector pose: neither robomimic's `robot0_eef_pos`/`robot0_eef_quat` nor LIBERO's `ee_pos`/`ee_ori`",
        ));
    };
    let position_path = if layout.contains("quat") {
        "obs/robot0_eef_pos"
    } else {
        "obs/ee_pos"
    };
    let frames = position.frames(&key(position_path), 3)?;
    let width = if layout.contains("quat") { 4 } else { 3 };
    let rotation_frames = rotation.frames(&key(rotation_path), width)?;
    if rotation_frames != frames {
        return Err(EpisodeErrorKind::FrameCountMismatch {
            key: key(rotation_path),
            found: rotation_frames,
            expected: frames,
        });
    }
    let pose_layout: StateLayout = layout
        .parse()
        .map_err(|e: super::LayoutError| bad(&key("obs"), e.to_string()))?;
    (0..frames)
        .map(|t| {
            let mut row = position.values[t * 3..t * 3 + 3].to_vec();
            row.extend_from_slice(&rotation.values[t * width..(t + 1) * width]);
            match pose_layout.world_from_ee(&row) {
                Some(Ok(pose)) => Ok(pose),
                Some(Err(message)) => Err(EpisodeErrorKind::BadPose { frame: t, message }),
                None => Err(bad(&key("obs"), "no position")),
            }
        })
        .collect()
}

/// The gripper per frame from `actions` through the declared (or robosuite's OSC) layout.
fn gripper(
    demo: &Group,
    key: &dyn Fn(&str) -> String,
    frames: usize,
    options: &ImportOptions,
) -> Result<Vec<f64>, EpisodeErrorKind> {
    let actions_key = key("actions");
    let actions = float_rows(demo, "actions", &actions_key)?.ok_or_else(|| {
        bad(
            &actions_key,
            "missing (the gripper command is its last column)",
        )
    })?;
    if actions.shape.len() != 2 || actions.shape[0] != frames {
        return Err(bad(
            &actions_key,
            format!("expected shape ({frames}, A), found {:?}", actions.shape),
        ));
    }
    let columns = actions.shape[1];
    let layout = match &options.action_layout {
        Some(layout) => layout.clone(),
        None if columns == 7 => "skip6,gripper_pm1"
            .parse::<StateLayout>()
            .map_err(|e| bad(&actions_key, e.to_string()))?,
        None => {
            return Err(bad(
                &actions_key,
                format!(
                    "{columns} columns, not robosuite's 7-D OSC action: declare where the gripper is with --action-layout (e.g. skip{},gripper_pm1)",
                    columns.saturating_sub(1)
                ),
            ));
        }
    };
    layout
        .check_fits(columns)
        .map_err(|e| bad(&actions_key, e.to_string()))?;
    if !layout.has_gripper() {
        return Err(bad(
            &actions_key,
            format!("layout `{layout}` declares no gripper (gripper1 or gripper_pm1)"),
        ));
    }
    Ok(actions
        .values
        .chunks_exact(columns)
        .filter_map(|row| layout.gripper(row))
        .collect())
}

/// The episodes of the HDF5 file `bytes` as `options` say.
pub(super) fn read(
    name: &str,
    bytes: Vec<u8>,
    options: &ImportOptions,
) -> Result<Vec<Imported>, EpisodeError> {
    let file = RobomimicFile::open(bytes).map_err(|kind| EpisodeError::new(name, kind))?;
    super::each_episode(file.episodes(), options, |index| {
        let demo = file.demo_name(index).unwrap_or("?");
        file.episode(index, options)
            .map_err(|kind| EpisodeError::new(format!("{name}, episode {index} ({demo})"), kind))
    })
}
