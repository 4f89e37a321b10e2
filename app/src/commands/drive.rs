//! `umr drive MODEL --robot URL [--episodes N] [--execute K] [--auto-confirm]`: close the loop
//! through the robot link. Receive the robot's view (`/umr/points`) and pose, run the policy
//! (`PriorSeg` picks the foreground: a robot has no future frames, so the teacher never runs),
//! preview the first K actions of the Ego chunk re-anchored at the robot's current pose (the
//! paper's receding horizon: K = 28 of H = 32), execute them once confirmed (a person at the
//! prompt, or `--auto-confirm`), and repeat until the episode succeeds
//! (`/umr/episode_status`) or `--max-chunks` chunks have run. With `--episodes N` it asks the
//! simulator behind the link for episodes with seeds `seed .. seed + N` (`/umr/episode_seed`)
//! and reports the success rate; per chunk it measures the observation-to-command latency
//! (from the cloud's arrival to the trajectory's sending: policy, preview and link). Where the
//! simulator reports an episode's `progress` (closest approach to the carried object, whether it
//! was grasped, how high it rose), each episode's line and JSON carry it, so a failure that never
//! reached the object reads apart from one that dropped it. Each episode's JSON also logs its
//! chunks (`chunk_log`): the gripper command per executed action, how far the chunk moves the
//! hand, and the simulator's `step` and `progress` in the latest status when the next view
//! arrived (for the last chunk, at the episode's end), so a grasp that rose a little and fell
//! back, or one that came in the last chunk, reads apart from one that never rose.
//!
//! With `--episodes N`, an episode whose motion the link stops or refuses (the watchdog, an
//! e-stop, a disarmed gate) ends as `stopped` with the server's reason and the run goes on with
//! the next episode, so one stop does not lose a long evaluation; the drive arms once, at the
//! start, and never again, so after an e-stop every later chunk is refused. After
//! [`MAX_STOPPED_IN_A_ROW`] stopped episodes in a row the run ends with the last reason. A
//! dropped connection, Ctrl-C, or a single drive (no `--episodes`) ends the run at once. A run
//! that ends early still reports the episodes it finished (and why it ended, `ended_early`),
//! then exits with the error: an hour of driving is not lost to its last minutes.

use std::fmt::Write as _;
use std::io::BufRead as _;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use serde_json::{Value, json};
use umr_core::geometry::se3;
use umr_core::policy::checkpoint::load;
use umr_core::policy::model::Policy;
use web_time::Instant;

use super::link_motion::{arm, disarm, follow, link_error, refusal, wait, wait_for_pose};
use crate::AppError;
use crate::robot_link::RobotLink;
use crate::robot_link::policy_chunk::{ChunkRequest, next_chunk};

/// What `umr drive` does.
#[derive(Debug, Clone)]
pub struct DriveOptions {
    /// The checkpoint directory.
    pub model: PathBuf,
    /// The robot link's URL.
    pub url: String,
    /// Auth token.
    pub token: Option<String>,
    /// Ask the simulator for this many seeded episodes (none: drive the scene as it is, once).
    pub episodes: Option<u32>,
    /// The first episode's seed, and the policy's.
    pub seed: u32,
    /// Actions of each chunk to execute (1 ..= H).
    pub execute: usize,
    /// Chunks per episode at most.
    pub max_chunks: usize,
    /// Time stretch of the chunks (1: the 20 Hz the policy was trained at).
    pub time_scale: f64,
    /// The instruction given to the policy (none: the simulator's, from its episode status,
    /// else [`DEFAULT_INSTRUCTION`]).
    pub instruction: Option<String>,
    /// Execute without asking.
    pub auto_confirm: bool,
    /// How long to wait for the robot.
    pub timeout: Duration,
    /// JSON output.
    pub json: bool,
}

/// One episode's outcome.
#[derive(Debug, Clone, Default)]
struct EpisodeRun {
    seed: Option<u32>,
    succeeded: bool,
    chunks: usize,
    refused: Option<String>,
    /// Why the link stopped or refused its motion (`--episodes` only; see the module docs).
    stopped: Option<String>,
    /// The simulator's `progress` in the episode's last status (`docs/robot-link.md`).
    progress: Option<Value>,
    /// Where the simulator placed the objects (`objects_start_m` of the status), so a report
    /// shows which placements the policy managed.
    objects_start_m: Option<Value>,
    /// The executed chunks, in order, as [`ChunkRecord::to_json`] wrote them.
    chunk_log: Vec<Value>,
}

