//! DP3 / `DemoGen` replay buffers: a zarr v2 group ([`super::zarr`]) with
//! `data/point_cloud` (ΣT, P, 6) xyz + rgb (or (ΣT, P, 3) xyz), `data/state` (ΣT, S),
//! `data/action` (ΣT, A) and `meta/episode_ends` (E,) — the cumulative exclusive end row of
//! each episode — so episode k is rows `ends[k-1] .. ends[k]`.
//!
//! The points are taken to be in the frame the state's pose is in (DP3 crops and writes its
//! clouds in the robot's base frame), which becomes the world frame W. Colours stored as 0 … 1
//! are scaled by 255; colours in 0 … 255 are rounded; anything else is refused. The pose and the
//! gripper come from the declared [`StateLayout`]s of `data/state` and `data/action`; the frame
//! rate is not stored and is taken as [`crate::episode::DEFAULT_RATE_HZ`]. `state` and `action`
//! are kept in the episode as entries of the same names.

use super::ImportOptions;
use super::bad;
use super::store::KeyStore;
use super::zarr::{ZarrMeta, float_rows};
use crate::episode::npy::{ArrayData, NpyArray, write_npy};
use crate::episode::{Episode, EpisodeParts};
use crate::error::EpisodeErrorKind;

/// The arrays of a DP3 replay buffer.
pub const POINT_CLOUD: &str = "data/point_cloud";
/// The state rows.
pub const STATE: &str = "data/state";
/// The action rows.
pub const ACTION: &str = "data/action";
/// The cumulative exclusive episode ends.
pub const EPISODE_ENDS: &str = "meta/episode_ends";

/// A DP3 replay buffer opened: its episode boundaries and array metadata.
#[derive(Debug)]
pub struct Dp3Buffer<'a> {
    store: KeyStore<'a>,
    ends: Vec<usize>,
    cloud: ZarrMeta,
    state: Option<ZarrMeta>,
    action: Option<ZarrMeta>,
}

impl<'a> Dp3Buffer<'a> {
    /// Open the buffer in `store` and check that its arrays agree on the row count.
    pub fn open(store: KeyStore<'a>) -> Result<Self, EpisodeErrorKind> {
        let cloud = ZarrMeta::open(&store, POINT_CLOUD)?;
        if cloud.shape.len() != 3 || !matches!(cloud.shape[2], 3 | 6) {
            return Err(bad(
                POINT_CLOUD,
                format!(
                    "expected shape (rows, P, 6) or (rows, P, 3), found {:?}",
                    cloud.shape
                ),
            ));
        }
        let rows = cloud.shape[0];
        let ends_meta = ZarrMeta::open(&store, EPISODE_ENDS)?;
        let ends_array = ends_meta.read(&store)?;
        let ends = episode_ends(&ends_array, rows)?;
        let optional = |path: &str| -> Result<Option<ZarrMeta>, EpisodeErrorKind> {
            if !store.contains(&format!("{path}/.zarray")) {
                return Ok(None);
            }
            let meta = ZarrMeta::open(&store, path)?;
            if meta.shape.len() != 2 || meta.shape[0] != rows {
                return Err(bad(
                    path,
                    format!(
                        "expected shape ({rows}, D) like `{POINT_CLOUD}`'s rows, found {:?}",
                        meta.shape
                    ),
                ));
            }
            Ok(Some(meta))
        };
        let state = optional(STATE)?;
        let action = optional(ACTION)?;
        Ok(Self {
            store,
            ends,
            cloud,
            state,
            action,
        })
    }

    /// The number of episodes.
    #[must_use]
    pub fn episodes(&self) -> usize {
        self.ends.len()
    }

    /// The rows of episode `k`.
    fn rows(&self, k: usize) -> std::ops::Range<usize> {
        let start = if k == 0 { 0 } else { self.ends[k - 1] };
        start..self.ends[k]
    }

