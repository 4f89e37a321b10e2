//! The names of the layers the pipeline defines (the NPZ keys of `docs/episode-format.md`).
//! Every reader and writer uses these constants, never the strings.

/// Per-point instance labels (integers), from a dataset's ground truth.
pub const LABELS: &str = "labels";
/// The segmentation teacher's fused foreground q (eq. 8), in [0, 1].
pub const FOREGROUND: &str = "foreground";
/// The co-motion cue `e_mov`.
pub const CUE_MOV: &str = "cue_mov";
/// The approach cue `e_app`.
pub const CUE_APP: &str = "cue_app";
/// The contact cue `e_con`.
pub const CUE_CON: &str = "cue_con";
/// The tool-sweep cue `e_sweep`.
pub const CUE_SWEEP: &str = "cue_sweep";
/// The raw co-motion evidence g (eq. 7), for inspection and comparison.
pub const COMOTION_G: &str = "comotion_g";
/// The prefix of every cue layer.
pub const CUE_PREFIX: &str = "cue_";

/// Whether `key` is a layer by definition (`labels`, `foreground`, `cue_*`), so that a file
/// whose array of that name has the wrong shape is an error rather than an opaque extra entry.
///
/// ```
/// use umr_core::episode::layer_names::{is_defined_layer, CUE_SWEEP};
/// assert!(is_defined_layer(CUE_SWEEP));
/// assert!(!is_defined_layer("depth"));
/// ```
#[must_use]
pub fn is_defined_layer(key: &str) -> bool {
    key == LABELS || key == FOREGROUND || key.starts_with(CUE_PREFIX)
}
