//! The sampling spacing of a cloud: the median distance from a point to its nearest other
//! point. Thresholds that should follow the data (a cluster's joining distance, a proximity
//! scale) are multiples of it rather than fixed distances.
//!
//! ```text
//! s = median_{i ∈ sample} min_{j ≠ i} ‖p_i − p_j‖
//! ```

use super::box_tree::BoxTree;

/// Median distance from a point of `points` to its nearest other point: the cloud's sampling
/// spacing. Uses at most `max_samples` evenly spaced points; `None` for fewer than 2 points
/// (or a point that is not finite).
///
/// ```
/// use umr_core::cloud::spacing::median_spacing_m;
/// let line: Vec<[f32; 3]> = (0..10).map(|i| [0.01 * i as f32, 0.0, 0.0]).collect();
/// assert!((median_spacing_m(&line, 100).unwrap() - 0.01).abs() < 1e-6);
/// assert_eq!(median_spacing_m(&line[..1], 100), None);
/// ```
#[must_use]
pub fn median_spacing_m(points: &[[f32; 3]], max_samples: usize) -> Option<f32> {
    spacing_with_tree(&BoxTree::new(points)?, points, max_samples)
}

/// [`median_spacing_m`] with the cloud's box tree already built.
#[must_use]
pub fn spacing_with_tree(tree: &BoxTree, points: &[[f32; 3]], max_samples: usize) -> Option<f32> {
    if points.len() < 2 {
        return None;
    }
    let step = (points.len() / max_samples.max(1)).max(1);
    let mut distances: Vec<f32> = points
        .iter()
        .step_by(step)
        .map(|&p| tree.second_nearest_sq(p).sqrt())
        .collect();
    let mid = distances.len() / 2;
    let (_, median, _) = distances.select_nth_unstable_by(mid, f32::total_cmp);
    Some(*median)
}

/// The spacing of a sequence of clouds (an episode's frames): the median over up to 8 evenly
/// spaced frames of each frame's [`median_spacing_m`] (from up to 2048 points); 1 cm when no
/// frame has two points.
#[must_use]
pub fn frames_spacing_m<C: AsRef<[[f32; 3]]>>(frames: &[C]) -> f32 {
    let step = (frames.len() / 8).max(1);
    let mut spacings: Vec<f32> = frames
        .iter()
        .step_by(step)
        .filter_map(|cloud| median_spacing_m(cloud.as_ref(), 2048))
        .collect();
    if spacings.is_empty() {
        return 0.01;
    }
    let mid = spacings.len() / 2;
    let (_, median, _) = spacings.select_nth_unstable_by(mid, f32::total_cmp);
    *median
}