    /// Episode `k` as an [`Episode`].
    pub fn episode(&self, k: usize, options: &ImportOptions) -> Result<Episode, EpisodeErrorKind> {
        if k >= self.ends.len() {
            return Err(bad(
                EPISODE_ENDS,
                format!(
                    "episode {k} does not exist: the buffer has {} (0..={})",
                    self.ends.len(),
                    self.ends.len().saturating_sub(1)
                ),
            ));
        }
        let rows = self.rows(k);
        let frames = rows.len();
        let cloud = self.cloud.read_rows(&self.store, rows.clone())?;
        let (points_per_frame, points, colors) = cloud_points(cloud)?;
        let read = |meta: &Option<ZarrMeta>| -> Result<Option<NpyArray>, EpisodeErrorKind> {
            meta.as_ref()
                .map(|m| m.read_rows(&self.store, rows.clone()))
                .transpose()
        };
        let state = read(&self.state)?;
        let action = read(&self.action)?;
        let (ee_pose, gripper) = super::poses_and_gripper(
            frames,
            (STATE, state.as_ref()),
            (ACTION, action.as_ref()),
            options,
        )?;
        let mut extras = Vec::new();
        for (key, array) in [("state", state), ("action", action)] {
            if let Some(array) = array {
                let mut bytes = Vec::new();
                write_npy(&array, &mut bytes);
                extras.push((key.to_owned(), bytes));
            }
        }
        Episode::new(EpisodeParts {
            points_per_frame,
            points,
            colors,
            ee_pose,
            gripper,
            extras,
            ..EpisodeParts::default()
        })
    }
}

/// Check `meta/episode_ends`: strictly increasing, positive, ending at the row count.
fn episode_ends(array: &NpyArray, rows: usize) -> Result<Vec<usize>, EpisodeErrorKind> {
    if array.shape.len() != 1 || array.shape[0] == 0 {
        return Err(bad(
            EPISODE_ENDS,
            format!("expected shape (E,) with E >= 1, found {:?}", array.shape),
        ));
    }
    let values = match &array.data {
        ArrayData::I64(v) => v.clone(),
        ArrayData::I32(v) => v.iter().map(|&v| i64::from(v)).collect(),
        ArrayData::U32(v) => v.iter().map(|&v| i64::from(v)).collect(),
        ArrayData::U64(v) => v
            .iter()
            .map(|&v| i64::try_from(v).unwrap_or(i64::MAX))
            .collect(),
        other => {
            return Err(bad(
                EPISODE_ENDS,
                format!("expected an integer dtype, found {}", other.descr()),
            ));
        }
    };
    let mut ends = Vec::with_capacity(values.len());
    let mut previous = 0usize;
    for (k, value) in values.into_iter().enumerate() {
        let end = usize::try_from(value).unwrap_or(0);
        if end <= previous {
            return Err(bad(
                EPISODE_ENDS,
                format!(
                    "episode {k} ends at row {value}, not after row {previous}: episodes must have frames"
                ),
            ));
        }
        ends.push(end);
        previous = end;
    }
    if previous != rows {
        return Err(bad(
            EPISODE_ENDS,
            format!("the last episode ends at row {previous} but `{POINT_CLOUD}` has {rows} rows"),
        ));
    }
    Ok(ends)
}

type CloudParts = (usize, Vec<[f32; 3]>, Option<Vec<[u8; 3]>>);

/// Points and colours of a (T, P, 3 | 6) cloud.
fn cloud_points(cloud: NpyArray) -> Result<CloudParts, EpisodeErrorKind> {
    let (p, width) = (cloud.shape[1], cloud.shape[2]);
    let values: Vec<f32> = match cloud.data {
        ArrayData::F32(v) => v,
        #[allow(clippy::cast_possible_truncation)]
        ArrayData::F64(v) => v.iter().map(|&v| v as f32).collect(),
        other => {
            return Err(bad(
                POINT_CLOUD,
                format!("expected float32 or float64, found {}", other.descr()),
            ));
        }
    };
    let points = values
        .chunks_exact(width)
        .map(|c| [c[0], c[1], c[2]])
        .collect();
    if width == 3 {
        return Ok((p, points, None));
    }
    let rgb = || {
        values
            .chunks_exact(width)
            .flat_map(|c| c[3..6].iter().copied())
    };
    let (lo, hi) = rgb().fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    });
    if !(lo >= 0.0 && hi <= 255.0) {
        return Err(bad(
            POINT_CLOUD,
            format!("colours (columns 3..6) span {lo} … {hi}, neither 0 … 1 nor 0 … 255"),
        ));
    }
    let scale = if hi <= 1.0 { 255.0 } else { 1.0 };
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    let to_u8 = |v: f32| (v * scale).round() as u8;
    let colors = values
        .chunks_exact(width)
        .map(|c| [to_u8(c[3]), to_u8(c[4]), to_u8(c[5])])
        .collect();
    Ok((p, points, Some(colors)))
}

/// The state or action rows of a frame range as `f64`, checked against a layout's width.
pub(super) fn rows_f64(key: &str, array: &NpyArray) -> Result<(usize, Vec<f64>), EpisodeErrorKind> {
    let columns = array.shape.get(1).copied().unwrap_or(1);
    Ok((columns, float_rows(key, array)?))
}
