//! `LeRobot` v3.0 datasets (Parquet, read with the `parquet` crate, pure Rust): a directory (or a
//! zip of one) with `meta/info.json` (`codebase_version`, `fps`, `features`), the frames in
//! `data/chunk-*/file-*.parquet` — several episodes per file, one row per frame with
//! `episode_index`, `frame_index`, `timestamp`, `task_index` and a list column per vector feature
//! such as `observation.state` and `action` — and the task strings in `meta/tasks.parquet`.
//!
//! Episodes are the rows of one `episode_index`, in `frame_index` order, numbered by that index.
//! The pose and the gripper come from the declared layouts of `observation.state` and `action`
//! (as for DP3: never guessed); the timestamps from `timestamp` (else `frame_index / fps`); the
//! instruction from the episode's task. Video features (camera streams in mp4) are not read, so
//! the episodes are trajectory-only; the state and action rows stay in the episode as entries
//! `state` and `action`.

use std::collections::BTreeMap;

use arrow_array::cast::AsArray;
use arrow_array::types::{Float32Type, Float64Type, Int32Type, Int64Type};
use arrow_array::{Array, ArrayRef, RecordBatch};
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use serde_json::Value;

use super::bad;
use super::store::KeyStore;
use super::{ImportOptions, Imported};
use crate::episode::npy::{ArrayData, NpyArray, write_npy};
use crate::episode::{Episode, EpisodeParts};
use crate::error::{EpisodeError, EpisodeErrorKind};

/// The file that marks a `LeRobot` dataset's root.
pub const INFO: &str = "meta/info.json";
/// The state column.
pub const STATE: &str = "observation.state";
/// The action column.
pub const ACTION: &str = "action";

/// One frame: `frame_index`, timestamp, task, state row, action row.
type FrameRow = (i64, Option<f64>, Option<i64>, Vec<f64>, Vec<f64>);

/// One episode's rows, gathered from the data files.
#[derive(Debug, Default)]
struct EpisodeRows {
    frames: Vec<FrameRow>,
}

/// A `LeRobot` dataset, read: its episodes' rows, rate, tasks and video features.
#[derive(Debug)]
pub struct LeRobotDataset {
    fps: f64,
    tasks: BTreeMap<i64, String>,
    episodes: BTreeMap<i64, EpisodeRows>,
    state_width: usize,
    action_width: usize,
    videos: Vec<String>,
}

/// The record batches of a Parquet file. The arrow decoder can panic on corrupt data (an
/// out-of-range bitmap, say) instead of returning an error; natively that panic is caught here
/// and becomes the file's error. (In the browser, whose build aborts on panic, it cannot be.)
fn batches(key: &str, bytes: Vec<u8>) -> Result<Vec<RecordBatch>, EpisodeErrorKind> {
    std::panic::catch_unwind(|| decode_batches(key, bytes))
        .unwrap_or_else(|_| Err(bad(key, "corrupt Parquet data: the decoder gave up on it")))
}

fn decode_batches(key: &str, bytes: Vec<u8>) -> Result<Vec<RecordBatch>, EpisodeErrorKind> {
    let unreadable =
        |e: parquet::errors::ParquetError| bad(key, format!("not a readable Parquet file: {e}"));
    let builder =
        ParquetRecordBatchReaderBuilder::try_new(bytes::Bytes::from(bytes)).map_err(unreadable)?;
    let reader = builder.build().map_err(unreadable)?;
    reader
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| bad(key, format!("cannot decode: {e}")))
}

/// The `i`-th value of an integer column.
fn int_at(column: &ArrayRef, i: usize) -> Option<i64> {
    if column.is_null(i) {
        return None;
    }
    column
        .as_primitive_opt::<Int64Type>()
        .map(|a| a.value(i))
        .or_else(|| {
            column
                .as_primitive_opt::<Int32Type>()
                .map(|a| i64::from(a.value(i)))
        })
}

/// The `i`-th value of a float column.
fn float_at(column: &ArrayRef, i: usize) -> Option<f64> {
    if column.is_null(i) {
        return None;
    }
    column
        .as_primitive_opt::<Float32Type>()
        .map(|a| f64::from(a.value(i)))
        .or_else(|| column.as_primitive_opt::<Float64Type>().map(|a| a.value(i)))
}

/// The floats of a list value (list, large list or fixed-size list of float32/float64).
fn list_at(column: &ArrayRef, i: usize) -> Option<Vec<f64>> {
    if column.is_null(i) {
        return None;
    }
    let values: ArrayRef = if let Some(list) = column.as_fixed_size_list_opt() {
        list.value(i)
    } else if let Some(list) = column.as_list_opt::<i32>() {
        list.value(i)
    } else if let Some(list) = column.as_list_opt::<i64>() {
        list.value(i)
    } else {
        return None;
    };
    if let Some(a) = values.as_primitive_opt::<Float32Type>() {
        Some(a.values().iter().map(|&v| f64::from(v)).collect())
    } else {
        values
            .as_primitive_opt::<Float64Type>()
            .map(|a| a.values().to_vec())
    }
}

