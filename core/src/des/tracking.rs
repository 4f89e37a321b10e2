//! The objects' poses over the source demonstration. An object is static until a carry (a
//! closed run of the gripper) grasps it, the object nearest the grip site at the closing if
//! within [`DesConfig::grasp_reach_m`]; then it rides with the end-effector,
//! `H_t = W T_{E,t} · W T_{E,c}⁻¹ · H_c`, and after the opening it stays where it was at the last
//! held frame.

use super::config::DesConfig;
use super::footprint::distance_to_object;
use super::objects::SceneObject;
use crate::episode::Episode;
use crate::episode::gripper::closed_runs;

/// A closed-gripper run `[close, open)` and what it holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Carry {
    /// First closed frame.
    pub close: usize,
    /// First open frame after it (the frame count if it never opens).
    pub open: usize,
    /// The object grasped, if one was within reach.
    pub object: Option<usize>,
}

/// Assign each carry its object and fill the objects' source poses.
pub fn track(episode: &Episode, objects: &mut [SceneObject], config: &DesConfig) -> Vec<Carry> {
    let world_from_ee = episode.world_from_ee();
    let t_count = episode.frames();
    let mut out = Vec::new();
    for run in closed_runs(episode.gripper()) {
        let (close, open) = (run.close, run.open);
        let grip = world_from_ee[close].translation.vector;
        let object = objects
            .iter()
            .map(|o| (o.id, distance_to_object(o, &o.source_poses[close], &grip)))
            .filter(|&(_, d)| d <= config.grasp_reach_m)
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(id, _)| id);
        if let Some(j) = object {
            let at_close = objects[j].source_poses[close];
            let ee_from_obj = world_from_ee[close].inverse() * at_close;
            for (pose, ee) in objects[j].source_poses[close..open]
                .iter_mut()
                .zip(&world_from_ee[close..open])
            {
                *pose = ee * ee_from_obj;
            }
            if open > close && open < t_count {
                let released = objects[j].source_poses[open - 1];
                for pose in &mut objects[j].source_poses[open..] {
                    *pose = released;
                }
            }
        }
        out.push(Carry {
            close,
            open,
            object,
        });
    }
    out
}
