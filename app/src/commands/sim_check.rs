//! `umr augment --validate URL`: DES variants checked physically before they are written, as
//! `MimicGen` keeps only the generated demonstrations that succeed in simulation (`DemoGen` does not
//! check). A simulator is the robot behind `umr robot --no-sim --use-sim-time` (the robosuite
//! integration); for every variant it is asked for the source's episode (`/umr/episode_start`
//! with the source's seed) with each perturbed object j moved by DES's `H'_j H_j⁻¹` (eq. 13),
//! applied to the object it finds at the centroid DES saw; the variant's edited end-effector
//! trajectory `T'_t` and gripper are then replayed through the safety gate, re-anchored at the
//! robot's start pose, and the variant is kept when the simulator reports success.
//!
//! Before any variant, the unedited source is replayed the same way: when it does not succeed,
//! the simulator is not the source's scene (another seed or task) and the run stops with that
//! error instead of dropping every variant.

use std::sync::atomic::AtomicBool;
use std::time::Duration;

use serde_json::Value;
use umr_core::des::{Augmentation, Check, Des};
use umr_core::episode::Episode;
use umr_core::robot::episode_start::{EpisodeStart, ObjectMove};
use umr_core::robot::trajectory::Trajectory;
use web_time::Instant;

use super::link_motion::{arm, disarm, follow, link_error, refusal, wait, wait_for_pose};
use crate::AppError;
use crate::robot_link::RobotLink;

/// Where and how to validate.
#[derive(Debug, Clone)]
pub struct ValidateOptions {
    /// The robot link's URL (a simulator behind `umr robot --no-sim --use-sim-time`).
    pub url: String,
    /// Auth token.
    pub token: Option<String>,
    /// The seed the source demonstration was recorded from.
    pub source_seed: u32,
    /// Time stretch of the replays (1: as recorded).
    pub time_scale: f64,
    /// How long to wait for the simulator.
    pub timeout: Duration,
}

/// One replay in the simulator.
#[derive(Debug, Clone, PartialEq)]
pub struct Replay {
    /// Whether the task succeeded at some step of it.
    pub succeeded: bool,
    /// Why it was not executed (the local safety verdict), if it was not.
    pub refused: Option<String>,
    /// The last episode status.
    pub status: Value,
}

impl Replay {
    /// The reason a variant with this replay is dropped, if it is.
    #[must_use]
    pub fn drop_reason(&self) -> Option<String> {
        if let Some(refused) = &self.refused {
            return Some(format!("not replayed: {refused}"));
        }
        (!self.succeeded).then(|| {
            format!(
                "did not succeed in simulation (step {}, reward {})",
                self.status.get("step").unwrap_or(&Value::Null),
                self.status.get("reward").unwrap_or(&Value::Null)
            )
        })
    }
}

/// A connection to the simulator, armed, replaying episodes.
pub struct SimCheck<'a> {
    link: RobotLink,
    options: ValidateOptions,
    next_id: u64,
    stop: &'a AtomicBool,
    /// Replays of variants so far, and how many succeeded.
    pub tried: usize,
    /// Of [`Self::tried`], those that succeeded.
    pub succeeded: usize,
}

impl<'a> SimCheck<'a> {
    /// Connect, wait for the robot's pose and arm it.
    ///
    /// # Errors
    /// No connection, no pose within the timeout, a refused arm.
    pub fn connect(options: ValidateOptions, stop: &'a AtomicBool) -> Result<Self, AppError> {
        let mut link = RobotLink::connect(&options.url, options.token.clone())?;
        link.watch_scene();
        wait_for_pose(&mut link, options.timeout)?;
        arm(&mut link, options.timeout)?;
        Ok(Self {
            link,
            options,
            next_id: 1,
            stop,
            tried: 0,
            succeeded: 0,
        })
    }

