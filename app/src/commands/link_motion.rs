//! Moving a robot through the link from the command line, shared by `umr replay` and
//! `umr drive`: wait for what the robot reports, arm, send a trajectory and follow it to its end
//! on the robot's clock (the stamps of `/umr/ee_state`: simulated time behind a simulator that
//! runs slower than real time, the wall clock for a robot that does not stamp), stop on a
//! refusal, a dropped link or Ctrl-C, disarm.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use umr_core::geometry::{Pose, se3};
use umr_core::robot::rosbridge::Level;
use umr_core::robot::trajectory::Trajectory;
use web_time::Instant;

use crate::AppError;
use crate::robot_link::{LinkEvent, RobotLink};

/// A robot-link failure as the command's error.
pub fn link_error(why: impl Into<String>) -> AppError {
    AppError::RobotLink(why.into())
}

/// Poll `link` until `done` says so or `timeout` passes.
pub fn wait(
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

/// Wait for the robot's first pose on `/umr/ee_state`.
///
/// # Errors
/// A refusal, a dropped link, no pose within `timeout`.
pub fn wait_for_pose(link: &mut RobotLink, timeout: Duration) -> Result<(), AppError> {
    wait(
        link,
        timeout,
        "the robot's pose on /umr/ee_state",
        |l, events| refusal(events).map_or(Ok(l.robot().base_from_ee.is_some()), Err),
    )
}

/// Refusals from the server, as one error.
#[must_use]
pub fn refusal(events: &[LinkEvent]) -> Option<AppError> {
    events.iter().find_map(|e| match e {
        LinkEvent::Status {
            level: Level::Error,
            msg,
        } => Some(link_error(format!("the robot link refused: {msg}"))),
        _ => None,
    })
}

/// Arm the robot and wait for the answer.
///
/// # Errors
/// A refused arm (e-stop latched, say), no answer within `timeout`, a dropped link.
pub fn arm(link: &mut RobotLink, timeout: Duration) -> Result<(), AppError> {
    let arm_id = link.arm(true, Instant::now());
    wait(link, timeout, "/umr/arm", |_, events| {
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
    })
}

/// Disarm (best effort: the link may be gone).
pub fn disarm(link: &mut RobotLink) {
    let _ = link.arm(false, Instant::now());
    let _ = link.poll(Instant::now());
    std::thread::sleep(Duration::from_millis(50));
}

/// The robot may have moved since `trajectory` was anchored at `anchored_at`: shift it onto the
/// robot's latest pose, so that it starts where the robot is.
pub fn rebase_on_current_pose(link: &RobotLink, trajectory: &mut Trajectory, anchored_at: &Pose) {
    let now_pose = link.robot().base_from_ee.unwrap_or(*anchored_at);
    if se3::translation_distance_m(&now_pose, anchored_at) > 1e-6 {
        let shift = now_pose * anchored_at.inverse();
        for p in &mut trajectory.points {
            p.base_from_ee = shift * p.base_from_ee;
        }
    }
}

/// Send `trajectory` (the robot armed) and follow it to its end on the robot's clock; the
/// robot-clock time taken and the distance from the planned end. On a refusal, a stopped
/// motion, Ctrl-C (`stop`) or a robot clock that stands still for `timeout`, the robot is told
/// to stop.
///
/// # Errors
/// Those cases, and a link that drops.
pub fn follow(
    link: &mut RobotLink,
    trajectory: &Trajectory,
    timeout: Duration,
    stop: &AtomicBool,
) -> Result<(f64, f64), AppError> {
    link.execute(trajectory, Instant::now())?;
    let started = Instant::now();
    let duration = Duration::from_secs_f64(trajectory.duration_s());
    // The motion is timed on the robot's clock (its state's stamps: simulated time behind a
    // simulator that runs slower than real time), and on the wall clock where it does not stamp.
    let mut robot_clock = RobotClock::new(link.robot().pose_stamp_s, started);
    let result = wait(link, Duration::MAX, "the end of the motion", |l, events| {
        let elapsed = robot_clock.elapsed(l.robot().pose_stamp_s, Instant::now());
        if robot_clock.stalled_for(Instant::now()) > timeout {
            return Err(link_error(format!(
                "the robot's clock stood still for {:.1} s: is it still running?",
                timeout.as_secs_f64()
            )));
        }
        if stop.load(Ordering::Relaxed) {
            return Err(link_error("interrupted: the robot was told to stop"));
        }
        // A stopped motion is named before a refusal in the same poll: an e-stop that lands
        // between the end-effector and gripper parts stops the one and refuses the other, and
        // the stop is the cause.
        if !l.commanding() {
            // The server says why in its status ("motion stopped: ...").
            let why = l
                .statuses()
                .rev()
                .find(|(_, msg)| msg.starts_with("motion stopped"))
                .map_or_else(
                    || "motion stopped by the robot link".to_owned(),
                    |(_, msg)| format!("the robot link: {msg}"),
                );
            return Err(link_error(why));
        }
        if let Some(e) = refusal(events) {
            return Err(e);
        }
        Ok(elapsed >= duration + Duration::from_millis(100))
    });
    if let Err(e) = result {
        link.stop();
        let _ = link.poll(Instant::now());
        std::thread::sleep(Duration::from_millis(50));
        return Err(e);
    }
    link.finish();
    let planned_end = trajectory.points.last().map(|p| p.base_from_ee);
    let error_m = match (link.robot().base_from_ee, planned_end) {
        (Some(reached), Some(end)) => se3::translation_distance_m(&reached, &end),
        _ => 0.0,
    };
    Ok((robot_clock.last_elapsed.as_secs_f64(), error_m))
}

/// Time on the robot's clock since a start: its state's stamps while they advance, the wall
/// clock for a robot whose stamps are zero.
struct RobotClock {
    start_stamp_s: Option<f64>,
    wall_start: Instant,
    last_stamp_s: Option<f64>,
    last_progress: Instant,
    last_elapsed: Duration,
}

impl RobotClock {
    fn new(stamp_s: Option<f64>, wall: Instant) -> Self {
        Self {
            start_stamp_s: stamp_s.filter(|s| *s > 0.0),
            wall_start: wall,
            last_stamp_s: stamp_s,
            last_progress: wall,
            last_elapsed: Duration::ZERO,
        }
    }

    /// Time since the start, given the robot's latest stamp.
    fn elapsed(&mut self, stamp_s: Option<f64>, wall: Instant) -> Duration {
        self.last_elapsed = match (self.start_stamp_s, stamp_s) {
            (Some(start), Some(now)) if now > 0.0 => {
                if self.last_stamp_s.is_none_or(|last| now > last) {
                    self.last_stamp_s = Some(now);
                    self.last_progress = wall;
                }
                Duration::from_secs_f64((now - start).max(0.0))
            }
            _ => {
                self.last_progress = wall;
                wall.saturating_duration_since(self.wall_start)
            }
        };
        self.last_elapsed
    }

    /// How long the robot's clock has not advanced.
    fn stalled_for(&self, wall: Instant) -> Duration {
        wall.saturating_duration_since(self.last_progress)
    }
}
