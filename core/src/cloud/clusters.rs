//! Euclidean clustering: the connected components of the graph that joins two points closer
//! than a radius r,
//!
//! ```text
//! i ~ j  ⇔  ‖p_i − p_j‖ ≤ r,   clusters = components of the transitive closure of ~
//! ```
//!
//! grown breadth-first from the lowest unassigned index with kiddo radius queries, so the
//! clusters come out ordered by their lowest member and each lists its members in the order
//! they were reached.

use kiddo::{ImmutableKdTree, SquaredEuclidean};

/// Euclidean clusters of `points` (indices into it), joining points within `radius_m`.
///
/// ```
/// use umr_core::cloud::clusters::euclidean_clusters;
/// let points = [[0.0, 0.0, 0.0], [0.01, 0.0, 0.0], [1.0, 0.0, 0.0], [0.02, 0.0, 0.0]];
/// let clusters = euclidean_clusters(&points, 0.015);
/// assert_eq!(clusters, vec![vec![0, 1, 3], vec![2]]);
/// ```
#[must_use]
pub fn euclidean_clusters(points: &[[f32; 3]], radius_m: f32) -> Vec<Vec<usize>> {
    let Ok(tree) = ImmutableKdTree::<f32, 3>::new_from_slice(points) else {
        return Vec::new();
    };
    let mut cluster_of = vec![usize::MAX; points.len()];
    let mut clusters = Vec::new();
    for seed in 0..points.len() {
        if cluster_of[seed] != usize::MAX {
            continue;
        }
        let id = clusters.len();
        cluster_of[seed] = id;
        let mut members = vec![seed];
        let mut next = 0;
        while next < members.len() {
            let p = points[members[next]];
            next += 1;
            let hits = tree
                .query(&p)
                .within::<SquaredEuclidean<f32>>(radius_m * radius_m)
                .unsorted()
                .execute();
            for hit in hits {
                let j = usize::try_from(hit.item).unwrap_or(usize::MAX);
                if j < points.len() && cluster_of[j] == usize::MAX {
                    cluster_of[j] = id;
                    members.push(j);
                }
            }
        }
        clusters.push(members);
    }
    clusters
}