/// One executed chunk of an episode (`chunk_log` in the JSON).
#[derive(Debug, Clone)]
struct ChunkRecord {
    /// The executed actions' gripper commands ([`gripper_pattern`]).
    gripper: String,
    /// From the robot's pose at the chunk's start to the last executed action's pose.
    hand_travel_m: f64,
}

impl ChunkRecord {
    /// The record with `step` and `progress` of the episode's latest status after the chunk:
    /// when the next view arrived, or for the episode's last chunk, at its end (`null`: no
    /// status of this episode, or no such field).
    fn to_json(&self, link: &RobotLink, seed: Option<u32>) -> Value {
        let field = |name: &str| own_status(link, seed).and_then(|e| e.get(name)).cloned();
        json!({
            "gripper": self.gripper,
            "hand_travel_m": self.hand_travel_m,
            "step": field("step"),
            "progress": field("progress"),
        })
    }
}

impl EpisodeRun {
    /// "episode 5003: did not succeed after 8 chunk(s); closest 4.1 cm, never grasped, ...".
    fn line(&self) -> String {
        format!(
            "episode{}: {} after {} chunk(s){}{}{}",
            self.seed.map_or(String::new(), |s| format!(" {s}")),
            if self.succeeded {
                "succeeded"
            } else {
                "did not succeed"
            },
            self.chunks,
            self.refused
                .as_deref()
                .map_or(String::new(), |r| format!(" ({r})")),
            self.stopped
                .as_deref()
                .map_or(String::new(), |r| format!(" (stopped: {r})")),
            self.progress
                .as_ref()
                .and_then(progress_text)
                .map_or(String::new(), |p| format!("; {p}"))
        )
    }

    fn to_json(&self) -> Value {
        json!({
            "seed": self.seed,
            "succeeded": self.succeeded,
            "chunks": self.chunks,
            "refused": self.refused,
            "stopped": self.stopped,
            "progress": self.progress,
            "objects_start_m": self.objects_start_m,
            "chunk_log": self.chunk_log,
        })
    }
}

/// `progress`'s fields as words: "closest 1.2 cm, first closed 1.5 cm beside it, grasped, rose
/// 5.0 cm, carried above the target to 0.4 cm of its centre, let go 0.3 cm from the target's
/// centre" (what is there; the closing's offset is horizontal, from the object's centre; the
/// target's distance too, over the steps the object was above the target's top; the release's,
/// the object's centre from the target's at the latest let-go).
fn progress_text(progress: &Value) -> Option<String> {
    let mut parts = Vec::new();
    if let Some(m) = progress.get("closest_m").and_then(Value::as_f64) {
        parts.push(format!("closest {:.1} cm", m * 100.0));
    }
    if let Some(offset_m) = progress.get("closed_at_m").and_then(Value::as_array)
        && let [Some(x_m), Some(y_m), Some(_)] =
            [0, 1, 2].map(|i| offset_m.get(i).and_then(Value::as_f64))
    {
        parts.push(format!(
            "first closed {:.1} cm beside it",
            x_m.hypot(y_m) * 100.0
        ));
    }
    if let Some(grasped) = progress.get("grasped").and_then(Value::as_bool) {
        parts.push(if grasped { "grasped" } else { "never grasped" }.to_owned());
    }
    if let Some(m) = progress.get("lifted_m").and_then(Value::as_f64) {
        parts.push(format!("rose {:.1} cm", m * 100.0));
    }
    if let Some(over_target) = progress.get("over_target_m") {
        if over_target.is_null() {
            parts.push("never above the target".to_owned());
        } else if let Some(m) = over_target.as_f64() {
            parts.push(format!(
                "carried above the target to {:.1} cm of its centre",
                m * 100.0
            ));
        }
    }
    if let Some(offset_m) = progress.get("released_at_m").and_then(Value::as_array)
        && let [Some(x_m), Some(y_m)] = [0, 1].map(|i| offset_m.get(i).and_then(Value::as_f64))
    {
        parts.push(format!(
            "let go {:.1} cm from the target's centre",
            x_m.hypot(y_m) * 100.0
        ));
    }
    (!parts.is_empty()).then(|| parts.join(", "))
}

