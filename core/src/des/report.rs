//! `des.json`, the record of an augmentation run: the source, and per written episode its file,
//! seed, the objects with their role (`carried`, `place_target`, `obstacle`), whether sampling
//! perturbs them, their centroid and perturbation `H'_obj H_obj⁻¹` (4×4, row-major), the
//! stages (half-open, with the object that owns them or `null`) and the draws rejected before it, by
//! reason; the outputs for which no draw was accepted; and those whose edited episode failed
//! its check (`umr augment --validate`), with the reason, and not written.

use std::collections::BTreeMap;

use serde::Serialize;

use super::roles::ObjectRole;
use super::stages::Stage;
use super::{Augmentation, Des};
use crate::geometry::se3::to_rows;

/// An object in `des.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ObjectReport {
    /// Object id.
    pub id: usize,
    /// What it is to the demonstration.
    pub role: ObjectRole,
    /// Whether sampling perturbs it.
    pub perturbed: bool,
    /// Centroid in the reference frame (world, m).
    pub centroid: [f64; 3],
    /// `H'_obj H_obj⁻¹`, 4×4 row-major.
    pub perturbation: [[f64; 4]; 4],
}

/// One written episode in `des.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EpisodeReport {
    /// File name written.
    pub file: String,
    /// Seed.
    pub seed: u64,
    /// Objects and their perturbations.
    pub objects: Vec<ObjectReport>,
    /// Stages.
    pub stages: Vec<Stage>,
    /// Rejected draws by reason.
    pub rejections: BTreeMap<String, usize>,
}

/// An output that found no acceptable perturbation.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FailedDraw {
    /// Its seed.
    pub seed: u64,
    /// Why.
    pub error: String,
}

/// The whole `des.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DesReport {
    /// The source demonstration, as named to the run.
    pub source: String,
    /// The episodes written, in order.
    pub episodes: Vec<EpisodeReport>,
    /// The outputs given up.
    pub failed: Vec<FailedDraw>,
    /// The outputs drawn and edited that failed their check, not written.
    pub dropped: Vec<FailedDraw>,
}

impl DesReport {
    /// An empty report of a run on `source`.
    #[must_use]
    pub fn new(source: impl Into<String>) -> Self {
        Self {
            source: source.into(),
            episodes: Vec::new(),
            failed: Vec::new(),
            dropped: Vec::new(),
        }
    }

    /// The entry of `augmentation` of `des`, written as `file`.
    #[must_use]
    pub fn episode(des: &Des, augmentation: &Augmentation, file: &str) -> EpisodeReport {
        EpisodeReport {
            file: file.to_string(),
            seed: augmentation.seed(),
            objects: des
                .scene()
                .objects
                .iter()
                .zip(augmentation.perturbations())
                .map(|(o, perturbation)| {
                    let c = o.world_from_obj.translation.vector;
                    ObjectReport {
                        id: o.id,
                        role: des.roles()[o.id],
                        perturbed: des.is_perturbed(o.id),
                        centroid: [c.x, c.y, c.z],
                        perturbation: to_rows(perturbation),
                    }
                })
                .collect(),
            stages: des.stages().to_vec(),
            rejections: augmentation.rejections().clone(),
        }
    }

    /// Episodes written plus outputs given up or dropped.
    #[must_use]
    pub fn done(&self) -> usize {
        self.episodes.len() + self.failed.len() + self.dropped.len()
    }
}
