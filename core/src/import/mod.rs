//! Importers: demonstrations in the formats the field already uses, read into [`Episode`]s.
//!
//! [`Format::of_bytes`] tells a file's format by its content, never its name (a directory with
//! a `.zgroup` is a zarr group):
//! our NPZ (a zip of `.npy`), a DP3 / `DemoGen` zarr v2 replay buffer ([`dp3`]; a directory, or
//! a zip of one), a robomimic or LIBERO HDF5 file ([`robomimic`]; trajectory-only episodes), and
//! a `LeRobot` v3 dataset ([`lerobot`]; a directory with `meta/info.json`, or a zip of one;
//! trajectory-only).
//! A dataset holds many episodes; [`read_episodes`] reads one (`episode`) or all.
//!
//! Datasets store the robot's state, not always a pose: the end-effector pose and the gripper
//! come from declared row layouts ([`state_layout`]) of the state and action arrays, and a
//! dataset whose layout is not declared or does not fit its rows is an error.

pub mod blosc;
pub mod depth_cloud;
pub mod dp3;
pub mod lerobot;
pub mod robomimic;
pub mod state_layout;
pub mod store;
pub mod zarr;

use std::path::Path;

use nalgebra::Matrix4;

use crate::episode::hand::HandOptions;
use crate::episode::npz::decode_episode_with;
use crate::episode::{Episode, npy::NpyArray};
use crate::error::{EpisodeError, EpisodeErrorKind};
use crate::fs::read_bytes;
pub use state_layout::{LayoutError, StateLayout};
use store::KeyStore;
use zarr::{ZARR_MARKERS, dir_is_zarr, zip_names_are_zarr};

/// The error of a dataset array (`data/state`, `data/demo_3/actions`, ...) that is missing,
/// malformed or does not fit: the importers' one constructor of it.
fn bad(key: &str, message: impl Into<String>) -> EpisodeErrorKind {
    EpisodeErrorKind::BadArray {
        key: key.into(),
        message: message.into(),
    }
}

/// How datasets are read into episodes.
#[derive(Debug, Clone, Default)]
pub struct ImportOptions {
    /// Only this episode of a dataset (0-based); `None` reads all.
    pub episode: Option<usize>,
    /// The layout of the state rows (pose, and maybe the gripper).
    pub state_layout: Option<StateLayout>,
    /// The layout of the action rows (the gripper, when the state has none).
    pub action_layout: Option<StateLayout>,
    /// How a hand demonstration in our NPZ becomes a gripper.
    pub hand: HandOptions,
    /// The camera of a dataset's depth images (robomimic / LIBERO), to make clouds from them;
    /// without one such datasets give trajectory-only episodes.
    pub camera: Option<depth_cloud::CameraSpec>,
}

/// The formats told apart by content.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// The UMR episode NPZ.
    Npz,
    /// A DP3 / `DemoGen` zarr v2 replay buffer (directory or zip).
    Dp3Zarr,
    /// robomimic / LIBERO HDF5.
    Hdf5,
    /// A `LeRobot` v3 dataset (a directory with `meta/info.json`, or a zip of one).
    LeRobot,
    /// A lone Parquet file: recognised, to say that the dataset's directory is what opens.
    Parquet,
}

const ZIP_MAGIC: &[u8] = b"PK\x03\x04";
const EMPTY_ZIP_MAGIC: &[u8] = b"PK\x05\x06";
const HDF5_MAGIC: &[u8] = b"\x89HDF\r\n\x1a\n";
const PARQUET_MAGIC: &[u8] = b"PAR1";

impl Format {
    /// The format of `bytes` (a file's contents).
    pub fn of_bytes(bytes: &[u8]) -> Result<Self, EpisodeErrorKind> {
        if bytes.starts_with(HDF5_MAGIC) {
            return Ok(Self::Hdf5);
        }
        if bytes.starts_with(PARQUET_MAGIC) {
            return Ok(Self::Parquet);
        }
        if bytes.starts_with(ZIP_MAGIC) || bytes.starts_with(EMPTY_ZIP_MAGIC) {
            let names = zip_entry_names(bytes)?;
            return Ok(
                if names
                    .iter()
                    .any(|n| n == lerobot::INFO || n.ends_with(&format!("/{}", lerobot::INFO)))
                {
                    Self::LeRobot
                } else if zip_names_are_zarr(names.iter().map(String::as_str)) {
                    Self::Dp3Zarr
                } else {
                    Self::Npz
                },
            );
        }
        Err(EpisodeErrorKind::Format(
            "not a format UMR Studio reads: expected an episode NPZ, a DP3 zarr or LeRobot v3 dataset (a directory, or a zip of one), or robomimic/LIBERO HDF5".into(),
        ))
    }

