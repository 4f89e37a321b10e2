//! `umr_web`: the browser entry of UMR Studio, built with wasm-bindgen. It stays thin: the page
//! (`index.html`) creates a [`WebHandle`](handle::WebHandle), starts the `umr_app` viewer on its
//! canvas, and hands it the bundled sample and the files the user picks or drops; the viewer's
//! state comes back as JSON ([`status::PageStatus`]). The page's segmentation worker
//! (`umr_worker.js`) loads the same module and calls [`worker::segment_episode_npz`].
//! [`episode_summary_json`] summarises an episode without starting the viewer. `web/build.sh`
//! builds the static site.

#[cfg(target_arch = "wasm32")]
pub mod handle;
pub mod status;
pub mod worker;

use umr_core::EpisodeError;
use umr_core::episode::{EpisodeSummary, read_npz_bytes};
use wasm_bindgen::prelude::{JsError, wasm_bindgen};

/// Why an episode could not be summarised.
#[derive(Debug, thiserror::Error)]
pub enum SummaryError {
    /// The bytes are not a valid episode.
    #[error(transparent)]
    Episode(#[from] EpisodeError),
    /// The summary could not be serialised.
    #[error("cannot serialise the summary: {0}")]
    Json(#[from] serde_json::Error),
}

/// The JSON `umr info --json` prints for an episode given as bytes; the error names `name`.
pub fn summary_json(name: &str, bytes: &[u8]) -> Result<String, SummaryError> {
    let episode = read_npz_bytes(name, bytes)?;
    Ok(serde_json::to_string(&EpisodeSummary::of(&episode))?)
}

/// Summarise an episode NPZ given as bytes (e.g. from `fetch`), as the JSON `umr info --json`
/// prints; a thrown error's message names `name` and what is wrong.
#[wasm_bindgen]
pub fn episode_summary_json(name: &str, bytes: &[u8]) -> Result<String, JsError> {
    summary_json(name, bytes).map_err(|e| JsError::new(&e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::summary_json;

    #[test]
    fn summarises_the_bundled_sample_and_reports_bad_bytes() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../assets/sample_lift.npz");
        let bytes = std::fs::read(path).unwrap();
        let json: serde_json::Value =
            serde_json::from_str(&summary_json("sample_lift.npz", &bytes).unwrap()).unwrap();
        assert_eq!(json["frames"], 222);
        assert_eq!(json["points_per_frame"], 4096);
        let error = summary_json("broken.npz", &bytes[..1000])
            .unwrap_err()
            .to_string();
        assert!(error.starts_with("broken.npz: "), "{error}");
    }
}
