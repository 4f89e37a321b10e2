//! `umr flow FILE --frame T --horizon H [--json]`: the UMR chunk at one frame.

use std::fmt::Write as _;
use std::path::Path;

use serde::Serialize;
use umr_core::episode::read_npz_file;
use umr_core::error::InFile;
use umr_core::geometry::se3::to_rows;
use umr_core::geometry::{PoseDistance, UmrChunk};

use crate::AppError;

/// The JSON object `umr flow --json` prints.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FlowReport {
    /// Frame `t`.
    pub frame: usize,
    /// Horizon `H`.
    pub horizon: usize,
    /// `W T_{E,t}`, 4×4 row-major.
    pub world_from_ee: [[f64; 4]; 4],
    /// `E_t T_{E,t+k}`, k = 1..H.
    pub ego_trajectory: Vec<[[f64; 4]; 4]>,
    /// `Δ^W T_{E,t→t+k}`, k = 1..H.
    pub world_flow: Vec<[[f64; 4]; 4]>,
    /// Ego 10-D actions (gripper of frame t+k).
    pub ego_actions: Vec<[f64; 10]>,
    /// `Φ_C` of the ego actions.
    pub world_actions: Vec<[f64; 10]>,
    /// Largest disagreement between `C⁻¹ Δ^W T C` and the Ego Trajectory.
    pub conjugation_residual: PoseDistance,
}

impl FlowReport {
    /// The report of a chunk.
    #[must_use]
    pub fn of(chunk: &UmrChunk) -> Self {
        Self {
            frame: chunk.frame,
            horizon: chunk.horizon,
            world_from_ee: to_rows(&chunk.world_from_ee),
            ego_trajectory: chunk.ego_trajectory.iter().map(to_rows).collect(),
            world_flow: chunk.world_flow.iter().map(to_rows).collect(),
            ego_actions: chunk
                .ego_actions
                .iter()
                .map(umr_core::geometry::Action::to_vector)
                .collect(),
            world_actions: chunk
                .world_actions
                .iter()
                .map(umr_core::geometry::Action::to_vector)
                .collect(),
            conjugation_residual: chunk.conjugation_residual,
        }
    }
}

/// Compute the chunk at `frame` with `horizon` for the episode at `path`.
pub fn flow_report(path: &Path, frame: usize, horizon: usize) -> Result<FlowReport, AppError> {
    let episode = read_npz_file(path)?;
    let chunk = UmrChunk::new(episode.world_from_ee(), episode.gripper(), frame, horizon)
        .map_err(|error| InFile::new(path.display(), error))?;
    let mut report = FlowReport::of(&chunk);
    // Print C exactly as stored in the file, not as recomposed from its quaternion.
    if let Some(m) = episode.ee_pose_matrices().get(frame) {
        report.world_from_ee = std::array::from_fn(|r| std::array::from_fn(|c| m[(r, c)]));
    }
    Ok(report)
}

/// The report as pretty JSON or a short text.
pub fn render(report: &FlowReport, json: bool) -> Result<String, AppError> {
    if json {
        return Ok(serde_json::to_string_pretty(report)?);
    }
    let mut out = String::new();
    let t = report.world_from_ee;
    let _ = writeln!(out, "frame {} horizon {}", report.frame, report.horizon);
    let _ = writeln!(
        out,
        "world_from_ee translation [{:.4}, {:.4}, {:.4}] m",
        t[0][3], t[1][3], t[2][3]
    );
    for (k, (ego, world)) in report
        .ego_actions
        .iter()
        .zip(&report.world_actions)
        .enumerate()
    {
        let _ = writeln!(
            out,
            "k={:>3}  ego t=[{:+.4}, {:+.4}, {:+.4}]  world t=[{:+.4}, {:+.4}, {:+.4}]  gripper {:.2}",
            k + 1,
            ego[0],
            ego[1],
            ego[2],
            world[0],
            world[1],
            world[2],
            ego[9]
        );
    }
    let _ = writeln!(
        out,
        "conjugation residual {:.3e} m, {:.3e} rad",
        report.conjugation_residual.translation_m, report.conjugation_residual.rotation_rad
    );
    Ok(out)
}
