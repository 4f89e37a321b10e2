//! `umr robot` and `umr replay`: their arguments, and the options they make.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::Duration;

use clap::Args;
use umr_core::robot::safety::SafetyLimits;

use crate::AppError;
use crate::commands::replay::ReplayOptions;
use crate::robot_server::ServerConfig;

/// Arguments of `umr robot`.
#[derive(Debug, Args)]
pub struct RobotArgs {
    /// Address to listen on; other than loopback needs --token.
    #[arg(long, default_value = "127.0.0.1:9090")]
    pub listen: SocketAddr,
    /// Token every client must send first (the `auth` op's `mac`); also `$UMR_ROBOT_TOKEN`.
    #[arg(long, env = "UMR_ROBOT_TOKEN", hide_env_values = true)]
    pub token: Option<String>,
    /// No built-in simulated robot: another client (e.g. robosuite) is the robot.
    #[arg(long)]
    pub no_sim: bool,
    /// Largest end-effector speed (≤ 1.7, the Franka Panda's).
    #[arg(long, default_value_t = SafetyLimits::default().max_speed_m_s)]
    pub max_speed_m_s: f64,
    /// Largest end-effector acceleration (≤ 13).
    #[arg(long, default_value_t = SafetyLimits::default().max_accel_m_s2)]
    pub max_accel_m_s2: f64,
    /// Largest angular rate (≤ 2.5).
    #[arg(long, default_value_t = SafetyLimits::default().max_angular_rate_rad_s)]
    pub max_angular_rate_rad_s: f64,
    /// Largest angular acceleration (≤ 25).
    #[arg(long, default_value_t = SafetyLimits::default().max_angular_accel_rad_s2)]
    pub max_angular_accel_rad_s2: f64,
    /// Workspace box in the base frame: xmin,ymin,zmin,xmax,ymax,zmax (m).
    #[arg(long, default_value = "-0.8,-0.8,0,0.8,0.8,1.2")]
    pub workspace_m: String,
    /// How far a trajectory may start from the robot's pose (m).
    #[arg(long, default_value_t = SafetyLimits::default().start_tolerance_m)]
    pub start_tolerance_m: f64,
    /// How far its orientation may be (rad).
    #[arg(long, default_value_t = SafetyLimits::default().start_tolerance_rad)]
    pub start_tolerance_rad: f64,
    /// Motion stops when the commanding client's heartbeat is older than this (ms).
    #[arg(long, default_value_t = 100)]
    pub heartbeat_timeout_ms: u64,
}

/// Parse `xmin,ymin,zmin,xmax,ymax,zmax`.
///
/// # Errors
/// Not six finite numbers.
pub fn parse_workspace(text: &str) -> Result<([f64; 3], [f64; 3]), AppError> {
    let values: Vec<f64> = text
        .split(',')
        .map(|v| v.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|e| AppError::InvalidArgument(format!("--workspace-m {text:?}: {e}")))?;
    if values.len() != 6 || values.iter().any(|v| !v.is_finite()) {
        return Err(AppError::InvalidArgument(format!(
            "--workspace-m {text:?}: give six finite numbers xmin,ymin,zmin,xmax,ymax,zmax"
        )));
    }
    Ok((
        [values[0], values[1], values[2]],
        [values[3], values[4], values[5]],
    ))
}

impl TryFrom<RobotArgs> for ServerConfig {
    type Error = AppError;

    fn try_from(a: RobotArgs) -> Result<Self, AppError> {
        let (workspace_min_m, workspace_max_m) = parse_workspace(&a.workspace_m)?;
        if !(1..=1000).contains(&a.heartbeat_timeout_ms) {
            return Err(AppError::InvalidArgument(format!(
                "--heartbeat-timeout-ms must be in 1..=1000, not {}",
                a.heartbeat_timeout_ms
            )));
        }
        let limits = SafetyLimits {
            max_speed_m_s: a.max_speed_m_s,
            max_accel_m_s2: a.max_accel_m_s2,
            max_angular_rate_rad_s: a.max_angular_rate_rad_s,
            max_angular_accel_rad_s2: a.max_angular_accel_rad_s2,
            workspace_min_m,
            workspace_max_m,
            start_tolerance_m: a.start_tolerance_m,
            start_tolerance_rad: a.start_tolerance_rad,
        };
        limits.validate().map_err(|e| super::flag_error(&e))?;
        Ok(Self {
            listen: a.listen,
            token: a.token,
            simulate: !a.no_sim,
            limits,
            heartbeat_timeout: Duration::from_millis(a.heartbeat_timeout_ms),
            ..Self::default()
        })
    }
}

/// Arguments of `umr replay`.
#[derive(Debug, Args)]
pub struct ReplayArgs {
    /// Episode NPZ whose motion to replay.
    pub file: PathBuf,
    /// The robot link's URL.
    #[arg(long, default_value = "ws://127.0.0.1:9090")]
    pub to: String,
    /// Start at this frame (0-based).
    #[arg(long, default_value_t = 0)]
    pub from: usize,
    /// At most this many steps (default: to the end).
    #[arg(long)]
    pub steps: Option<usize>,
    /// Stretch time by this factor (2: half the speed).
    #[arg(long, default_value_t = 1.0)]
    pub time_scale: f64,
    /// Execute after the preview; without it nothing is sent.
    #[arg(long)]
    pub confirm: bool,
    /// Token for a server started with --token; also `$UMR_ROBOT_TOKEN`.
    #[arg(long, env = "UMR_ROBOT_TOKEN", hide_env_values = true)]
    pub token: Option<String>,
    /// Give up connecting after this many seconds.
    #[arg(long, default_value_t = 5.0)]
    pub timeout_s: f64,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

impl TryFrom<ReplayArgs> for ReplayOptions {
    type Error = AppError;

    fn try_from(a: ReplayArgs) -> Result<Self, AppError> {
        if !(a.time_scale.is_finite() && (0.1..=100.0).contains(&a.time_scale)) {
            return Err(AppError::InvalidArgument(format!(
                "--time-scale must be in 0.1..=100, not {}",
                a.time_scale
            )));
        }
        if !(a.timeout_s.is_finite() && a.timeout_s > 0.0) {
            return Err(AppError::InvalidArgument(format!(
                "--timeout-s must be positive, not {}",
                a.timeout_s
            )));
        }
        Ok(Self {
            file: a.file,
            url: a.to,
            from: a.from,
            steps: a.steps,
            time_scale: a.time_scale,
            confirm: a.confirm,
            token: a.token,
            timeout: Duration::from_secs_f64(a.timeout_s),
            json: a.json,
        })
    }
}
