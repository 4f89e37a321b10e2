//! Motion-aware segmentation (paper Section III-B.1, eqs. 6–8): the offline teacher that finds
//! the interaction-relevant foreground of every frame from the whole episode.
//!
//! For a point `x ∈ X_t` expressed in `E_t` and an offset k, the co-moving residual `d_mov` is
//! its nearest-neighbour distance to `X_{t+k}` (in `E_{t+k}`) and the world-static residual
//! `d_sta` that of `(Δ^{E_t} T_{E,t→t+k})⁻¹ x` (eq. 6). The co-motion evidence
//! `g = agg_k w_{t,k} (d_sta − d_mov) / (d_sta + d_mov + ε)` (eq. 7, [`comotion`]) becomes the
//! cue `e_mov`; approach, contact and tool-sweep cues come from the gripper's carries
//! ([`cues`], the sweep's static targets from [`targets`]); they fuse into `q = 1 − Π_r (1 − e_r)` (eq. 8). [`teacher`] runs it all,
//! [`evaluation`] scores it against per-point labels. The nearest-neighbour questions go to
//! [`crate::cloud::nearest::CloudTree`], one per frame.

pub mod comotion;
pub mod config;
pub mod cues;
pub mod evaluation;
pub mod targets;
pub mod teacher;

pub use config::{Aggregation, TeacherConfig};
pub use evaluation::{LabelRoles, PhaseScores, SegmentationScores, evaluate};
pub use teacher::{Segmentation, SegmentationError, TeacherRun, segment};
