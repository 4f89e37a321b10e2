//! A spatial order of a cloud's points (Morton order), so that consecutive queries of a search
//! structure touch the same memory.

use super::bounds::bounding_box;

/// An order of `points` that keeps neighbours together (Morton order of a 1 mm-ish grid over
/// their bounding box): querying a tree in this order reuses the cache between queries.
#[must_use]
pub fn spatial_order(points: &[[f32; 3]]) -> Vec<u32> {
    let (lo, hi) = bounding_box(points);
    let scale: Vec<f32> = (0..3)
        .map(|a| {
            let extent = hi[a] - lo[a];
            if extent > 0.0 { 1023.0 / extent } else { 0.0 }
        })
        .collect();
    let spread = |v: u64| {
        // Interleave the 10 low bits of v with two zero bits each.
        let mut out = 0u64;
        for b in 0..10 {
            out |= ((v >> b) & 1) << (3 * b);
        }
        out
    };
    let mut keyed: Vec<(u64, u32)> = points
        .iter()
        .enumerate()
        .map(|(i, p)| {
            // Clamped to [0, 1023] first, so the cast keeps the value.
            #[allow(clippy::cast_sign_loss)]
            let cell = |a: usize| ((p[a] - lo[a]) * scale[a]).clamp(0.0, 1023.0) as u64;
            let key = spread(cell(0)) | (spread(cell(1)) << 1) | (spread(cell(2)) << 2);
            (key, u32::try_from(i).unwrap_or(u32::MAX))
        })
        .collect();
    keyed.sort_unstable_by_key(|&(key, _)| key);
    keyed.into_iter().map(|(_, i)| i).collect()
}
