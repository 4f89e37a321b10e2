//! The Data-Efficient Strategy (paper Section III-C, eq. 13): stage-aware point-cloud editing
//! that multiplies a few demonstrations into many.
//!
//! [`scene`] finds the table ([`crate::cloud::TablePlane`]), the objects and the gripper, and what every point of
//! every frame belongs to; [`stages`] splits the demonstration into free-space motion and
//! interaction segments; [`perturbation`] draws a rigid perturbation per object; [`edit`] moves
//! the end-effector (eq. 13 inside interactions, a minimum-jerk blend of the corrections in
//! free space) and the points, and checks the result. [`Des`] ties them together: analyse a
//! source once, then [`Des::augment`] as many seeds as wanted.
//!
//! ```text
//! W T_{E',t} = H'_obj H_obj⁻¹ · W T_{E,t}        (eq. 13, inside the object's interaction)
//! ```

pub mod attachment;
pub mod classes;
pub mod config;
pub mod edit;
pub mod export;
pub mod footprint;
pub mod foreground;
pub mod object_model;
pub mod objects;
pub mod perturbation;
pub mod reference_frame;
pub mod report;
pub mod roles;
pub mod scene;
pub mod stages;
pub mod tracking;

use std::collections::BTreeMap;
use std::sync::Arc;

pub use classes::PointClass;
pub use config::DesConfig;
pub use edit::{Edit, Rejection};
pub use export::{
    Check, ExportError, ExportEvent, ExportOptions, ExportSummary, export, export_checked,
};
pub use objects::SceneObject;
pub use perturbation::PlanarPerturbation;
pub use report::{DesReport, EpisodeReport, FailedDraw, ObjectReport};
pub use roles::ObjectRole;
pub use scene::Scene;
pub use stages::{Stage, StageKind};
pub use tracking::Carry;

use crate::episode::{Episode, EpisodeParts};
use crate::error::{ConfigError, EpisodeErrorKind};
use crate::geometry::Pose;
use crate::rng::SplitMix64;
use crate::robot::safety::{SafetyLimits, check_trajectory};
use crate::robot::trajectory::Trajectory;

