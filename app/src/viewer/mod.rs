//! The viewer: state (no drawing), the 3D view on wgpu, and the egui UI around them.

pub mod app;
pub mod des_panel;
pub mod inbox;
pub mod recent;
pub mod segment_job;
pub mod state;
pub mod view3d;

pub use app::ViewerApp;
pub use state::ViewerState;
