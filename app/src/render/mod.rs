//! The 3D view: cameras, the per-frame scene (point clouds, Ego Trajectory, World Flow ghosts,
//! end-effector marker), its wgpu pipelines, and headless offscreen rendering (`umr render`).

#[cfg(not(target_arch = "wasm32"))]
pub mod bench;
pub mod camera;
pub mod gpu;
pub mod offscreen;
pub mod scene;
