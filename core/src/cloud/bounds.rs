//! Axis-aligned bounds of a cloud.

/// The axis-aligned bounding box `(lo, hi)` of `points` (infinite and inverted for none).
///
/// ```
/// use umr_core::cloud::bounds::bounding_box;
/// let (lo, hi) = bounding_box(&[[0.0, 1.0, 2.0], [-1.0, 3.0, 0.5]]);
/// assert_eq!((lo, hi), ([-1.0, 1.0, 0.5], [0.0, 3.0, 2.0]));
/// assert_eq!(bounding_box(&[]).0, [f32::INFINITY; 3]);
/// ```
#[must_use]
pub fn bounding_box(points: &[[f32; 3]]) -> ([f32; 3], [f32; 3]) {
    let mut lo = [f32::INFINITY; 3];
    let mut hi = [f32::NEG_INFINITY; 3];
    for p in points {
        for a in 0..3 {
            lo[a] = lo[a].min(p[a]);
            hi[a] = hi[a].max(p[a]);
        }
    }
    (lo, hi)
}
