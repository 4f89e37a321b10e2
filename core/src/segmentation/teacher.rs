//! The motion-aware segmentation teacher, end to end: clouds in their end-effector frames with
//! one set of search structures each, g for every frame (eq. 7; frames in parallel natively, or a few at a time
//! through [`TeacherRun::step`] so that a browser page stays responsive), then the cues and the
//! fused foreground q (eq. 8), written back as per-point layers.

use std::sync::Arc;

use super::comotion::{EgoClouds, QueryCounts, co_motion_frame_counted};
use super::config::TeacherConfig;
use super::cues::{Cues, cues, fuse};
use crate::episode::layer_names::{COMOTION_G, CUE_APP, CUE_CON, CUE_MOV, CUE_SWEEP, FOREGROUND};
use crate::episode::npy::{ArrayData, NpyArray};
use crate::episode::{Episode, Layer};
use crate::error::{ConfigError, EpisodeErrorKind};

/// Why a segmentation did not finish.
#[derive(Debug, thiserror::Error)]
pub enum SegmentationError {
    /// A setting outside its range.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The progress callback asked to stop.
    #[error("segmentation cancelled after {done} of {total} frames")]
    Cancelled {
        /// Frames finished.
        done: usize,
        /// Frames in all.
        total: usize,
    },
    /// A trajectory-only episode: there is nothing to segment.
    #[error(
        "the episode has no points (a trajectory-only episode): segmentation needs point clouds"
    )]
    NoPoints,
    /// The result could not be added to the episode.
    #[error("cannot add the segmentation layers: {0}")]
    Layer(#[from] EpisodeErrorKind),
}

/// The teacher's output for one episode: per point and frame (frame-major, T·N).
#[derive(Debug, Clone, PartialEq)]
pub struct Segmentation {
    /// T.
    pub frames: usize,
    /// N.
    pub points_per_frame: usize,
    /// Co-motion evidence g (eq. 7).
    pub g: Vec<f32>,
    /// The cues.
    pub cues: Cues,
    /// The fused foreground q (eq. 8).
    pub foreground: Vec<f32>,
}

impl Segmentation {
    /// The layers `foreground`, `cue_mov`, `cue_app`, `cue_con`, `cue_sweep` and `comotion_g`
    /// (float32 (T, N)).
    #[must_use]
    pub fn layers(&self) -> Vec<Layer> {
        let shape = vec![self.frames, self.points_per_frame];
        [
            (FOREGROUND, &self.foreground),
            (CUE_MOV, &self.cues.mov),
            (CUE_APP, &self.cues.app),
            (CUE_CON, &self.cues.con),
            (CUE_SWEEP, &self.cues.sweep),
            (COMOTION_G, &self.g),
        ]
        .into_iter()
        .map(|(name, values)| Layer {
            name: name.to_string(),
            array: NpyArray {
                shape: shape.clone(),
                data: ArrayData::F32(values.clone()),
            },
        })
        .collect()
    }

    /// The segmentation held in `arrays` as [`Self::layers`] writes them (e.g. read back from
    /// the NPZ a browser worker returns): each layer float32 (`frames`, `points_per_frame`),
    /// extra arrays ignored.
    ///
    /// # Errors
    /// [`EpisodeErrorKind::MissingKey`] for a missing layer, [`EpisodeErrorKind::BadArray`] for
    /// one of another dtype or shape.
    pub fn from_layers(
        frames: usize,
        points_per_frame: usize,
        arrays: Vec<(String, NpyArray)>,
    ) -> Result<Self, EpisodeErrorKind> {
        let mut arrays = arrays;
        let mut take = |name: &'static str| -> Result<Vec<f32>, EpisodeErrorKind> {
            let index = arrays
                .iter()
                .position(|(key, _)| key == name)
                .ok_or(EpisodeErrorKind::MissingKey(name))?;
            let (key, array) = arrays.swap_remove(index);
            if array.shape != [frames, points_per_frame] {
                return Err(EpisodeErrorKind::BadArray {
                    key,
                    message: format!(
                        "shape {:?}, expected [{frames}, {points_per_frame}]",
                        array.shape
                    ),
                });
            }
            match array.data {
                ArrayData::F32(values) => Ok(values),
                other => Err(EpisodeErrorKind::BadArray {
                    key,
                    message: format!("dtype {}, expected float32 (<f4)", other.descr()),
                }),
            }
        };
        Ok(Self {
            frames,
            points_per_frame,
            foreground: take(FOREGROUND)?,
            cues: Cues {
                mov: take(CUE_MOV)?,
                app: take(CUE_APP)?,
                con: take(CUE_CON)?,
                sweep: take(CUE_SWEEP)?,
            },
            g: take(COMOTION_G)?,
        })
    }

    /// Add (or replace) the layers in `episode`.
    pub fn apply_to(&self, episode: &mut Episode) -> Result<(), SegmentationError> {
        for layer in self.layers() {
            episode.set_layer(layer)?;
        }
        Ok(())
    }
}

/// A segmentation in progress: build it, call [`Self::step`] until it returns `true`, then
/// [`Self::finish`].
pub struct TeacherRun {
    episode: Arc<Episode>,
    config: TeacherConfig,
    clouds: EgoClouds,
    g: Vec<f32>,
    next_frame: usize,
    counts: QueryCounts,
}

