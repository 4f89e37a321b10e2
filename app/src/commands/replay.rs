//! `umr replay`: preview a demonstration's motion re-anchored at a connected robot's pose, and
//! with `--confirm` execute it through the robot link, reporting progress; the command-line twin
//! of the viewer's Robot panel.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use serde_json::json;
use umr_core::episode::npz::read_npz_file;
use umr_core::geometry::{Pose, se3};
use umr_core::robot::rosbridge::Level;
use umr_core::robot::trajectory::Trajectory;
use web_time::Instant;

use crate::AppError;
use crate::robot_link::{LinkEvent, RobotLink};

/// What `umr replay` does.
#[derive(Debug, Clone)]
pub struct ReplayOptions {
    /// The demonstration.
    pub file: PathBuf,
    /// The server's URL.
    pub url: String,
    /// First frame.
    pub from: usize,
    /// At most this many steps.
    pub steps: Option<usize>,
    /// Time stretch.
    pub time_scale: f64,
    /// Execute after previewing.
    pub confirm: bool,
    /// Auth token.
    pub token: Option<String>,
    /// Connection timeout.
    pub timeout: Duration,
    /// JSON output.
    pub json: bool,
}

fn link_error(why: impl Into<String>) -> AppError {
    AppError::RobotLink(why.into())
}

