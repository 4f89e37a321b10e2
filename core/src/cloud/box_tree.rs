//! Exact nearest-neighbour distances for queries far from the cloud: a binary tree of tight
//! axis-aligned bounding boxes.
//!
//! A k-d tree bounds its cells by split planes, which leaves the cells on a sampled surface
//! far larger than the points in them, so a query a few centimetres off the surface visits
//! many of them. Here every node keeps the tight box of its points: the tree is built by
//! splitting at the median of the box's longest axis down to leaves of at most [`LEAF_SIZE`]
//! points, and a query descends nearer child first and skips any node whose box is at least
//! the best distance found so far away,
//!
//! ```text
//! dist²(p, box) = Σ_a max(lo_a − p_a, 0, p_a − hi_a)²  ≥  d²  ⇒  skip.
//! ```
//!
//! Nothing is skipped that could hold a nearer point, so the answer is exact. A query may start
//! from an upper bound already known (from a [`super::cell_grid::CellGrid`] search that did not
//! settle), which prunes from the first node on.

use super::bounds::bounding_box;

/// Most points in a leaf (64: the fastest of 16, 32, 64, 96 and 128 on the shared episode; a
/// leaf is scanned eight points at a time).
pub const LEAF_SIZE: usize = 64;

#[derive(Debug, Clone, Copy)]
struct Node {
    lo: [f32; 3],
    hi: [f32; 3],
    /// A leaf: its first point; an inner node: its first child (the second follows it).
    first: u32,
    /// Points of a leaf; 0 for an inner node.
    count: u32,
}

/// A tree of tight bounding boxes over a cloud.
#[derive(Debug, Clone)]
pub struct BoxTree {
    nodes: Vec<Node>,
    xs: Vec<f32>,
    ys: Vec<f32>,
    zs: Vec<f32>,
}

#[inline]
fn box_distance_sq(lo: &[f32; 3], hi: &[f32; 3], p: [f32; 3]) -> f32 {
    let mut d = 0.0;
    for a in 0..3 {
        let g = (lo[a] - p[a]).max(p[a] - hi[a]).max(0.0);
        d += g * g;
    }
    d
}

/// The smallest squared distance from `p` to the points `(xs[j], ys[j], zs[j])`, or `best` if
/// none is nearer: eight independent minima, so that the loop vectorizes.
#[inline]
pub(crate) fn scan_min_sq(xs: &[f32], ys: &[f32], zs: &[f32], p: [f32; 3], best: f32) -> f32 {
    if xs.len() < 8 {
        // A grid cell holds a handful of points: no lanes to set up and fold.
        let mut min = best;
        for ((x, y), z) in xs.iter().zip(ys).zip(zs) {
            let (dx, dy, dz) = (x - p[0], y - p[1], z - p[2]);
            let d = dx * dx + dy * dy + dz * dz;
            min = if d < min { d } else { min };
        }
        return min;
    }
    let mut lanes = [best; 8];
    let chunks = xs
        .chunks_exact(8)
        .zip(ys.chunks_exact(8))
        .zip(zs.chunks_exact(8));
    for ((x, y), z) in chunks {
        for j in 0..8 {
            let (dx, dy, dz) = (x[j] - p[0], y[j] - p[1], z[j] - p[2]);
            let d = dx * dx + dy * dy + dz * dz;
            lanes[j] = if d < lanes[j] { d } else { lanes[j] };
        }
    }
    let mut min = lanes.iter().copied().fold(best, f32::min);
    for j in xs.len() - xs.len() % 8..xs.len() {
        let (dx, dy, dz) = (xs[j] - p[0], ys[j] - p[1], zs[j] - p[2]);
        min = min.min(dx * dx + dy * dy + dz * dz);
    }
    min
}

impl BoxTree {
    /// Build the tree of `points`; `None` for an empty cloud, a non-finite point, or more
    /// points than a `u32` counts.
    #[must_use]
    pub fn new(points: &[[f32; 3]]) -> Option<Self> {
        if points.is_empty()
            || u32::try_from(points.len()).is_err()
            || points.iter().any(|p| p.iter().any(|v| !v.is_finite()))
        {
            return None;
        }
        let mut sorted = points.to_vec();
        let mut nodes = Vec::with_capacity(2 * points.len() / LEAF_SIZE + 2);
        let (lo, hi) = bounding_box(&sorted);
        nodes.push(Node {
            lo,
            hi,
            first: 0,
            count: 0,
        });
        // (node, start, end) still to split.
        let mut pending = vec![(0usize, 0usize, sorted.len())];
        while let Some((node, start, end)) = pending.pop() {
            let (lo, hi) = (nodes[node].lo, nodes[node].hi);
            if end - start <= LEAF_SIZE {
                nodes[node].first = u32::try_from(start).ok()?;
                nodes[node].count = u32::try_from(end - start).ok()?;
                continue;
            }
            let axis = (0..3)
                .max_by(|&a, &b| (hi[a] - lo[a]).total_cmp(&(hi[b] - lo[b])))
                .unwrap_or(0);
            let mid = start + (end - start) / 2;
            sorted[start..end]
                .select_nth_unstable_by(mid - start, |p, q| p[axis].total_cmp(&q[axis]));
            let child = nodes.len();
            for (s, e) in [(start, mid), (mid, end)] {
                let (lo, hi) = bounding_box(&sorted[s..e]);
                nodes.push(Node {
                    lo,
                    hi,
                    first: 0,
                    count: 0,
                });
                pending.push((nodes.len() - 1, s, e));
            }
            nodes[node].first = u32::try_from(child).ok()?;
        }
        Some(Self {
            nodes,
            xs: sorted.iter().map(|p| p[0]).collect(),
            ys: sorted.iter().map(|p| p[1]).collect(),
            zs: sorted.iter().map(|p| p[2]).collect(),
        })
    }

