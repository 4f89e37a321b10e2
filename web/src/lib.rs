//! `umr_web`: the browser entry of UMR Studio, built with wasm-bindgen. It stays thin: it hands
//! bytes fetched by the page to `umr_core` and returns JSON (the egui viewer joins it later).

use wasm_bindgen::prelude::wasm_bindgen;

/// Summarise an episode NPZ given as bytes (e.g. from `fetch`), as the JSON `umr info --json`
/// prints; the error string names `name` and what is wrong.
#[wasm_bindgen]
pub fn episode_summary_json(name: &str, bytes: &[u8]) -> Result<String, String> {
    let episode = umr_core::episode::read_npz_bytes(name, bytes).map_err(|e| e.to_string())?;
    serde_json::to_string(&umr_core::episode::EpisodeSummary::of(&episode))
        .map_err(|e| e.to_string())
}
