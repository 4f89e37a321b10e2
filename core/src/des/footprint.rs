//! Where an object lies at a pose: its footprint on the table (the box of its points in the
//! table's `(u, v)` coordinates, its lowest and highest point above the table, how many of its
//! points fall off the table's extent), and the distance from a point to it. The placement
//! checks, the clearance raise and the support test all read footprints.

use nalgebra::{Point3, Vector3};

use super::objects::SceneObject;
use crate::cloud::TablePlane;
use crate::geometry::Pose;
use crate::geometry::point_frames::{point_f64, vector_f64};

/// Where an object's points lie relative to the table at one pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Footprint {
    /// Low corner of their box in table coordinates `(u, v)`.
    pub lo: [f64; 2],
    /// High corner.
    pub hi: [f64; 2],
    /// Height (m) of the lowest point above the table.
    pub low_m: f64,
    /// Height (m) of the highest point.
    pub top_m: f64,
    /// Points outside the table's extent.
    pub outside: usize,
}

impl Footprint {
    /// The footprint of `object`'s points at `world_from_obj` on `table`.
    #[must_use]
    pub fn of(object: &SceneObject, world_from_obj: &Pose, table: &TablePlane) -> Self {
        let mut out = Self {
            lo: [f64::INFINITY; 2],
            hi: [f64::NEG_INFINITY; 2],
            low_m: f64::INFINITY,
            top_m: f64::NEG_INFINITY,
            outside: 0,
        };
        for q in &object.obj_points {
            let w = world_from_obj * point_f64(*q);
            let c = table.plane_coordinates(&w.coords);
            for a in 0..2 {
                out.lo[a] = out.lo[a].min(c[a]);
                out.hi[a] = out.hi[a].max(c[a]);
            }
            let h = table.height_m(&w.coords);
            out.low_m = out.low_m.min(h);
            out.top_m = out.top_m.max(h);
            out.outside += usize::from(!table.covers(&w.coords));
        }
        out
    }

    /// Whether table coordinates `uv` lie within the box grown by `margin_m` (strictly).
    #[must_use]
    pub fn covers(&self, uv: &nalgebra::Vector2<f64>, margin_m: f64) -> bool {
        (0..2).all(|a| uv[a] > self.lo[a] - margin_m && uv[a] < self.hi[a] + margin_m)
    }

    /// Whether two boxes come closer than `gap_m`.
    #[must_use]
    pub fn overlaps(&self, other: &Self, gap_m: f64) -> bool {
        (0..2).all(|k| self.lo[k] - gap_m < other.hi[k] && other.lo[k] - gap_m < self.hi[k])
    }
}

/// Distance (m) from `p` to the nearest point of `object` at pose `world_from_obj`.
#[must_use]
pub fn distance_to_object(object: &SceneObject, world_from_obj: &Pose, p: &Vector3<f64>) -> f64 {
    let local = world_from_obj.inverse() * Point3::from(*p);
    object
        .obj_points
        .iter()
        .map(|q| (vector_f64(*q) - local.coords).norm())
        .fold(f64::INFINITY, f64::min)
}
