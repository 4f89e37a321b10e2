//! The segmentation teacher as the page's Web Worker runs it (`umr_worker.js`, next to
//! `umr_web.js` in the site): the viewer posts the open episode as NPZ bytes and the teacher's
//! settings as JSON, the worker runs the teacher at full speed off the page's thread and
//! posts progress, and the result comes back as an NPZ of the layers
//! [`Segmentation::layers`](umr_core::segmentation::Segmentation::layers) lists, which the
//! viewer reads with `Segmentation::from_layers`.
//! The page's thread only copies bytes; the UI keeps drawing, and Cancel terminates the worker.

use std::sync::Arc;

use umr_core::EpisodeError;
use umr_core::episode::npz::write_npz_arrays_bytes;
use umr_core::episode::{Compression, read_npz_bytes};
use umr_core::segmentation::{SegmentationError, TeacherConfig, segment};
use wasm_bindgen::prelude::{JsError, JsValue, wasm_bindgen};

/// Why the worker could not segment what it was sent.
#[derive(Debug, thiserror::Error)]
pub enum WorkerError {
    /// The bytes are not a valid episode.
    #[error(transparent)]
    Episode(#[from] EpisodeError),
    /// The settings are not a teacher configuration.
    #[error("the teacher settings sent to the worker are not valid JSON: {0}")]
    Config(#[from] serde_json::Error),
    /// The teacher refused the settings, or stopped.
    #[error(transparent)]
    Segmentation(#[from] SegmentationError),
    /// The layers could not be written.
    #[error("cannot write the segmentation layers: {0}")]
    Layers(#[from] umr_core::EpisodeErrorKind),
}

/// Segment the episode in `bytes` (named `name` in errors) with the settings `config_json`
/// (a serialised [`TeacherConfig`]); `progress(done, total)` is called between batches of
/// frames and stops the run when it returns `false`. Returns an NPZ (stored, not compressed:
/// it only crosses to the page) of the segmentation's layers.
pub fn segment_to_npz(
    name: &str,
    bytes: &[u8],
    config_json: &str,
    progress: &mut dyn FnMut(usize, usize) -> bool,
) -> Result<Vec<u8>, WorkerError> {
    let config: TeacherConfig = serde_json::from_str(config_json)?;
    let episode = Arc::new(read_npz_bytes(name, bytes)?);
    let segmentation = segment(episode, &config, progress)?;
    let arrays: Vec<_> = segmentation
        .layers()
        .into_iter()
        .map(|layer| (layer.name, layer.array))
        .collect();
    Ok(write_npz_arrays_bytes(&arrays, Compression::Stored)?)
}

/// The worker's entry (`umr_worker.js` calls it): [`segment_to_npz`] with a JavaScript
/// `progress(done, total)` callback; a callback that throws or returns `false` stops the run.
#[wasm_bindgen]
pub fn segment_episode_npz(
    name: &str,
    bytes: &[u8],
    config_json: &str,
    progress: &js_sys::Function,
) -> Result<Vec<u8>, JsError> {
    let mut report = |done: usize, total: usize| {
        #[allow(clippy::cast_precision_loss)] // frame counts are far below 2^52
        let (done, total) = (JsValue::from(done as f64), JsValue::from(total as f64));
        progress
            .call2(&JsValue::NULL, &done, &total)
            .is_ok_and(|answer| answer.as_bool() != Some(false))
    };
    segment_to_npz(name, bytes, config_json, &mut report).map_err(|e| JsError::new(&e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::{WorkerError, segment_to_npz};
    use umr_core::episode::npz::read_npz_arrays;
    use umr_core::episode::{Compression, EpisodeParts, write_npz_bytes};
    use umr_core::segmentation::{Segmentation, TeacherConfig, segment};

    fn small_episode() -> umr_core::episode::Episode {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../assets/sample_lift.npz");
        let bytes = std::fs::read(path).unwrap();
        let episode = umr_core::episode::read_npz_bytes("sample_lift.npz", &bytes).unwrap();
        let frames = 40;
        let n = episode.points_per_frame();
        umr_core::episode::Episode::new(EpisodeParts {
            points_per_frame: n,
            points: episode.points()[..frames * n].to_vec(),
            colors: episode.colors().map(|c| c[..frames * n].to_vec()),
            ee_pose: episode.ee_pose_matrices()[..frames].to_vec(),
            gripper: episode.gripper()[..frames].to_vec(),
            ..EpisodeParts::default()
        })
        .unwrap()
    }

    #[test]
    fn the_worker_returns_the_layers_the_teacher_computes_and_reports_progress() {
        let episode = small_episode();
        let bytes = write_npz_bytes(&episode, Compression::Stored).unwrap();
        let config = TeacherConfig::default();
        let json = serde_json::to_string(&config).unwrap();
        let mut reports = Vec::new();
        let npz = segment_to_npz("small.npz", &bytes, &json, &mut |done, total| {
            reports.push((done, total));
            true
        })
        .unwrap();
        let returned = Segmentation::from_layers(
            40,
            episode.points_per_frame(),
            read_npz_arrays(&npz).unwrap(),
        )
        .unwrap();
        let direct = segment(std::sync::Arc::new(episode), &config, &mut |_, _| true).unwrap();
        assert_eq!(returned, direct);
        assert_eq!(reports.first(), Some(&(0, 40)));
        assert!(reports.windows(2).all(|w| w[0].0 < w[1].0), "{reports:?}");
    }

    #[test]
    fn bad_input_and_a_stop_request_are_errors_that_say_why() {
        let episode = small_episode();
        let bytes = write_npz_bytes(&episode, Compression::Stored).unwrap();
        let json = serde_json::to_string(&TeacherConfig::default()).unwrap();
        let error = segment_to_npz("cut.npz", &bytes[..bytes.len() / 3], &json, &mut |_, _| {
            true
        })
        .unwrap_err();
        assert!(matches!(error, WorkerError::Episode(_)));
        assert!(error.to_string().starts_with("cut.npz: "), "{error}");
        let error =
            segment_to_npz("e.npz", &bytes, "{\"offsets\": 3}", &mut |_, _| true).unwrap_err();
        assert!(error.to_string().contains("not valid JSON"), "{error}");
        let bad = TeacherConfig {
            epsilon_m: -1.0,
            ..TeacherConfig::default()
        };
        let error = segment_to_npz(
            "e.npz",
            &bytes,
            &serde_json::to_string(&bad).unwrap(),
            &mut |_, _| true,
        )
        .unwrap_err();
        assert!(error.to_string().contains("epsilon"), "{error}");
        let error = segment_to_npz("e.npz", &bytes, &json, &mut |done, _| done < 16).unwrap_err();
        assert!(
            error.to_string().contains("cancelled after 16 of 40"),
            "{error}"
        );
    }
}