impl LeRobotDataset {
    /// Read the dataset in `store`.
    pub fn open(store: &KeyStore<'_>) -> Result<Self, EpisodeErrorKind> {
        let info_bytes = store
            .get(INFO)?
            .ok_or_else(|| bad(INFO, "missing: not a LeRobot dataset"))?;
        let info: Value =
            serde_json::from_slice(&info_bytes).map_err(|e| bad(INFO, format!("not JSON: {e}")))?;
        let version = info
            .get("codebase_version")
            .and_then(Value::as_str)
            .unwrap_or("?");
        if !version.starts_with("v3") {
            return Err(bad(
                INFO,
                format!(
                    "codebase_version {version}: only LeRobot v3.0 datasets are read (convert older ones with lerobot's v3 converter)"
                ),
            ));
        }
        let fps = info
            .get("fps")
            .and_then(Value::as_f64)
            .filter(|f| *f > 0.0 && f.is_finite())
            .ok_or_else(|| bad(INFO, "field `fps` is not a positive number"))?;
        let features = info
            .get("features")
            .and_then(Value::as_object)
            .ok_or_else(|| bad(INFO, "field `features` is not an object"))?;
        let width = |name: &str| -> Result<usize, EpisodeErrorKind> {
            features
                .get(name)
                .and_then(|f| f.get("shape"))
                .and_then(Value::as_array)
                .and_then(|s| (s.len() == 1).then(|| s[0].as_u64()).flatten())
                .and_then(|w| usize::try_from(w).ok())
                .ok_or_else(|| {
                    bad(
                        INFO,
                        format!("feature `{name}` is missing or not a vector (shape [D])"),
                    )
                })
        };
        let videos: Vec<String> = features
            .iter()
            .filter(|(_, f)| f.get("dtype").and_then(Value::as_str) == Some("video"))
            .map(|(name, _)| name.clone())
            .collect();
        let state_width = width(STATE).map_err(|error| {
            if videos.is_empty() {
                error
            } else {
                bad(
                    INFO,
                    format!(
                        "{error}; video features ({}) are out of scope: only vector features are read",
                        videos.join(", ")
                    ),
                )
            }
        })?;
        let action_width = width(ACTION).unwrap_or(0);
        let tasks = match store.get("meta/tasks.parquet")? {
            Some(bytes) => read_tasks(bytes.into_owned())?,
            None => BTreeMap::new(),
        };
        let files: Vec<String> = store
            .keys_under("data")?
            .into_iter()
            .filter(|k| k.ends_with(".parquet"))
            .collect();
        if files.is_empty() {
            return Err(bad("data", "no `data/chunk-*/file-*.parquet` files"));
        }
        let mut episodes: BTreeMap<i64, EpisodeRows> = BTreeMap::new();
        for key in &files {
            let bytes = store
                .get(key)?
                .ok_or_else(|| bad(key, "listed but unreadable"))?
                .into_owned();
            for batch in batches(key, bytes)? {
                add_rows(key, &batch, &mut episodes)?;
            }
        }
        for rows in episodes.values_mut() {
            rows.frames.sort_by_key(|f| f.0);
        }
        Ok(Self {
            fps,
            tasks,
            episodes,
            state_width,
            action_width,
            videos,
        })
    }

    /// The number of episodes.
    #[must_use]
    pub fn episodes(&self) -> usize {
        self.episodes.len()
    }

    /// The video features, which are not read.
    #[must_use]
    pub fn videos(&self) -> &[String] {
        &self.videos
    }

