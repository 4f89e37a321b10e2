//! Nearest-neighbour distances in one cloud, built once and asked many times (the segmentation
//! teacher builds one per frame and reuses it for every temporal offset and cue; its co-motion
//! evidence asks two nearest distances per point and offset, about 42 M for a 222 × 8192
//! episode). The questions go first to a uniform [`CellGrid`] (one
//! ring of cells around the query), which settles most queries that land near the cloud, and
//! the rest, which lie centimetres off it, to a [`BoxTree`] of tight boxes, which prunes such
//! queries better than split planes do. A question may come with a bound ("the distance, if a
//! point is nearer than this"), which both answer faster for a far query; the cues' radius
//! questions are such. Every answer is exact: the tests compare them with brute force.

use super::box_tree::BoxTree;
use super::cell_grid::{CellGrid, MAX_RING};
use super::spacing::spacing_with_tree;

/// Cell side of the grid, in multiples of the cloud's median sampling spacing: a cell of a
/// sampled surface then holds about `CELL_SPACINGS²` points.
const CELL_SPACINGS: f32 = 3.0;
/// At most this many grid cells per point (the cell grows to keep within it).
const MAX_CELLS_PER_POINT: f32 = 4.0;
/// Points sampled to estimate the spacing.
const SPACING_SAMPLES: usize = 256;

/// A cloud with its box tree and cell grid.
pub struct CloudTree {
    grid: Option<CellGrid>,
    boxes: Option<BoxTree>,
    len: usize,
}

impl CloudTree {
    /// Build the box tree and grid of `points` (an empty cloud, or one with a point that is
    /// not finite, gives a tree that finds nothing).
    #[must_use]
    pub fn new(points: &[[f32; 3]]) -> Self {
        let boxes = BoxTree::new(points);
        let grid = boxes
            .as_ref()
            .and_then(|boxes| spacing_with_tree(boxes, points, SPACING_SAMPLES))
            .filter(|&s| s > 0.0)
            .and_then(|s| CellGrid::new(points, CELL_SPACINGS * s, MAX_CELLS_PER_POINT));
        Self {
            grid,
            len: if boxes.is_some() { points.len() } else { 0 },
            boxes,
        }
    }

    /// The cell side (m) of the grid, if the cloud has one.
    #[must_use]
    pub fn cell_m(&self) -> Option<f32> {
        self.grid.as_ref().map(CellGrid::cell_m)
    }

    /// Number of points in the tree.
    #[must_use]
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether the tree holds no point.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.boxes.is_none() || self.len == 0
    }

    /// Euclidean distance (m) from `p` to the nearest point of the cloud; `f32::INFINITY` when
    /// the cloud is empty.
    ///
    /// ```
    /// use umr_core::cloud::nearest::CloudTree;
    /// let tree = CloudTree::new(&[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]);
    /// assert!((tree.nearest_distance_m([0.9, 0.0, 0.0]) - 0.1).abs() < 1e-6);
    /// ```
    #[must_use]
    pub fn nearest_distance_m(&self, p: [f32; 3]) -> f32 {
        self.nearest_distance_sq_below(p, f32::INFINITY).sqrt()
    }

    /// The nearest distances (m) from `p` and from `q` at once, each as
    /// [`Self::nearest_distance_m`] gives it; cheaper than two questions when the points are
    /// close together.
    #[must_use]
    pub fn nearest_pair_m(&self, p: [f32; 3], q: [f32; 3]) -> (f32, f32) {
        let Some(grid) = &self.grid else {
            return (self.nearest_distance_m(p), self.nearest_distance_m(q));
        };
        let (on_p, on_q) = grid.nearest_pair_sq(p, q, MAX_RING);
        let finish = |point: [f32; 3], answer: Result<f32, f32>| match answer {
            Ok(sq) => sq.sqrt(),
            Err(upper_sq) => self
                .boxes
                .as_ref()
                .map_or(f32::INFINITY, |b| {
                    b.nearest_distance_sq_below(point, upper_sq)
                })
                .sqrt(),
        };
        (finish(p, on_p), finish(q, on_q))
    }

    /// An upper bound of the squared nearest distance from `p`, found cheaply (the nearest
    /// point of its grid cell); `f32::INFINITY` where there is none.
    #[must_use]
    pub fn nearest_upper_sq(&self, p: [f32; 3]) -> f32 {
        self.grid
            .as_ref()
            .map_or(f32::INFINITY, |g| g.own_cell_sq(p))
    }

    /// `min(d², bound_sq)` for the distance d from `p` to the nearest point of the cloud:
    /// the exact squared distance when a point lies nearer than `sqrt(bound_sq)`, else
    /// `bound_sq`. A bounded question is cheaper than an unbounded one for a query far from
    /// the cloud. `bound_sq` for an empty cloud.
    ///
    /// ```
    /// use umr_core::cloud::nearest::CloudTree;
    /// let tree = CloudTree::new(&[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]);
    /// assert!((tree.nearest_distance_sq_below([0.9, 0.0, 0.0], 1.0) - 0.01).abs() < 1e-6);
    /// assert_eq!(tree.nearest_distance_sq_below([0.5, 3.0, 0.0], 4.0), 4.0);
    /// ```
    #[must_use]
    pub fn nearest_distance_sq_below(&self, p: [f32; 3], bound_sq: f32) -> f32 {
        let upper_sq = match self
            .grid
            .as_ref()
            .map(|g| g.nearest_distance_sq_below(p, MAX_RING, bound_sq))
        {
            Some(Ok(sq)) => return sq,
            Some(Err(upper_sq)) => upper_sq,
            None => bound_sq,
        };
        match &self.boxes {
            Some(boxes) => boxes.nearest_distance_sq_below(p, upper_sq),
            None => bound_sq,
        }
    }
}

impl CloudTree {
    /// Distance (m) to the nearest point if one lies within `radius_m` (strictly nearer),
    /// else `None`: a bounded search, much faster than [`Self::nearest_distance_m`] for
    /// points far from the cloud.
    ///
    /// ```
    /// use umr_core::cloud::nearest::CloudTree;
    /// let tree = CloudTree::new(&[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]);
    /// assert!((tree.nearest_within_m([0.9, 0.0, 0.0], 0.2).unwrap() - 0.1).abs() < 1e-6);
    /// assert!(tree.nearest_within_m([0.5, 0.0, 0.0], 0.2).is_none());
    /// ```
    #[must_use]
    pub fn nearest_within_m(&self, p: [f32; 3], radius_m: f32) -> Option<f32> {
        let bound_sq = radius_m * radius_m;
        let d_sq = self.nearest_distance_sq_below(p, bound_sq);
        (d_sq < bound_sq).then(|| d_sq.sqrt())
    }
}

/// The nearest-neighbour distance by brute force (the reference the tree is tested against).
#[must_use]
pub fn brute_force_nearest_distance_m(points: &[[f32; 3]], p: [f32; 3]) -> f32 {
    points
        .iter()
        .map(|q| {
            let d = [q[0] - p[0], q[1] - p[1], q[2] - p[2]];
            d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
        })
        .fold(f32::INFINITY, f32::min)
        .sqrt()
}
