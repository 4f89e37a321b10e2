//! Point clouds, whatever they belong to: bounds, the sampling spacing, Euclidean clusters, a
//! spatial order, voxel downsampling, the support plane a scene stands on, and exact
//! nearest-neighbour search. Segmentation and the Data-Efficient
//! Strategy both build on this layer; it knows nothing of episodes.
//!
//! The search answers one question fast, "how far is the nearest point of this cloud": a
//! uniform [`cell_grid::CellGrid`] settles the queries that land near the cloud and a
//! [`box_tree::BoxTree`] of tight boxes the rest; [`nearest::CloudTree`] combines them. Every
//! answer is exact (the tests compare them with brute force).

pub mod bounds;
pub mod box_tree;
pub mod cell_grid;
pub mod clusters;
pub mod nearest;
pub mod spacing;
pub mod spatial_order;
pub mod table_plane;
pub mod voxel;

pub use bounds::bounding_box;
pub use clusters::euclidean_clusters;
pub use nearest::CloudTree;
pub use spacing::median_spacing_m;
pub use table_plane::TablePlane;