/// The gripper commands of a chunk's actions as a string of `0` (open) and `1` (closed), so a
/// preview shows where it closes, and whether it flickers.
fn gripper_pattern(commands: impl Iterator<Item = f64>) -> String {
    commands.map(|g| if g >= 0.5 { '1' } else { '0' }).collect()
}

/// Whether the episode's progress says the object was grasped (`None`: not reported).
fn grasped(run: &EpisodeRun) -> Option<bool> {
    run.progress.as_ref()?.get("grasped")?.as_bool()
}

/// A percentile of sorted values (nearest rank).
fn percentile(sorted: &[f64], p: f64) -> Option<f64> {
    if sorted.is_empty() {
        return None;
    }
    #[allow(
        clippy::cast_possible_truncation,
        clippy::cast_sign_loss,
        clippy::cast_precision_loss
    )]
    let rank = ((p * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
    Some(sorted[rank - 1])
}

/// Stopped episodes in a row after which `umr drive --episodes` gives up.
pub const MAX_STOPPED_IN_A_ROW: usize = 3;

/// The instruction without `--instruction` and a simulator that names its task.
pub const DEFAULT_INSTRUCTION: &str = "pick up the cube and place it on the table";

/// `--instruction`, else the simulator's (`instruction` in its episode status), else the default.
fn instruction_of(link: &RobotLink, options: &DriveOptions) -> String {
    options.instruction.clone().unwrap_or_else(|| {
        link.robot()
            .episode_instruction()
            .unwrap_or(DEFAULT_INSTRUCTION)
            .to_owned()
    })
}

/// The latest episode status if it is this episode's (a status of another seed is not its own).
fn own_status(link: &RobotLink, seed: Option<u32>) -> Option<&Value> {
    link.robot().episode.as_ref().filter(|e| {
        seed.is_none_or(|s| e.get("seed").and_then(Value::as_u64) == Some(u64::from(s)))
    })
}

fn episode_succeeded(link: &RobotLink) -> bool {
    link.robot().episode_succeeded().unwrap_or(false)
}

/// Ask at the terminal whether to execute.
fn confirmed(prompt: &str) -> bool {
    eprint!("{prompt} execute? [y/N] ");
    let mut answer = String::new();
    std::io::stdin().lock().read_line(&mut answer).is_ok()
        && matches!(answer.trim(), "y" | "Y" | "yes")
}

/// Run `umr drive`; `stop` (Ctrl-C) stops the robot and ends it.
///
/// # Errors
/// A bad checkpoint or option, no connection, no view of the scene, a link that drops. Once an
/// episode has finished, an error (the link stopping [`MAX_STOPPED_IN_A_ROW`] episodes in a
/// row, a dropped link) is [`AppError::DriveEnded`], carrying the report of the finished
/// episodes (`ended_early` in its JSON) and the reason.
pub fn run(options: &DriveOptions, stop: &AtomicBool) -> Result<String, AppError> {
    let (policy, _, meta) = load(&options.model)?;
    let horizon = policy.config().horizon;
    if !(1..=horizon).contains(&options.execute) {
        return Err(AppError::InvalidArgument(format!(
            "--execute must be in 1..={horizon} (the chunk's length), not {}",
            options.execute
        )));
    }
    let mut link = RobotLink::connect(&options.url, options.token.clone())?;
    link.watch_scene();
    wait_for_pose(&mut link, options.timeout)?;
    arm(&mut link, options.timeout)?;
    let mut latencies_ms = Vec::new();
    let mut runs = Vec::new();
    let mut text = String::new();
    let result = (|| {
        let mut stopped_in_a_row = 0;
        for i in 0..options.episodes.unwrap_or(1) {
            let seed = options.episodes.map(|_| options.seed.wrapping_add(i));
            if let Some(seed) = seed {
                start_episode(&mut link, seed, options.timeout)?;
            }
            let run = drive_episode(
                &mut link,
                &policy,
                &meta,
                options,
                seed,
                stop,
                &mut latencies_ms,
                &mut text,
            )?;
            let _ = writeln!(text, "{}", run.line());
            let stopped = run.stopped.clone();
            runs.push(run);
            if stop.load(Ordering::Relaxed) {
                break;
            }
            if let Some(why) = stopped {
                stopped_in_a_row += 1;
                if stopped_in_a_row >= MAX_STOPPED_IN_A_ROW {
                    return Err(link_error(format!(
                        "{stopped_in_a_row} episodes in a row were stopped by the link; the last: {why}"
                    )));
                }
            } else {
                stopped_in_a_row = 0;
            }
        }
        Ok::<(), AppError>(())
    })();
    disarm(&mut link);
    // An error after some episodes finished keeps their report: it ends the run, not the data.
    let ended = match result {
        Err(error) if runs.is_empty() => return Err(error),
        Err(error) => Some(error.to_string()),
        Ok(()) => None,
    };
    report(options, &runs, latencies_ms, text, ended)
}

/// The run's report (text, or JSON with `--json`): each episode, the success count, the
/// latency percentiles; with `ended` (why the run ended early) [`AppError::DriveEnded`].
fn report(
    options: &DriveOptions,
    runs: &[EpisodeRun],
    mut latencies_ms: Vec<f64>,
    mut text: String,
    ended: Option<String>,
) -> Result<String, AppError> {
    latencies_ms.sort_by(f64::total_cmp);
    let succeeded = runs.iter().filter(|r| r.succeeded).count();
    let stopped = runs.iter().filter(|r| r.stopped.is_some()).count();
    if stopped > 0 {
        let _ = writeln!(text, "{stopped} episode(s) stopped by the link");
    }
    let reported: Vec<bool> = runs.iter().filter_map(grasped).collect();
    if !reported.is_empty() {
        let _ = writeln!(
            text,
            "the object was grasped in {} of {} episode(s)",
            reported.iter().filter(|g| **g).count(),
            reported.len()
        );
    }
    let (p50, p99) = (
        percentile(&latencies_ms, 0.5),
        percentile(&latencies_ms, 0.99),
    );
    let _ = writeln!(
        text,
        "{succeeded} of {} episode(s) succeeded; observation-to-command latency p50 {} ms, p99 {} ms over {} chunk(s)",
        runs.len(),
        p50.map_or("-".into(), |v| format!("{v:.1}")),
        p99.map_or("-".into(), |v| format!("{v:.1}")),
        latencies_ms.len()
    );
    if let Some(reason) = &ended {
        let _ = writeln!(text, "the run ended early: {reason}");
    }
    let report = if options.json {
        let episodes: Vec<Value> = runs.iter().map(EpisodeRun::to_json).collect();
        json!({
            "model": options.model.display().to_string(),
            "url": options.url,
            "execute": options.execute,
            "episodes": episodes,
            "succeeded": succeeded,
            "latency_ms": {"p50": p50, "p99": p99, "chunks": latencies_ms.len()},
            "ended_early": ended,
        })
        .to_string()
    } else {
        text
    };
    match ended {
        Some(reason) => Err(AppError::DriveEnded { report, reason }),
        None => Ok(report),
    }
}

/// Ask for the episode with `seed` and wait until the simulator reports it.
fn start_episode(link: &mut RobotLink, seed: u32, timeout: Duration) -> Result<(), AppError> {
    link.new_episode(seed);
    let clouds_before = link.robot().clouds_received;
    wait(
        link,
        timeout,
        "the new episode's status and view",
        |l, events| {
            if let Some(e) = refusal(events) {
                return Err(e);
            }
            let reported =
                l.robot().episode.as_ref().is_some_and(|e| {
                    e.get("seed").and_then(Value::as_u64) == Some(u64::from(seed))
                });
            Ok(reported && l.robot().clouds_received > clouds_before)
        },
    )
}

/// Follow a chunk; `Some(why)` when the link stopped or refused it while evaluating seeded
/// episodes (the episode ends, the run goes on: module docs), an error otherwise.
fn follow_or_stop(
    link: &mut RobotLink,
    trajectory: &umr_core::robot::trajectory::Trajectory,
    options: &DriveOptions,
    stop: &AtomicBool,
) -> Result<Option<String>, AppError> {
    match follow(link, trajectory, options.timeout, stop) {
        Ok(_) => Ok(None),
        Err(AppError::RobotLink(why))
            if options.episodes.is_some()
                && link.is_connected()
                && !stop.load(Ordering::Relaxed) =>
        {
            Ok(Some(why))
        }
        Err(e) => Err(e),
    }
}

/// Chunks until success or the limit; the chunk's latencies are pushed to `latencies_ms`.
#[allow(clippy::too_many_arguments)]
fn drive_episode(
    link: &mut RobotLink,
    policy: &Policy,
    meta: &umr_core::policy::checkpoint::CheckpointMeta,
    options: &DriveOptions,
    seed: Option<u32>,
    stop: &AtomicBool,
    latencies_ms: &mut Vec<f64>,
    text: &mut String,
) -> Result<EpisodeRun, AppError> {
    let mut run = EpisodeRun {
        seed,
        ..EpisodeRun::default()
    };
    let mut gripper_command = 0.0;
    let mut last_cloud = link.robot().clouds_received.saturating_sub(1);
    // The last executed chunk, waiting for the status that follows it.
    let mut executed: Option<ChunkRecord> = None;
    while run.chunks < options.max_chunks && !stop.load(Ordering::Relaxed) {
        if episode_succeeded(link) {
            run.succeeded = true;
            break;
        }
        // A view taken after the last motion ended.
        wait(link, options.timeout, "a new /umr/points", |l, events| {
            if let Some(e) = refusal(events) {
                return Err(e);
            }
            if let Some(why) = &l.robot().cloud_error {
                return Err(link_error(format!("/umr/points: {why}")));
            }
            Ok(l.robot().clouds_received > last_cloud)
        })?;
        let observed_at = Instant::now();
        if let Some(record) = executed.take() {
            run.chunk_log.push(record.to_json(link, seed));
        }
        last_cloud = link.robot().clouds_received;
        let base_from_ee = link
            .robot()
            .base_from_ee
            .ok_or_else(|| link_error("no pose of the robot"))?;
        let chunk = next_chunk(
            link.robot(),
            policy,
            meta.stats(),
            &ChunkRequest {
                instruction: &instruction_of(link, options),
                gripper_command,
                execute: options.execute,
                time_scale: options.time_scale,
                seed: u64::from(options.seed),
            },
        )
        .map_err(|e| link_error(e.to_string()))?;
        let (actions, trajectory) = (chunk.actions, chunk.trajectory);
        let end = trajectory
            .points
            .last()
            .map_or(base_from_ee, |p| p.base_from_ee);
        let verdict = link.verdict(&trajectory);
        let prompt = format!(
            "chunk {}: {} actions over {:.2} s, the hand {:.1} mm to {:?}, gripper {} (per action, 1 closed); local verdict: {}",
            run.chunks + 1,
            actions.len(),
            trajectory.duration_s(),
            se3::translation_distance_m(&base_from_ee, &end) * 1e3,
            end.translation.vector.as_slice(),
            gripper_pattern(actions.iter().map(|a| a.gripper)),
            verdict
                .as_ref()
                .map_or_else(ToString::to_string, |()| "ok".to_owned())
        );
        let _ = writeln!(text, "{prompt}");
        if let Err(e) = verdict {
            run.refused = Some(format!("chunk {} refused: {e}", run.chunks + 1));
            break;
        }
        if !options.auto_confirm && !confirmed(&prompt) {
            run.refused = Some("not confirmed".into());
            break;
        }
        latencies_ms.push(observed_at.elapsed().as_secs_f64() * 1e3);
        executed = Some(ChunkRecord {
            gripper: gripper_pattern(actions.iter().map(|a| a.gripper)),
            hand_travel_m: se3::translation_distance_m(&base_from_ee, &end),
        });
        if let Some(why) = follow_or_stop(link, &trajectory, options, stop)? {
            run.chunks += 1;
            run.stopped = Some(why);
            break;
        }
        gripper_command = actions.last().map_or(gripper_command, |a| a.gripper);
        run.chunks += 1;
    }
    finish_episode(link, &mut run, executed);
    Ok(run)
}

/// The episode's end: its success, its last chunk's outcome, its progress and placement from
/// its latest status.
fn finish_episode(link: &mut RobotLink, run: &mut EpisodeRun, executed: Option<ChunkRecord>) {
    // The status of the last step may arrive just after the motion.
    let settle = Instant::now();
    while !run.succeeded && settle.elapsed() < Duration::from_millis(300) {
        let _ = link.poll(Instant::now());
        run.succeeded = episode_succeeded(link);
        std::thread::sleep(Duration::from_millis(10));
    }
    let seed = run.seed;
    if let Some(record) = executed {
        run.chunk_log.push(record.to_json(link, seed));
    }
    let status = own_status(link, seed);
    run.progress = status
        .and_then(|e| e.get("progress"))
        .filter(|p| p.is_object())
        .cloned();
    run.objects_start_m = status
        .and_then(|e| e.get("objects_start_m"))
        .filter(|p| p.is_array())
        .cloned();
}

#[cfg(test)]
mod tests {
    use serde_json::json;

    use super::{EpisodeRun, grasped, gripper_pattern, percentile, progress_text};

    #[test]
    fn a_chunks_gripper_reads_as_zeros_and_ones() {
        assert_eq!(
            gripper_pattern([0.0, 0.2, 1.0, 0.0, 1.0, 0.5].into_iter()),
            "001011"
        );
        assert_eq!(gripper_pattern(std::iter::empty()), "");
    }

    #[test]
    fn progress_reads_as_words_and_counts_a_grasp() {
        let progress = json!({"closest_m": 0.0123, "grasped": true, "lifted_m": 0.05});
        assert_eq!(
            progress_text(&progress).as_deref(),
            Some("closest 1.2 cm, grasped, rose 5.0 cm")
        );
        let beside =
            json!({"closest_m": 0.02, "grasped": false, "closed_at_m": [0.03, -0.04, 0.01]});
        assert_eq!(
            progress_text(&beside).as_deref(),
            Some("closest 2.0 cm, first closed 5.0 cm beside it, never grasped")
        );
        // Not yet closed (null), or not three numbers: left out.
        for closed_at_m in [json!(null), json!([0.03, -0.04])] {
            let progress = json!({"closest_m": 0.02, "closed_at_m": closed_at_m});
            assert_eq!(progress_text(&progress).as_deref(), Some("closest 2.0 cm"));
        }
        let missed = json!({"closest_m": 0.2, "grasped": false});
        assert_eq!(
            progress_text(&missed).as_deref(),
            Some("closest 20.0 cm, never grasped")
        );
        assert_eq!(progress_text(&json!({"other": 1})), None);
        // A task with a target (Stack-on-target) says whether and how near it was carried.
        let placed = json!({"grasped": true, "over_target_m": 0.004});
        assert_eq!(
            progress_text(&placed).as_deref(),
            Some("grasped, carried above the target to 0.4 cm of its centre")
        );
        let released = json!({"grasped": true, "over_target_m": 0.004,
                              "released_at_m": [0.003, -0.004, 0.05]});
        assert_eq!(
            progress_text(&released).as_deref(),
            Some(
                "grasped, carried above the target to 0.4 cm of its centre, let go 0.5 cm from \
                 the target's centre"
            )
        );
        let short = json!({"grasped": true, "over_target_m": null, "released_at_m": null});
        assert_eq!(
            progress_text(&short).as_deref(),
            Some("grasped, never above the target")
        );
        let run = |progress| EpisodeRun {
            progress,
            ..EpisodeRun::default()
        };
        assert_eq!(grasped(&run(Some(progress))), Some(true));
        assert_eq!(grasped(&run(Some(missed))), Some(false));
        assert_eq!(grasped(&run(None)), None);
        let failed = EpisodeRun {
            seed: Some(5003),
            chunks: 8,
            progress: Some(json!({"closest_m": 0.041, "grasped": false, "lifted_m": 0.0})),
            ..EpisodeRun::default()
        };
        assert_eq!(
            failed.line(),
            "episode 5003: did not succeed after 8 chunk(s); closest 4.1 cm, never grasped, rose 0.0 cm"
        );
        assert_eq!(failed.to_json()["progress"]["closest_m"], 0.041);
    }

    #[test]
    fn percentiles_are_nearest_rank() {
        let v = [1.0, 2.0, 3.0, 4.0];
        assert_eq!(percentile(&v, 0.5), Some(2.0));
        assert_eq!(percentile(&v, 0.99), Some(4.0));
        assert_eq!(percentile(&[], 0.5), None);
    }
}
