//! The UMR geometry of the paper's Sections III-A and III-B.3, in double precision on nalgebra.
//!
//! Frames: `W` the world, `E_t` the end-effector at frame `t`. `W T_{E,t}` (`world_from_ee`)
//! maps points from the end-effector frame at `t` to the world; `C = W T_{E,t}` is the current
//! pose of a chunk. Frames are 0-based and a chunk at `t` covers `t+1 ..= t+H`.

pub mod action10;
pub mod attachment_residual;
pub mod conjugation;
pub mod ego_trajectory;
pub mod horizon;
pub mod plane;
pub mod point_frames;
pub mod rot6d;
pub mod se3;
pub mod umr_chunk;
pub mod world_flow;

pub use action10::Action;
pub use se3::{Pose, PoseDistance};
pub use umr_chunk::UmrChunk;