    /// What it is called in messages.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Npz => "UMR episode NPZ",
            Self::Dp3Zarr => "DP3 zarr",
            Self::Hdf5 => "robomimic/LIBERO HDF5",
            Self::LeRobot => "LeRobot v3",
            Self::Parquet => "Parquet",
        }
    }
}

fn zip_entry_names(bytes: &[u8]) -> Result<Vec<String>, EpisodeErrorKind> {
    let archive = zip::ZipArchive::new(std::io::Cursor::new(bytes))
        .map_err(|e| EpisodeErrorKind::Archive(e.to_string()))?;
    archive
        .file_names()
        .map(|n| {
            n.map(std::borrow::Cow::into_owned)
                .map_err(|e| EpisodeErrorKind::Archive(e.to_string()))
        })
        .collect()
}

/// One imported episode, named for messages and outputs.
#[derive(Debug)]
pub struct Imported {
    /// The episode's index in its dataset (0 for a single-episode file).
    pub index: usize,
    /// The number of episodes in the dataset.
    pub of: usize,
    /// The episode.
    pub episode: Episode,
}

/// Whether the directory `path` is one dataset (a zarr v2 group or a `LeRobot` dataset) rather
/// than a folder of files: a batch run takes it as one input and does not look inside.
#[must_use]
pub fn dir_is_dataset(path: &Path) -> bool {
    path.join(lerobot::INFO).is_file() || dir_is_zarr(path)
}

/// The episodes of the file or directory at `path`, as `options` say.
pub fn read_episodes(path: &Path, options: &ImportOptions) -> Result<Vec<Imported>, EpisodeError> {
    let name = path.display().to_string();
    if path.is_dir() {
        let store = KeyStore::Dir(path.to_path_buf());
        if store.contains(lerobot::INFO) {
            return lerobot::read(&name, &store, options);
        }
        if !dir_is_zarr(path) {
            return Err(EpisodeError::new(
                name,
                EpisodeErrorKind::Format(
                    "a directory that is neither a zarr v2 group (no `.zgroup`) nor a LeRobot dataset (no `meta/info.json`)".into(),
                ),
            ));
        }
        return read_dp3(&name, store, options);
    }
    let bytes = read_bytes(path)?;
    if bytes.starts_with(HDF5_MAGIC) {
        // The HDF5 reader takes the bytes; no copy.
        return robomimic::read(&name, bytes, options);
    }
    read_episodes_bytes(&name, &bytes, options)
}

/// The episodes of a file's bytes (the browser's upload); `name` is used in errors.
pub fn read_episodes_bytes(
    name: &str,
    bytes: &[u8],
    options: &ImportOptions,
) -> Result<Vec<Imported>, EpisodeError> {
    let format = Format::of_bytes(bytes).map_err(|kind| EpisodeError::new(name, kind))?;
    match format {
        Format::Npz => {
            if options.episode.is_some_and(|k| k > 0) {
                return Err(EpisodeError::new(
                    name,
                    EpisodeErrorKind::Format("an episode NPZ holds one episode (0)".into()),
                ));
            }
            let episode = decode_episode_with(bytes, &options.hand)
                .map_err(|kind| EpisodeError::new(name, kind))?;
            Ok(vec![Imported {
                index: 0,
                of: 1,
                episode,
            }])
        }
        Format::Dp3Zarr => {
            let store = KeyStore::zip(bytes, &ZARR_MARKERS).map_err(|kind| EpisodeError::new(name, kind))?;
            read_dp3(name, store, options)
        }
        Format::Hdf5 => robomimic::read(name, bytes.to_vec(), options),
        Format::LeRobot => {
            let store = KeyStore::zip(bytes, &[lerobot::INFO])
                .map_err(|kind| EpisodeError::new(name, kind))?;
            lerobot::read(name, &store, options)
        }
        Format::Parquet => Err(EpisodeError::new(
            name,
            EpisodeErrorKind::Format(
                "a lone Parquet file: open the LeRobot dataset's directory (the one with meta/info.json), or a zip of it".into(),
            ),
        )),
    }
}

/// The first episode (or `options.episode`) of the file or directory at `path`: what the
/// viewer opens.
pub fn read_episode(path: &Path, options: &ImportOptions) -> Result<Episode, EpisodeError> {
    let options = ImportOptions {
        episode: Some(options.episode.unwrap_or(0)),
        ..options.clone()
    };
    read_episodes(path, &options).map(|mut all| all.remove(0).episode)
}

