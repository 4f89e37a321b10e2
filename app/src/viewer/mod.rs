//! The viewer: its state (no drawing), the panels that show and edit it, the 3D view on wgpu,
//! and the native runner. Each panel is a struct with its own state and a `ui` method.

pub mod app;
pub mod controls_panel;
pub mod dataset_panel;
pub mod des_panel;
pub mod foreground_panel;
pub mod inbox;
#[cfg(not(target_arch = "wasm32"))]
pub mod native;
pub mod picking;
pub mod plots_panel;
pub mod policy_panel;
pub mod policy_source;
pub mod recent;
pub mod robot_panel;
pub mod segment_job;
pub mod state;
pub mod timeline_panel;
pub mod top_bar;
pub mod view3d;
pub mod view_panel;

pub use app::ViewerApp;
pub use state::ViewerState;
