//! Exact nearest-neighbour distances over a uniform grid of cells, for the queries that land
//! near the cloud (most of the teacher's: a point that rides with the end-effector, or one on
//! a surface that slides along itself).
//!
//! The cloud's bounding box is cut into cubic cells of side `h`; the points are sorted by cell
//! (counting sort) and stored cell after cell, so that a cell is one contiguous run of a few
//! points scanned by brute force. A query at `p` in cell `c` scans `c`, then the cells at
//! Chebyshev ring 1, 2, … around it, skipping a cell whose box is farther than the best
//! distance `d` found so far (in ring 1, a neighbour across a face of `c` farther than `d` is
//! not even looked up). After ring `r` every point left unscanned lies outside the block of
//! cells `c ± r`, so at least
//!
//! ```text
//! b_r = min_a min(p_a − lo_a(c_a − r), hi_a(c_a + r) − p_a)  ≥  r·h
//! ```
//!
//! away (a side of the block on the grid's edge has no points beyond it and does not count).
//! Once `d ≤ b_r`, `d` is the exact nearest distance; `d ≤ r·h` settles it without computing
//! `b_r`. A query may carry a bound ("the distance, or the bound when no point is nearer"),
//! which starts `d` at the bound. A query that is not settled after [`MAX_RING`] rings, or
//! that falls outside the grid, is left to a [`super::box_tree::BoxTree`] with the best
//! distance seen as its starting bound. The cell side is a few times the cloud's sampling
//! spacing, so that a cell holds a handful of points (about 3 on the shared episodes), and the
//! number of cells stays within a small multiple of the number of points.

/// The smallest squared distance from `p` to `points`, or `best` if none is nearer.
#[inline]
fn min_sq(points: &[[f32; 3]], p: [f32; 3], best: f32) -> f32 {
    let mut min = best;
    for q in points {
        let (dx, dy, dz) = (q[0] - p[0], q[1] - p[1], q[2] - p[2]);
        let d = dx * dx + dy * dy + dz * dz;
        min = if d < min { d } else { min };
    }
    min
}

/// Rings searched before a query is left to the box tree.
pub const MAX_RING: i64 = 1;

/// The neighbour offsets along one axis, below, own, above.
const STEPS: [i64; 3] = [-1, 0, 1];

/// Points sorted into the cells of a uniform grid.
#[derive(Debug, Clone)]
pub struct CellGrid {
    origin: [f32; 3],
    cell_m: f32,
    inv_cell: f32,
    dims: [i64; 3],
    /// `starts[c]..starts[c + 1]` are the points of cell `c` (x fastest, then y, then z).
    starts: Vec<u32>,
    /// The points, cell after cell.
    points: Vec<[f32; 3]>,
}