fn read_dp3(
    name: &str,
    store: KeyStore<'_>,
    options: &ImportOptions,
) -> Result<Vec<Imported>, EpisodeError> {
    let buffer = dp3::Dp3Buffer::open(store).map_err(|kind| EpisodeError::new(name, kind))?;
    each_episode(buffer.episodes(), options, |index| {
        buffer
            .episode(index, options)
            .map_err(|kind| EpisodeError::new(format!("{name}, episode {index}"), kind))
    })
}

/// The episodes `options.episode` asks for (one, or all `of`), each read by `read`.
pub(crate) fn each_episode(
    of: usize,
    options: &ImportOptions,
    read: impl Fn(usize) -> Result<Episode, EpisodeError>,
) -> Result<Vec<Imported>, EpisodeError> {
    let indices: Vec<usize> = match options.episode {
        Some(k) => vec![k],
        None => (0..of).collect(),
    };
    indices
        .into_iter()
        .map(|index| read(index).map(|episode| Imported { index, of, episode }))
        .collect()
}

/// `world_from_ee` and the gripper of `frames` frames from the state and action arrays
/// (`(key, rows)`), through the declared layouts: the pose from the state layout, the gripper
/// from whichever layout declares one.
pub(crate) fn poses_and_gripper(
    frames: usize,
    state: (&str, Option<&NpyArray>),
    action: (&str, Option<&NpyArray>),
    options: &ImportOptions,
) -> Result<(Vec<Matrix4<f64>>, Vec<f64>), EpisodeErrorKind> {
    let Some(state_layout) = &options.state_layout else {
        let columns = state
            .1
            .map_or("no state".to_owned(), |a| format!("{:?}", a.shape));
        return Err(bad(
            state.0,
            format!(
                "the state's layout is not declared (rows {columns}); give --state-layout, e.g. pos3,quat_xyzw4,gripper1 (see docs/importers.md)"
            ),
        ));
    };
    if !state_layout.has_pose() {
        return Err(bad(
            state.0,
            format!("layout `{state_layout}` declares no end-effector position (`pos3`)"),
        ));
    }
    let checked = |(key, array): (&str, Option<&NpyArray>),
                   layout: &StateLayout|
     -> Result<Vec<f64>, EpisodeErrorKind> {
        let array =
            array.ok_or_else(|| bad(key, format!("missing, but layout `{layout}` reads it")))?;
        let (columns, values) = dp3::rows_f64(key, array)?;
        layout
            .check_fits(columns)
            .map_err(|e| bad(key, e.to_string()))?;
        if let Some(i) = values.iter().position(|v| !v.is_finite()) {
            return Err(EpisodeErrorKind::NonFinite {
                key: key.into(),
                frame: i / columns.max(1),
                value: values[i],
            });
        }
        Ok(values)
    };
    let state_rows = checked(state, state_layout)?;
    let width = state_layout.width();
    let mut poses = Vec::with_capacity(frames);
    for (frame, row) in state_rows.chunks_exact(width).enumerate() {
        match state_layout.world_from_ee(row) {
            Some(Ok(pose)) => poses.push(pose),
            Some(Err(message)) => return Err(EpisodeErrorKind::BadPose { frame, message }),
            None => {
                return Err(bad(
                    state.0,
                    format!("layout `{state_layout}` declares no position"),
                ));
            }
        }
    }
    let gripper = match (state_layout.has_gripper(), &options.action_layout) {
        (true, Some(action_layout)) if action_layout.has_gripper() => {
            return Err(bad(
                action.0,
                format!(
                    "both layouts declare a gripper (`{state_layout}` and `{action_layout}`); declare it once"
                ),
            ));
        }
        (true, _) => state_rows
            .chunks_exact(width)
            .filter_map(|row| state_layout.gripper(row))
            .collect(),
        (false, Some(action_layout)) if action_layout.has_gripper() => {
            let rows = checked(action, action_layout)?;
            rows.chunks_exact(action_layout.width())
                .filter_map(|row| action_layout.gripper(row))
                .collect()
        }
        (false, _) => {
            return Err(bad(
                state.0,
                format!(
                    "no gripper: layout `{state_layout}` declares none; add gripper1 or gripper_pm1 to --state-layout, or give --action-layout (e.g. skip6,gripper_pm1)"
                ),
            ));
        }
    };
    Ok((poses, gripper))
}