    /// Episode `k` (the `k`-th `episode_index` in order) as a trajectory-only [`Episode`].
    pub fn episode(&self, k: usize, options: &ImportOptions) -> Result<Episode, EpisodeErrorKind> {
        let Some((&index, rows)) = self.episodes.iter().nth(k) else {
            return Err(bad(
                "episode_index",
                format!(
                    "episode {k} does not exist: the dataset has {} (0..={})",
                    self.episodes.len(),
                    self.episodes.len().saturating_sub(1)
                ),
            ));
        };
        let frames = rows.frames.len();
        let matrix = |width: usize, column: fn(&FrameRow) -> &[f64]| NpyArray {
            shape: vec![frames, width],
            data: ArrayData::F64(
                rows.frames
                    .iter()
                    .flat_map(|f| column(f).iter().copied())
                    .collect(),
            ),
        };
        for (t, f) in rows.frames.iter().enumerate() {
            if f.3.len() != self.state_width {
                return Err(bad(
                    STATE,
                    format!(
                        "episode_index {index}, frame {t}: {} values, `features` says {}",
                        f.3.len(),
                        self.state_width
                    ),
                ));
            }
            if !f.4.is_empty() && f.4.len() != self.action_width {
                return Err(bad(
                    ACTION,
                    format!(
                        "episode_index {index}, frame {t}: {} values, `features` says {}",
                        f.4.len(),
                        self.action_width
                    ),
                ));
            }
        }
        let state = matrix(self.state_width, |f| &f.3);
        let has_actions = rows.frames.iter().all(|f| !f.4.is_empty());
        let action = has_actions.then(|| matrix(self.action_width, |f| &f.4));
        let (ee_pose, gripper) = super::poses_and_gripper(
            frames,
            (STATE, Some(&state)),
            (ACTION, action.as_ref()),
            options,
        )?;
        #[allow(clippy::cast_precision_loss)]
        let from_index: Vec<f64> = rows.frames.iter().map(|f| f.0 as f64 / self.fps).collect();
        let stamped: Option<Vec<f64>> = rows.frames.iter().map(|f| f.1).collect();
        let timestamps_s = stamped
            .filter(|ts| ts.windows(2).all(|w| w[1] > w[0]))
            .unwrap_or(from_index);
        let instruction = rows
            .frames
            .first()
            .and_then(|f| f.2)
            .and_then(|task| self.tasks.get(&task).cloned());
        let mut extras = Vec::new();
        for (key, array) in [("state", Some(state)), ("action", action)] {
            if let Some(array) = array {
                let mut bytes = Vec::new();
                write_npy(&array, &mut bytes);
                extras.push((key.to_owned(), bytes));
            }
        }
        Episode::new(EpisodeParts {
            points_per_frame: 0,
            ee_pose,
            gripper,
            timestamps_s: Some(timestamps_s),
            instruction,
            extras,
            ..EpisodeParts::default()
        })
    }
}

/// Gather the rows of one record batch of a data file into episodes.
fn add_rows(
    key: &str,
    batch: &RecordBatch,
    episodes: &mut BTreeMap<i64, EpisodeRows>,
) -> Result<(), EpisodeErrorKind> {
    let column = |name: &str| batch.column_by_name(name);
    let episode = column("episode_index").ok_or_else(|| bad(key, "no `episode_index` column"))?;
    let state = column(STATE).ok_or_else(|| bad(key, format!("no `{STATE}` column")))?;
    let (frame, timestamp, task, action) = (
        column("frame_index"),
        column("timestamp"),
        column("task_index"),
        column(ACTION),
    );
    for i in 0..batch.num_rows() {
        let index = int_at(episode, i)
            .ok_or_else(|| bad(key, format!("row {i}: `episode_index` is not an integer")))?;
        let rows = episodes.entry(index).or_default();
        let frame_index = frame
            .and_then(|c| int_at(c, i))
            .unwrap_or(i64::try_from(rows.frames.len()).unwrap_or(i64::MAX));
        let state_row = list_at(state, i)
            .ok_or_else(|| bad(key, format!("row {i}: `{STATE}` is not a list of floats")))?;
        let action_row = action.and_then(|c| list_at(c, i)).unwrap_or_default();
        rows.frames.push((
            frame_index,
            timestamp.and_then(|c| float_at(c, i)),
            task.and_then(|c| int_at(c, i)),
            state_row,
            action_row,
        ));
    }
    Ok(())
}

/// `meta/tasks.parquet`: `task_index` and the task string (a column `task`, or the pandas
/// index `LeRobot` writes it as).
fn read_tasks(bytes: Vec<u8>) -> Result<BTreeMap<i64, String>, EpisodeErrorKind> {
    let key = "meta/tasks.parquet";
    let mut tasks = BTreeMap::new();
    for batch in batches(key, bytes)? {
        let index = batch
            .column_by_name("task_index")
            .ok_or_else(|| bad(key, "no `task_index` column"))?;
        let text = batch
            .columns()
            .iter()
            .find_map(|c| c.as_string_opt::<i32>().map(|s| (s.clone(), 0)))
            .map(|(s, _)| s);
        let large = batch
            .columns()
            .iter()
            .find_map(|c| c.as_string_opt::<i64>().cloned());
        for i in 0..batch.num_rows() {
            let Some(task_index) = int_at(index, i) else {
                continue;
            };
            let task = text
                .as_ref()
                .map(|s| s.value(i).to_owned())
                .or_else(|| large.as_ref().map(|s| s.value(i).to_owned()));
            if let Some(task) = task {
                tasks.insert(task_index, task);
            }
        }
    }
    Ok(tasks)
}

/// The episodes of the `LeRobot` dataset in `store` as `options` say.
pub(super) fn read(
    name: &str,
    store: &KeyStore<'_>,
    options: &ImportOptions,
) -> Result<Vec<Imported>, EpisodeError> {
    let dataset = LeRobotDataset::open(store).map_err(|kind| EpisodeError::new(name, kind))?;
    super::each_episode(dataset.episodes(), options, |index| {
        dataset
            .episode(index, options)
            .map_err(|kind| EpisodeError::new(format!("{name}, episode {index}"), kind))
    })
}