/// Poll `link` until `done` says so or `timeout` passes.
fn wait(
    link: &mut RobotLink,
    timeout: Duration,
    what: &str,
    mut done: impl FnMut(&RobotLink, &[LinkEvent]) -> Result<bool, AppError>,
) -> Result<(), AppError> {
    let start = Instant::now();
    loop {
        let events = link.poll(Instant::now());
        for e in &events {
            if let LinkEvent::Closed(why) = e {
                return Err(link_error(format!("{}: {why}", link.url())));
            }
        }
        if done(link, &events)? {
            return Ok(());
        }
        if start.elapsed() > timeout {
            return Err(link_error(format!(
                "{}: timed out waiting for {what}",
                link.url()
            )));
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// Refusals from the server, as one error.
fn refusal(events: &[LinkEvent]) -> Option<AppError> {
    events.iter().find_map(|e| match e {
        LinkEvent::Status {
            level: Level::Error,
            msg,
        } => Some(link_error(format!("the robot link refused: {msg}"))),
        _ => None,
    })
}

/// Run `umr replay`; `stop` (Ctrl-C) stops the robot and ends it.
///
/// # Errors
/// An unreadable episode, no connection, a refused or interrupted execution.
pub fn run(options: &ReplayOptions, stop: &AtomicBool) -> Result<String, AppError> {
    let episode = read_npz_file(&options.file)?;
    let mut link = RobotLink::connect(&options.url, options.token.clone())?;
    wait(
        &mut link,
        options.timeout,
        "the robot's pose on /umr/ee_state",
        |l, events| {
            if let Some(e) = refusal(events) {
                return Err(e);
            }
            Ok(l.robot().base_from_ee.is_some())
        },
    )?;
    let robot_pose = link
        .robot()
        .base_from_ee
        .ok_or_else(|| link_error("no robot pose"))?;
    let gripper_now = link.robot().gripper.unwrap_or(0.0);
    let mut trajectory = Trajectory::from_demonstration(
        episode.world_from_ee(),
        episode.gripper(),
        episode.timestamps_s(),
        options.from,
        options.steps,
        &robot_pose,
        gripper_now,
    )
    .map_err(|e| AppError::InvalidArgument(format!("{}: {e}", options.file.display())))?;
    for p in &mut trajectory.points {
        p.time_s *= options.time_scale;
    }
    let verdict = link.verdict(&trajectory);
    let end = trajectory
        .points
        .last()
        .map_or(robot_pose, |p| p.base_from_ee);
    let path_m: f64 = trajectory
        .points
        .windows(2)
        .map(|w| se3::translation_distance_m(&w[0].base_from_ee, &w[1].base_from_ee))
        .sum();
    let mut preview = json!({
        "file": options.file.display().to_string(),
        "url": options.url,
        "from_frame": options.from,
        "points": trajectory.points.len(),
        "duration_s": trajectory.duration_s(),
        "path_length_m": path_m,
        "start_position_m": robot_pose.translation.vector.as_slice(),
        "end_position_m": end.translation.vector.as_slice(),
        "verdict": match &verdict { Ok(()) => "ok".to_owned(), Err(e) => e.to_string() },
        "executed": false,
    });
    let mut text = format!(
        "preview: {} points over {:.2} s, {:.3} m of path, from {:?} to {:?}\nlocal safety verdict: {}\n",
        trajectory.points.len(),
        trajectory.duration_s(),
        path_m,
        robot_pose.translation.vector.as_slice(),
        end.translation.vector.as_slice(),
        preview["verdict"].as_str().unwrap_or_default()
    );
    if let Err(e) = verdict {
        return Err(link_error(format!("not sent: {e}")));
    }
    if !options.confirm {
        text.push_str("not sent: pass --confirm to execute it\n");
        return Ok(if options.json {
            preview.to_string()
        } else {
            text
        });
    }

    let (elapsed_s, error_m) = execute(&mut link, &mut trajectory, &robot_pose, options, stop)?;
    preview["executed"] = json!(true);
    preview["end_error_m"] = json!(error_m);
    let _ = writeln!(
        text,
        "executed in {elapsed_s:.2} s; the robot ended {:.1} mm from the planned end; disarmed",
        error_m * 1000.0
    );
    Ok(if options.json {
        preview.to_string()
    } else {
        text
    })
}

/// Arm, send, follow to the end (or stop on a refusal, a dropped link or Ctrl-C), disarm;
/// the time taken and the distance from the planned end.
fn execute(
    link: &mut RobotLink,
    trajectory: &mut Trajectory,
    robot_pose: &Pose,
    options: &ReplayOptions,
    stop: &AtomicBool,
) -> Result<(f64, f64), AppError> {
    let robot_pose = *robot_pose;
    let arm_id = link.arm(true, Instant::now());
    wait(link, options.timeout, "/umr/arm", |_, events| {
        for e in events {
            if let LinkEvent::ServiceResult {
                id,
                success,
                message,
                ..
            } = e
                && *id == arm_id
            {
                return if *success {
                    Ok(true)
                } else {
                    Err(link_error(format!("/umr/arm: {message}")))
                };
            }
        }
        Ok(false)
    })?;
    // The pose may have moved while arming: rebuild from the latest state.
    let now_pose = link.robot().base_from_ee.unwrap_or(robot_pose);
    if se3::translation_distance_m(&now_pose, &robot_pose) > 1e-6 {
        let shift = now_pose * robot_pose.inverse();
        for p in &mut trajectory.points {
            p.base_from_ee = shift * p.base_from_ee;
        }
    }
    link.execute(trajectory, Instant::now())?;
    let started = Instant::now();
    let duration = Duration::from_secs_f64(trajectory.duration_s());
    let result = wait(
        link,
        duration + options.timeout,
        "the end of the motion",
        |l, events| {
            if let Some(e) = refusal(events) {
                return Err(e);
            }
            if stop.load(Ordering::Relaxed) {
                return Err(link_error("interrupted: the robot was told to stop"));
            }
            if !l.commanding() {
                return Err(link_error(
                    "motion stopped by the robot link (see its status)",
                ));
            }
            Ok(started.elapsed() >= duration + Duration::from_millis(100))
        },
    );
    if let Err(e) = result {
        link.stop();
        let _ = link.poll(Instant::now());
        std::thread::sleep(Duration::from_millis(50));
        return Err(e);
    }
    link.finish();
    let reached = link.robot().base_from_ee.unwrap_or(now_pose);
    let planned_end = trajectory
        .points
        .last()
        .map_or(now_pose, |p| p.base_from_ee);
    let error_m = se3::translation_distance_m(&reached, &planned_end);
    let _ = link.arm(false, Instant::now());
    let _ = link.poll(Instant::now());
    std::thread::sleep(Duration::from_millis(50));
    Ok((started.elapsed().as_secs_f64(), error_m))
}
