//! `umr robot`: serve the robot link until Ctrl-C.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use crate::AppError;
use crate::robot_server::{RobotServer, ServerConfig};

/// Serve with `config` until `stop` is set; returns the closing counters.
///
/// # Errors
/// When the server cannot start (settings, address).
pub fn run(
    config: ServerConfig,
    stop: &AtomicBool,
    on_start: &mut dyn FnMut(&str),
) -> Result<String, AppError> {
    let simulate = config.simulate;
    let limits = config.limits;
    let server = RobotServer::start(config)?;
    on_start(&format!(
        "umr robot: listening on {} ({}); limits {} m/s, {} rad/s; Ctrl-C stops",
        server.url(),
        if simulate {
            "built-in simulated robot, disarmed"
        } else {
            "no simulated robot: waiting for one to publish /umr/ee_state"
        },
        limits.max_speed_m_s,
        limits.max_angular_rate_rad_s,
    ));
    while !stop.load(Ordering::Relaxed) {
        std::thread::sleep(Duration::from_millis(100));
    }
    let stats = server.stats();
    server.stop();
    Ok(format!(
        "umr robot: stopped; {} messages published, {} commands admitted, {} refused, {} stops, {} dropped from full queues",
        stats.published, stats.admitted, stats.refused, stats.stops, stats.dropped
    ))
}
