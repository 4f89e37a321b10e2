//! `umr replay`: preview a demonstration's motion re-anchored at a connected robot's pose, and
//! with `--confirm` execute it through the robot link, reporting progress; the command-line twin
//! of the viewer's Robot panel.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use serde_json::json;
use umr_core::episode::npz::read_npz_file;
use umr_core::geometry::se3;
use umr_core::robot::trajectory::Trajectory;

use super::link_motion::{arm, disarm, follow, link_error, rebase_on_current_pose, wait_for_pose};
use crate::AppError;
use crate::robot_link::RobotLink;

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

/// Run `umr replay`; `stop` (Ctrl-C) stops the robot and ends it.
///
/// # Errors
/// An unreadable episode, no connection, a refused or interrupted execution.
pub fn run(options: &ReplayOptions, stop: &AtomicBool) -> Result<String, AppError> {
    let episode = read_npz_file(&options.file)?;
    let mut link = RobotLink::connect(&options.url, options.token.clone())?;
    wait_for_pose(&mut link, options.timeout)?;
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

    arm(&mut link, options.timeout)?;
    rebase_on_current_pose(&link, &mut trajectory, &robot_pose);
    let followed = follow(&mut link, &trajectory, options.timeout, stop);
    disarm(&mut link);
    let (elapsed_s, error_m) = followed?;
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