/// Why DES could not run.
#[derive(Debug, thiserror::Error)]
pub enum DesError {
    /// A setting outside its range.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The episode has no frame or no point (a trajectory-only episode).
    #[error("the episode has no points (a trajectory-only episode): DES needs point clouds")]
    Empty,
    /// Neither a `labels` nor a `foreground` layer.
    #[error(
        "the episode has neither a `labels` nor a `foreground` layer (run `umr segment` first)"
    )]
    NoForeground,
    /// A layer of the wrong shape or type.
    #[error("layer `{layer}`: {message}")]
    BadLayer {
        /// The layer.
        layer: String,
        /// What is wrong.
        message: String,
    },
    /// No support plane in the background.
    #[error("no table plane found in the background of frame 0")]
    NoTable,
    /// A perturbation list of the wrong length.
    #[error("{given} perturbations given for {objects} objects")]
    PerturbationCount {
        /// Given.
        given: usize,
        /// Objects.
        objects: usize,
    },
    /// Every sampled perturbation was rejected.
    #[error("no acceptable perturbation in {attempts} attempts (rejections: {rejections:?})")]
    NoValidPerturbation {
        /// Attempts made.
        attempts: usize,
        /// Why they were rejected.
        rejections: BTreeMap<String, usize>,
    },
    /// A rejected hand-set perturbation.
    #[error("the perturbation is rejected: {0}")]
    Rejected(&'static str),
    /// The edited episode failed validation.
    #[error("the edited episode is invalid: {0}")]
    Episode(#[from] EpisodeErrorKind),
}

/// A source demonstration analysed for DES. Its parts are read through methods: the scene's
/// per-point classes are indexed by the source's frames and points, so they stay together.
pub struct Des {
    source: Arc<Episode>,
    scene: Scene,
    stages: Vec<Stage>,
    roles: Vec<ObjectRole>,
    config: DesConfig,
}

/// One augmented demonstration, in memory: what differs from the source (the points and the
/// end-effector poses); everything else is the source's. [`Des::episode`] makes a whole
/// [`Episode`] of it, to write. Only [`Des::augment`] makes one, so its perturbations are one
/// per object of the scene it came from.
#[derive(Debug, Clone)]
pub struct Augmentation {
    points: Vec<[f32; 3]>,
    seed: u64,
    planar: Vec<PlanarPerturbation>,
    perturbations: Vec<Pose>,
    edit: Edit,
    rejections: BTreeMap<String, usize>,
}

impl Augmentation {
    /// The edited points, frame-major (T·N), point i of each frame moved from the source's.
    #[must_use]
    pub fn points(&self) -> &[[f32; 3]] {
        &self.points
    }

    /// The seed it was drawn from.
    #[must_use]
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// The accepted perturbation of each object, in table coordinates.
    #[must_use]
    pub fn planar(&self) -> &[PlanarPerturbation] {
        &self.planar
    }

    /// The accepted perturbation `H'_obj H_obj⁻¹` of each object, indexed by object id.
    #[must_use]
    pub fn perturbations(&self) -> &[Pose] {
        &self.perturbations
    }

    /// The edit.
    #[must_use]
    pub fn edit(&self) -> &Edit {
        &self.edit
    }

    /// Rejected draws before it, by reason.
    #[must_use]
    pub fn rejections(&self) -> &BTreeMap<String, usize> {
        &self.rejections
    }
}

impl Des {
    /// Analyse `source`.
    ///
    /// # Errors
    /// [`DesError::Config`] for a setting outside its range; see [`Scene::analyse`].
    pub fn new(source: Arc<Episode>, config: DesConfig) -> Result<Self, DesError> {
        config.validate()?;
        let scene = Scene::analyse(&source, &config)?;
        let stages = stages::find_stages(&scene, source.world_from_ee(), &config);
        let roles = roles::roles(&scene, &stages);
        Ok(Self {
            source,
            scene,
            stages,
            roles,
            config,
        })
    }

    /// The source demonstration.
    #[must_use]
    pub fn source(&self) -> &Arc<Episode> {
        &self.source
    }

    /// Its scene: table, objects, carries and the class of every point.
    #[must_use]
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// Its stages, tiling `[0, T)`.
    #[must_use]
    pub fn stages(&self) -> &[Stage] {
        &self.stages
    }

    /// The role of every object, indexed by object id.
    #[must_use]
    pub fn roles(&self) -> &[ObjectRole] {
        &self.roles
    }

    /// Whether sampling perturbs object `j`: the carried objects and the place targets always,
    /// the obstacles when [`DesConfig::perturb_obstacles`] says so.
    #[must_use]
    pub fn is_perturbed(&self, j: usize) -> bool {
        match self.roles.get(j) {
            Some(ObjectRole::Carried | ObjectRole::PlaceTarget) => true,
            Some(ObjectRole::Obstacle) => self.config.perturb_obstacles,
            None => false,
        }
    }

    /// The settings it was analysed with.
    #[must_use]
    pub fn config(&self) -> &DesConfig {
        &self.config
    }

    /// The world left-multipliers of planar perturbations, one per object.
    #[must_use]
    pub fn poses(&self, planar: &[PlanarPerturbation]) -> Vec<Pose> {
        self.scene
            .objects
            .iter()
            .zip(planar)
            .map(|(o, p)| p.to_pose(&o.world_from_obj.translation.vector, &self.scene.table))
            .collect()
    }

    /// Edit with the given perturbation per object.
    ///
    /// # Errors
    /// [`DesError::PerturbationCount`] for a list of the wrong length, [`DesError::Rejected`]
    /// when the checks reject it.
    pub fn edit(&self, perturbations: &[Pose]) -> Result<Edit, DesError> {
        if perturbations.len() != self.scene.objects.len() {
            return Err(DesError::PerturbationCount {
                given: perturbations.len(),
                objects: self.scene.objects.len(),
            });
        }
        edit::edit(
            &self.scene,
            &self.stages,
            self.source.world_from_ee(),
            perturbations,
            &self.config,
        )
        .and_then(|edit| self.check_motion(&edit).map(|()| edit))
        .map_err(|r| DesError::Rejected(r.name()))
    }

    /// [`DesConfig::motion_limits`] on the edited motion at the source's timing.
    fn check_motion(&self, edit: &Edit) -> Result<(), Rejection> {
        let Some(limits) = self.config.motion_limits else {
            return Ok(());
        };
        let Some(start) = edit.world_from_ee.first() else {
            return Ok(());
        };
        let anywhere = SafetyLimits {
            workspace_min_m: [f64::NEG_INFINITY; 3],
            workspace_max_m: [f64::INFINITY; 3],
            ..limits
        };
        let gripper = self.source.gripper();
        let motion = Trajectory::from_demonstration(
            &edit.world_from_ee,
            gripper,
            self.source.timestamps_s(),
            0,
            None,
            start,
            gripper.first().copied().unwrap_or(0.0),
        )
        .map_err(|_| Rejection::RobotLimits)?;
        check_trajectory(&motion, start, &anywhere).map_err(|_| Rejection::RobotLimits)
    }

    /// The source's points moved as `edit` says (frame-major, T·N).
    #[must_use]
    pub fn apply(&self, edit: &Edit) -> Vec<[f32; 3]> {
        let mut points = self.source.points().to_vec();
        let n = self.source.points_per_frame();
        for (t, frame) in points.chunks_mut(n.max(1)).enumerate() {
            edit::move_frame_points(&self.scene, edit, t, frame);
        }
        points
    }

    /// The whole edited episode of an edit (see [`Self::episode`]).
    ///
    /// # Errors
    /// [`DesError::Episode`] if the result does not validate.
    pub fn edited_episode(&self, edit: &Edit) -> Result<Episode, DesError> {
        self.build_episode(self.apply(edit), edit)
    }

    fn build_episode(&self, points: Vec<[f32; 3]>, edit: &Edit) -> Result<Episode, DesError> {
        let mut parts: EpisodeParts = self.source.parts().clone();
        parts.points = points;
        parts.ee_pose = edit
            .world_from_ee
            .iter()
            .map(Pose::to_homogeneous)
            .collect();
        Ok(Episode::new(parts)?)
    }

    /// The whole edited episode: the source's frames, timestamps, gripper, instruction,
    /// colours and layers, with the augmentation's points and end-effector poses.
    ///
    /// # Errors
    /// [`DesError::Episode`] if the result does not validate.
    pub fn episode(&self, augmentation: &Augmentation) -> Result<Episode, DesError> {
        self.build_episode(augmentation.points.clone(), &augmentation.edit)
    }

    /// Draw perturbations from `seed` until one passes the checks (at most
    /// [`DesConfig::max_attempts`]) and apply it. The same seed gives the same output.
    ///
    /// # Errors
    /// [`DesError::NoValidPerturbation`] when every draw is rejected.
    pub fn augment(&self, seed: u64) -> Result<Augmentation, DesError> {
        let mut rng = SplitMix64::new(seed);
        let mut rejections: BTreeMap<String, usize> = BTreeMap::new();
        for _ in 0..self.config.max_attempts {
            let planar: Vec<PlanarPerturbation> = self
                .scene
                .objects
                .iter()
                .map(|o| {
                    // Draw for every object, so that an obstacle does not shift the others'.
                    let p = PlanarPerturbation::sample(
                        &mut rng,
                        self.config.translate_m,
                        self.config.yaw_rad,
                    );
                    if self.is_perturbed(o.id) {
                        p
                    } else {
                        PlanarPerturbation::default()
                    }
                })
                .collect();
            let perturbations = self.poses(&planar);
            let result = edit::edit(
                &self.scene,
                &self.stages,
                self.source.world_from_ee(),
                &perturbations,
                &self.config,
            );
            match result.and_then(|edit| self.check_motion(&edit).map(|()| edit)) {
                Ok(edit) => {
                    return Ok(Augmentation {
                        points: self.apply(&edit),
                        seed,
                        planar,
                        perturbations,
                        edit,
                        rejections,
                    });
                }
                Err(reason) => *rejections.entry(reason.name().to_string()).or_default() += 1,
            }
        }
        Err(DesError::NoValidPerturbation {
            attempts: self.config.max_attempts,
            rejections,
        })
    }
}