    /// Replay `episode`'s end-effector and gripper motion from the start of a new episode of
    /// the source's seed with `moves` applied.
    ///
    /// # Errors
    /// The simulator cannot start it (a move that names no object), a link that drops, a
    /// motion stopped by the link or by Ctrl-C.
    pub fn replay(
        &mut self,
        episode: &Episode,
        moves: Vec<ObjectMove>,
    ) -> Result<Replay, AppError> {
        let id = self.next_id;
        self.next_id += 1;
        self.link.start_episode(&EpisodeStart {
            id,
            seed: self.options.source_seed,
            object_moves: moves,
        });
        let mut stamp_at_start = None;
        wait(
            &mut self.link,
            self.options.timeout,
            "the new episode's status",
            |l, events| {
                if let Some(e) = refusal(events) {
                    return Err(e);
                }
                let Some(status) = l.robot().episode.as_ref() else {
                    return Ok(false);
                };
                if status.get("start_id").and_then(Value::as_u64) != Some(id) {
                    return Ok(false);
                }
                if let Some(error) = status.get("error").and_then(Value::as_str) {
                    return Err(link_error(format!(
                        "the simulator could not set up the variant: {error}"
                    )));
                }
                // A pose stamped after the reset, so the replay starts where the hand is now.
                let stamp = l.robot().pose_stamp_s;
                match stamp_at_start {
                    None => {
                        stamp_at_start = Some(stamp);
                        Ok(false)
                    }
                    Some(before) => Ok(stamp > before),
                }
            },
        )?;
        let robot = self.link.robot();
        let base_from_ee = robot
            .base_from_ee
            .ok_or_else(|| link_error("no robot pose"))?;
        let gripper_now = robot.gripper.unwrap_or(0.0);
        let mut trajectory = Trajectory::from_demonstration(
            episode.world_from_ee(),
            episode.gripper(),
            episode.timestamps_s(),
            0,
            None,
            &base_from_ee,
            gripper_now,
        )
        .map_err(|e| AppError::InvalidArgument(format!("the episode to replay: {e}")))?;
        for p in &mut trajectory.points {
            p.time_s *= self.options.time_scale;
        }
        if let Err(e) = self.link.verdict(&trajectory) {
            return Ok(Replay {
                succeeded: false,
                refused: Some(e.to_string()),
                status: self.link.robot().episode.clone().unwrap_or(Value::Null),
            });
        }
        follow(&mut self.link, &trajectory, self.options.timeout, self.stop)?;
        // The status of the last step may arrive just after the motion.
        let settle = Instant::now();
        while !self.succeeded_now() && settle.elapsed() < Duration::from_millis(300) {
            let _ = self.link.poll(Instant::now());
            std::thread::sleep(Duration::from_millis(10));
        }
        Ok(Replay {
            succeeded: self.succeeded_now(),
            refused: None,
            status: self.link.robot().episode.clone().unwrap_or(Value::Null),
        })
    }

    fn succeeded_now(&self) -> bool {
        self.link.robot().episode_succeeded().unwrap_or(false)
    }

    /// Replay the unedited source; an error when it does not succeed (see the module docs).
    ///
    /// # Errors
    /// As [`Self::replay`], and a source that does not succeed.
    pub fn check_source(&mut self, source: &Episode) -> Result<(), AppError> {
        let replay = self.replay(source, Vec::new())?;
        match replay.drop_reason() {
            None => Ok(()),
            Some(why) => Err(link_error(format!(
                "the source, replayed unedited on seed {}, {why}: the simulator is not the \
                 source's scene (check --source-seed and the robot's task and placement range)",
                self.options.source_seed
            ))),
        }
    }

    /// The check of one variant, for [`umr_core::des::export_checked`].
    pub fn check(&mut self, des: &Des, augmentation: &Augmentation, edited: &Episode) -> Check {
        let moves = des
            .scene()
            .objects
            .iter()
            .zip(augmentation.perturbations())
            .filter(|(o, _)| des.is_perturbed(o.id))
            .map(|(o, perturbation)| {
                let c = o.world_from_obj.translation.vector;
                ObjectMove::new([c.x, c.y, c.z], perturbation)
            })
            .collect();
        match self.replay(edited, moves) {
            Ok(replay) => {
                self.tried += 1;
                match replay.drop_reason() {
                    None => {
                        self.succeeded += 1;
                        Check::Keep
                    }
                    Some(why) => Check::Drop(why),
                }
            }
            Err(e) => Check::Abort(e.to_string()),
        }
    }

    /// Disarm and close.
    pub fn finish(mut self) {
        disarm(&mut self.link);
    }
}