impl CellGrid {
    /// Sort `points` into cells of side about `cell_m` (enlarged so that there are at most
    /// `max_cells_per_point` cells per point). `None` for an empty cloud, a non-finite point
    /// or a cell side that is not positive.
    #[must_use]
    pub fn new(points: &[[f32; 3]], cell_m: f32, max_cells_per_point: f32) -> Option<Self> {
        if points.is_empty()
            || !cell_m.is_finite()
            || cell_m <= 0.0
            || u32::try_from(points.len()).is_err()
        {
            return None;
        }
        let mut lo = [f32::INFINITY; 3];
        let mut hi = [f32::NEG_INFINITY; 3];
        for p in points {
            for a in 0..3 {
                if !p[a].is_finite() {
                    return None;
                }
                lo[a] = lo[a].min(p[a]);
                hi[a] = hi[a].max(p[a]);
            }
        }
        let extent = [hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]];
        #[allow(clippy::cast_precision_loss)]
        let max_cells = (max_cells_per_point * points.len() as f32).max(1.0);
        let mut cell_m = cell_m;
        let dims_for = |h: f32| extent.map(|e| (e / h).floor() + 1.0);
        while dims_for(cell_m).iter().product::<f32>() > max_cells {
            cell_m *= 1.25;
        }
        // At most `max_cells` cells in all, so each count fits comfortably.
        #[allow(clippy::cast_possible_truncation)]
        let dims = dims_for(cell_m).map(|d| d as i64);
        let inv_cell = 1.0 / cell_m;
        let cells = usize::try_from(dims[0] * dims[1] * dims[2]).ok()?;
        let cell_of = |p: &[f32; 3]| -> usize {
            let c = (0..3).map(|a| {
                #[allow(clippy::cast_possible_truncation)]
                let c = ((p[a] - lo[a]) * inv_cell).floor() as i64;
                c.clamp(0, dims[a] - 1)
            });
            let c: Vec<i64> = c.collect();
            usize::try_from(c[0] + dims[0] * (c[1] + dims[1] * c[2])).unwrap_or(0)
        };
        let keys: Vec<usize> = points.iter().map(cell_of).collect();
        let mut starts = vec![0u32; cells + 1];
        for &k in &keys {
            starts[k + 1] += 1;
        }
        for c in 0..cells {
            starts[c + 1] += starts[c];
        }
        let mut fill = starts.clone();
        let mut sorted = vec![[0.0; 3]; points.len()];
        for (p, &k) in points.iter().zip(&keys) {
            let slot = fill[k] as usize;
            fill[k] += 1;
            sorted[slot] = *p;
        }
        Some(Self {
            origin: lo,
            cell_m,
            inv_cell,
            dims,
            starts,
            points: sorted,
        })
    }

    /// The cell side (m) actually used.
    #[must_use]
    pub fn cell_m(&self) -> f32 {
        self.cell_m
    }

    /// Squared distance from `p` to the nearest point in cell `index`, or `best` if none is
    /// nearer.
    #[inline]
    fn scan(&self, index: usize, p: [f32; 3], best: f32) -> f32 {
        let (start, end) = (self.starts[index] as usize, self.starts[index + 1] as usize);
        min_sq(&self.points[start..end], p, best)
    }

    /// The cell index of `p`, or `None` outside the grid (or not finite).
    #[inline]
    fn cell_index(&self, p: [f32; 3]) -> Option<[i64; 3]> {
        let mut c = [0i64; 3];
        for a in 0..3 {
            let u = (p[a] - self.origin[a]) * self.inv_cell;
            if !(u >= 0.0 && u < self.dims[a] as f32) {
                return None;
            }
            // u ≥ 0 here, so truncation is the floor (and needs no libm call).
            #[allow(clippy::cast_possible_truncation)]
            let ca = (u as i64).min(self.dims[a] - 1);
            c[a] = ca;
        }
        Some(c)
    }

    #[inline]
    fn linear(&self, c: [i64; 3]) -> usize {
        usize::try_from(c[0] + self.dims[0] * (c[1] + self.dims[1] * c[2])).unwrap_or(0)
    }

    /// An upper bound of the squared nearest distance from `p`, found cheaply: the nearest
    /// point of `p`'s own cell (`f32::INFINITY` when that cell is empty or `p` lies outside
    /// the grid).
    #[must_use]
    pub fn own_cell_sq(&self, p: [f32; 3]) -> f32 {
        self.cell_index(p).map_or(f32::INFINITY, |c| {
            self.scan(self.linear(c), p, f32::INFINITY)
        })
    }

    /// Scan the 26 cells around cell `c` that can hold a point nearer to `p` than `best`
    /// (squared), and return the new best. Along each axis only a neighbour whose slab is
    /// nearer than the best distance so far can, so for a query well inside its cell there is
    /// none to scan.
    #[inline]
    fn scan_ring_one(&self, c: [i64; 3], p: [f32; 3], mut best: f32) -> f32 {
        // Per axis, the squared gap to the neighbour below, the own slab (0) and above, and
        // whether each can hold a nearer point.
        let mut gaps = [[0.0f32; 3]; 3];
        let mut open = [[false, true, false]; 3];
        for a in 0..3 {
            let low = p[a] - (self.origin[a] + c[a] as f32 * self.cell_m);
            let high = (self.origin[a] + (c[a] + 1) as f32 * self.cell_m) - p[a];
            gaps[a] = [low * low, 0.0, high * high];
            open[a][0] = c[a] > 0 && gaps[a][0] < best;
            open[a][2] = c[a] + 1 < self.dims[a] && gaps[a][2] < best;
        }
        for z in 0..3 {
            if !open[2][z] {
                continue;
            }
            for y in 0..3 {
                let gzy = gaps[2][z] + gaps[1][y];
                if !open[1][y] || gzy >= best {
                    continue;
                }
                for x in 0..3 {
                    if !open[0][x] || (x, y, z) == (1, 1, 1) || gzy + gaps[0][x] >= best {
                        continue;
                    }
                    let cell = [c[0] + STEPS[x], c[1] + STEPS[y], c[2] + STEPS[z]];
                    best = self.scan(self.linear(cell), p, best);
                }
            }
        }
        best
    }

    /// The exact nearest-neighbour distance (m) from `p` when the grid settles it within
    /// [`MAX_RING`] rings, else `None` (also for a point outside the grid or not finite).
    ///
    /// ```
    /// use umr_core::cloud::cell_grid::CellGrid;
    /// let grid = CellGrid::new(&[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]], 0.25, 8.0).unwrap();
    /// let d = grid.nearest_distance_m([0.02, 0.1, 0.0]).unwrap();
    /// assert!((d - 0.0104f32.sqrt()).abs() < 1e-6);
    /// // A query whose own cell is empty is left to the box tree.
    /// assert!(grid.nearest_distance_m([0.9, 0.0, 0.0]).is_none());
    /// ```
    #[must_use]
    pub fn nearest_distance_m(&self, p: [f32; 3]) -> Option<f32> {
        self.nearest_distance_sq(p, MAX_RING).ok().map(f32::sqrt)
    }

    /// The squared nearest-neighbour distance from `p` searching at most `max_ring` rings:
    /// `Ok(exact)`, or `Err(upper)` with the smallest squared distance seen (an upper bound
    /// of the answer; `f32::INFINITY` for a point outside the grid or not finite).
    ///
    /// # Errors
    /// `Err` when the rings searched do not settle the answer.
    pub fn nearest_distance_sq(&self, p: [f32; 3], max_ring: i64) -> Result<f32, f32> {
        self.nearest_distance_sq_below(p, max_ring, f32::INFINITY)
    }

    /// [`Self::nearest_distance_sq`] of the question "the squared nearest distance, or
    /// `bound_sq` when no point is nearer": `Ok(min(d², bound_sq))` when the rings searched
    /// settle it, else `Err(upper)` with `upper ≥ min(d², bound_sq)` the smallest value seen.
    /// A finite bound prunes cells from the start and settles a far query as soon as the
    /// block searched is wider than the bound.
    ///
    /// # Errors
    /// `Err` when the rings searched do not settle the answer.
    pub fn nearest_distance_sq_below(
        &self,
        p: [f32; 3],
        max_ring: i64,
        bound_sq: f32,
    ) -> Result<f32, f32> {
        // Outside the grid, or NaN: the tree answers.
        let Some(c) = self.cell_index(p) else {
            return Err(bound_sq);
        };
        let best = self.scan(self.linear(c), p, bound_sq);
        self.settle(c, p, best, max_ring)
    }

    /// Two unbounded questions at once, [`Self::nearest_distance_sq`] of `p` and of `q`: when
    /// both fall in the same cell, that cell is scanned once for both.
    ///
    /// # Errors
    /// Each `Err` as for [`Self::nearest_distance_sq`].
    pub fn nearest_pair_sq(
        &self,
        p: [f32; 3],
        q: [f32; 3],
        max_ring: i64,
    ) -> (Result<f32, f32>, Result<f32, f32>) {
        match (self.cell_index(p), self.cell_index(q)) {
            (Some(cp), Some(cq)) if cp == cq => {
                let index = self.linear(cp);
                let (start, end) = (self.starts[index] as usize, self.starts[index + 1] as usize);
                let cell = &self.points[start..end];
                let (bp, bq) = (
                    min_sq(cell, p, f32::INFINITY),
                    min_sq(cell, q, f32::INFINITY),
                );
                (
                    self.settle(cp, p, bp, max_ring),
                    self.settle(cq, q, bq, max_ring),
                )
            }
            _ => (
                self.nearest_distance_sq(p, max_ring),
                self.nearest_distance_sq(q, max_ring),
            ),
        }
    }

    /// The search after `p`'s own cell `c` gave `best`: the rings, then whether they settle.
    #[inline]
    fn settle(&self, c: [i64; 3], p: [f32; 3], mut best: f32, max_ring: i64) -> Result<f32, f32> {
        let index = |c: [i64; 3]| self.linear(c);
        if best == f32::INFINITY {
            // An empty cell: most such queries lie well off the cloud, where one ring rarely
            // settles them.
            return Err(best);
        }
        // Distance from p to the low and high face of its own cell, per axis.
        let low_face = |a: usize| p[a] - (self.origin[a] + c[a] as f32 * self.cell_m);
        let high_face = |a: usize| (self.origin[a] + (c[a] + 1) as f32 * self.cell_m) - p[a];
        // Every point outside the block c ± ring is at least this far away.
        let block_bound = |ring: i64| {
            let reach = ring as f32 * self.cell_m;
            let mut bound = f32::INFINITY;
            for (a, &ca) in c.iter().enumerate() {
                if ca - ring > 0 {
                    bound = bound.min(low_face(a) + reach);
                }
                if ca + ring < self.dims[a] - 1 {
                    bound = bound.min(high_face(a) + reach);
                }
            }
            bound
        };
        if max_ring >= 1 {
            best = self.scan_ring_one(c, p, best);
            // The block c ± 1 reaches at least one cell beyond p's own on every side (up to
            // rounding, which the 0.1 % covers): most answers are settled without the exact
            // bound.
            let settled = 0.999 * self.cell_m;
            if best <= settled * settled {
                return Ok(best);
            }
            let bound = block_bound(1);
            if best <= bound * bound {
                return Ok(best);
            }
        }
        for ring in 2..=max_ring {
            let h = self.cell_m;
            // Gap along axis a between p and the cells at offset o (|o| ≤ ring).
            let gap = |a: usize, o: i64| -> f32 {
                match o.cmp(&0) {
                    std::cmp::Ordering::Less => low_face(a) + (-o - 1) as f32 * h,
                    std::cmp::Ordering::Equal => 0.0,
                    std::cmp::Ordering::Greater => high_face(a) + (o - 1) as f32 * h,
                }
            };
            for oz in -ring..=ring {
                let z = c[2] + oz;
                if z < 0 || z >= self.dims[2] {
                    continue;
                }
                let gz = gap(2, oz);
                let gz2 = gz * gz;
                if gz2 >= best {
                    continue;
                }
                for oy in -ring..=ring {
                    let y = c[1] + oy;
                    if y < 0 || y >= self.dims[1] {
                        continue;
                    }
                    let gy = gap(1, oy);
                    let gzy2 = gz2 + gy * gy;
                    if gzy2 >= best {
                        continue;
                    }
                    let on_shell_zy = oz.abs() == ring || oy.abs() == ring;
                    for ox in -ring..=ring {
                        // Only the shell of this ring: the inside was scanned before.
                        if !on_shell_zy && ox.abs() != ring {
                            continue;
                        }
                        let x = c[0] + ox;
                        if x < 0 || x >= self.dims[0] {
                            continue;
                        }
                        let gx = gap(0, ox);
                        if gzy2 + gx * gx >= best {
                            continue;
                        }
                        best = self.scan(index([x, y, z]), p, best);
                    }
                }
            }
            let bound = block_bound(ring);
            if best <= bound * bound {
                return Ok(best);
            }
        }
        Err(best)
    }
}