    /// Squared distance from `p` to the nearest point, or `bound_sq` when no point is nearer
    /// than that (so `f32::INFINITY` asks for the plain nearest distance).
    #[must_use]
    pub fn nearest_distance_sq_below(&self, p: [f32; 3], bound_sq: f32) -> f32 {
        let mut best = bound_sq;
        // A depth-first stack of (node, its box distance²); the tree's depth is about
        // log2(N / LEAF_SIZE), so 64 entries never overflow.
        let mut stack = [(0u32, 0.0f32); 64];
        let mut top = 0usize;
        let root = &self.nodes[0];
        let root_d = box_distance_sq(&root.lo, &root.hi, p);
        if root_d >= best {
            return best;
        }
        stack[0] = (0, root_d);
        top += 1;
        while top > 0 {
            top -= 1;
            let (index, d) = stack[top];
            if d >= best {
                continue;
            }
            let node = &self.nodes[index as usize];
            if node.count > 0 {
                let start = node.first as usize;
                let end = start + node.count as usize;
                best = scan_min_sq(
                    &self.xs[start..end],
                    &self.ys[start..end],
                    &self.zs[start..end],
                    p,
                    best,
                );
                continue;
            }
            let (a, b) = (node.first, node.first + 1);
            let na = &self.nodes[a as usize];
            let nb = &self.nodes[b as usize];
            let da = box_distance_sq(&na.lo, &na.hi, p);
            let db = box_distance_sq(&nb.lo, &nb.hi, p);
            // Push the farther child first so the nearer one is searched first.
            let (near, d_near, far, d_far) = if da <= db {
                (a, da, b, db)
            } else {
                (b, db, a, da)
            };
            if d_far < best && top < stack.len() {
                stack[top] = (far, d_far);
                top += 1;
            }
            if d_near < best && top < stack.len() {
                stack[top] = (near, d_near);
                top += 1;
            }
        }
        best
    }

    /// The second smallest squared distance from `p` to the points (a point of the cloud
    /// queried at itself gets the distance to its nearest other point; a repeated point, 0);
    /// `f32::INFINITY` for a cloud of one point.
    ///
    /// ```
    /// use umr_core::cloud::box_tree::BoxTree;
    /// let tree = BoxTree::new(&[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [3.0, 0.0, 0.0]]).unwrap();
    /// assert_eq!(tree.second_nearest_sq([1.0, 0.0, 0.0]), 1.0);
    /// ```
    #[must_use]
    pub fn second_nearest_sq(&self, p: [f32; 3]) -> f32 {
        let (mut first, mut second) = (f32::INFINITY, f32::INFINITY);
        let mut stack = vec![0u32];
        while let Some(index) = stack.pop() {
            let node = &self.nodes[index as usize];
            if box_distance_sq(&node.lo, &node.hi, p) >= second {
                continue;
            }
            if node.count > 0 {
                let start = node.first as usize;
                for j in start..start + node.count as usize {
                    let (dx, dy, dz) = (self.xs[j] - p[0], self.ys[j] - p[1], self.zs[j] - p[2]);
                    let d = dx * dx + dy * dy + dz * dz;
                    if d < first {
                        second = first;
                        first = d;
                    } else if d < second {
                        second = d;
                    }
                }
                continue;
            }
            // Nearer child last, so that it is searched first.
            let (a, b) = (node.first, node.first + 1);
            let da = box_distance_sq(&self.nodes[a as usize].lo, &self.nodes[a as usize].hi, p);
            let db = box_distance_sq(&self.nodes[b as usize].lo, &self.nodes[b as usize].hi, p);
            if da <= db {
                stack.extend([b, a]);
            } else {
                stack.extend([a, b]);
            }
        }
        second
    }

    /// Euclidean distance (m) from `p` to the nearest point.
    ///
    /// ```
    /// use umr_core::cloud::box_tree::BoxTree;
    /// let tree = BoxTree::new(&[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]).unwrap();
    /// assert!((tree.nearest_distance_m([0.9, 0.5, 0.0]) - 0.26f32.sqrt()).abs() < 1e-6);
    /// ```
    #[must_use]
    pub fn nearest_distance_m(&self, p: [f32; 3]) -> f32 {
        self.nearest_distance_sq_below(p, f32::INFINITY).sqrt()
    }
}