impl TeacherRun {
    /// Express the clouds in their end-effector frames and build the trees.
    ///
    /// # Errors
    /// [`SegmentationError::Config`] for a setting outside its range,
    /// [`SegmentationError::NoPoints`] for a trajectory-only episode.
    pub fn new(episode: Arc<Episode>, config: TeacherConfig) -> Result<Self, SegmentationError> {
        config.validate()?;
        if episode.points_per_frame() == 0 {
            return Err(SegmentationError::NoPoints);
        }
        let clouds = EgoClouds::new(&episode);
        Ok(Self {
            g: Vec::with_capacity(episode.frames() * episode.points_per_frame()),
            episode,
            config,
            clouds,
            next_frame: 0,
            counts: QueryCounts::default(),
        })
    }

    /// Nearest-neighbour queries the co-motion evidence of all frames takes (two per point and
    /// offset inside the episode).
    #[must_use]
    pub fn comotion_queries(&self) -> usize {
        let frames = self.episode.frames();
        (0..frames)
            .map(|t| super::comotion::offset_targets(t, frames, &self.config).len())
            .sum::<usize>()
            * 2
            * self.episode.points_per_frame()
    }

    /// How the questions of the frames done so far were answered (exactly, below a bound, or
    /// not asked: see [`super::comotion::co_motion_frame_counted`]).
    #[must_use]
    pub fn query_counts(&self) -> QueryCounts {
        self.counts
    }

    /// Frames whose g is done, and frames in all.
    #[must_use]
    pub fn progress(&self) -> (usize, usize) {
        (self.next_frame, self.episode.frames())
    }

    /// Compute g for up to `max_frames` more frames (in parallel with the `parallel` feature);
    /// `true` when every frame is done.
    pub fn step(&mut self, max_frames: usize) -> bool {
        let end = self
            .next_frame
            .saturating_add(max_frames.max(1))
            .min(self.episode.frames());
        let range = self.next_frame..end;
        #[cfg(feature = "parallel")]
        let parts: Vec<(Vec<f32>, QueryCounts)> = {
            use rayon::prelude::*;
            range
                .into_par_iter()
                .map(|t| co_motion_frame_counted(&self.clouds, t, &self.config))
                .collect()
        };
        #[cfg(not(feature = "parallel"))]
        let parts: Vec<(Vec<f32>, QueryCounts)> = range
            .map(|t| co_motion_frame_counted(&self.clouds, t, &self.config))
            .collect();
        for (part, counts) in parts {
            self.g.extend(part);
            self.counts = self.counts + counts;
        }
        self.next_frame = end;
        self.next_frame == self.episode.frames()
    }

    /// The cues and q (computes the frames still missing first).
    #[must_use]
    pub fn finish(mut self) -> Segmentation {
        while self.next_frame < self.episode.frames() {
            self.step(usize::MAX);
        }
        let cues = cues(&self.clouds, &self.g, self.episode.gripper(), &self.config);
        let foreground = (0..self.g.len())
            .map(|k| fuse(&[cues.mov[k], cues.app[k], cues.con[k], cues.sweep[k]]))
            .collect();
        Segmentation {
            frames: self.episode.frames(),
            points_per_frame: self.episode.points_per_frame(),
            g: self.g,
            cues,
            foreground,
        }
    }
}

/// Segment `episode`; `progress(done, total)` is called between batches of frames and stops the
/// run when it returns `false`.
pub fn segment(
    episode: Arc<Episode>,
    config: &TeacherConfig,
    progress: &mut dyn FnMut(usize, usize) -> bool,
) -> Result<Segmentation, SegmentationError> {
    let mut run = TeacherRun::new(episode, config.clone())?;
    let batch = 8;
    loop {
        let (done, total) = run.progress();
        if !progress(done, total) {
            return Err(SegmentationError::Cancelled { done, total });
        }
        if run.step(batch) {
            break;
        }
    }
    let (done, total) = run.progress();
    progress(done, total);
    Ok(run.finish())
}

#[cfg(test)]
mod tests {
    use super::{Cues, Segmentation};
    use crate::EpisodeErrorKind;
    use crate::episode::npy::{ArrayData, NpyArray};

    fn segmentation() -> Segmentation {
        let values = |offset: f32| (0..6).map(|k| offset + k as f32).collect::<Vec<f32>>();
        Segmentation {
            frames: 2,
            points_per_frame: 3,
            g: values(0.0),
            cues: Cues {
                mov: values(10.0),
                app: values(20.0),
                con: values(30.0),
                sweep: values(40.0),
            },
            foreground: values(50.0),
        }
    }

    fn arrays(segmentation: &Segmentation) -> Vec<(String, NpyArray)> {
        segmentation
            .layers()
            .into_iter()
            .map(|layer| (layer.name, layer.array))
            .collect()
    }

    #[test]
    fn from_layers_reads_back_what_layers_writes_and_names_what_is_wrong() {
        let original = segmentation();
        let mut extra = arrays(&original);
        extra.reverse();
        extra.push(("unrelated".into(), NpyArray::vector(ArrayData::U8(vec![1]))));
        assert_eq!(Segmentation::from_layers(2, 3, extra).unwrap(), original);

        let missing: Vec<_> = arrays(&original)
            .into_iter()
            .filter(|(name, _)| name != "cue_sweep")
            .collect();
        let error = Segmentation::from_layers(2, 3, missing).unwrap_err();
        assert!(
            matches!(error, EpisodeErrorKind::MissingKey("cue_sweep")),
            "{error}"
        );

        let error = Segmentation::from_layers(3, 2, arrays(&original)).unwrap_err();
        assert!(error.to_string().contains("expected [3, 2]"), "{error}");

        let mut wrong_type = arrays(&original);
        wrong_type[0].1.data = ArrayData::F64(vec![0.0; 6]);
        let error = Segmentation::from_layers(2, 3, wrong_type).unwrap_err();
        assert!(
            error.to_string().contains("foreground") && error.to_string().contains("float32"),
            "{error}"
        );
    }
}
