//! `umr robot`, `umr replay` and `umr drive`: their arguments, and the options they make.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::Duration;

use clap::Args;
use umr_core::robot::safety::SafetyLimits;

use crate::AppError;
use crate::commands::drive::DriveOptions;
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
    /// Time the watchdog, the limits and the stamps by the `/clock` that the simulator behind
    /// the gate publishes (ROS's `use_sim_time`; needs --no-sim).
    #[arg(long)]
    pub use_sim_time: bool,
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
            use_sim_time: a.use_sim_time,
            ..Self::default()
        })
    }
}

/// Check `--time-scale` and `--timeout-s` (shared by `replay` and `drive`); the timeout.
pub(super) fn motion_flags(time_scale: f64, timeout_s: f64) -> Result<Duration, AppError> {
    if !(time_scale.is_finite() && (0.1..=100.0).contains(&time_scale)) {
        return Err(AppError::InvalidArgument(format!(
            "--time-scale must be in 0.1..=100, not {time_scale}"
        )));
    }
    if !(timeout_s.is_finite() && timeout_s > 0.0) {
        return Err(AppError::InvalidArgument(format!(
            "--timeout-s must be positive, not {timeout_s}"
        )));
    }
    Ok(Duration::from_secs_f64(timeout_s))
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
        let timeout = motion_flags(a.time_scale, a.timeout_s)?;
        Ok(Self {
            file: a.file,
            url: a.to,
            from: a.from,
            steps: a.steps,
            time_scale: a.time_scale,
            confirm: a.confirm,
            token: a.token,
            timeout,
            json: a.json,
        })
    }
}

/// Arguments of `umr drive`.
#[derive(Debug, Args)]
pub struct DriveArgs {
    /// Checkpoint directory (`model.safetensors` + `config.json`).
    pub model: PathBuf,
    /// The robot link's URL (a robot that publishes `/umr/points`).
    #[arg(long, default_value = "ws://127.0.0.1:9090")]
    pub robot: String,
    /// Ask the simulator for this many episodes, seeds --seed, --seed + 1, ...; without it,
    /// drive the scene as it is, once.
    #[arg(long)]
    pub episodes: Option<u32>,
    /// The first episode's seed (and the policy's).
    #[arg(long, default_value_t = 0)]
    pub seed: u32,
    /// Actions of each predicted chunk to execute before predicting again (the paper: 28 of 32).
    #[arg(long, default_value_t = 28)]
    pub execute: usize,
    /// Chunks per episode at most.
    #[arg(long, default_value_t = 12)]
    pub max_chunks: usize,
    /// Stretch time by this factor (2: half the speed).
    #[arg(long, default_value_t = 1.0)]
    pub time_scale: f64,
    /// The instruction given to the policy (default: the simulator's task, as its episode
    /// status names it, else "pick up the cube and place it on the table").
    #[arg(long)]
    pub instruction: Option<String>,
    /// Execute every chunk without asking (otherwise each is previewed and confirmed at the prompt).
    #[arg(long)]
    pub auto_confirm: bool,
    /// Token for a server started with --token; also `$UMR_ROBOT_TOKEN`.
    #[arg(long, env = "UMR_ROBOT_TOKEN", hide_env_values = true)]
    pub token: Option<String>,
    /// Give up waiting for the robot after this many seconds.
    #[arg(long, default_value_t = 20.0)]
    pub timeout_s: f64,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

impl TryFrom<DriveArgs> for DriveOptions {
    type Error = AppError;

    fn try_from(a: DriveArgs) -> Result<Self, AppError> {
        let timeout = motion_flags(a.time_scale, a.timeout_s)?;
        if a.max_chunks == 0 {
            return Err(AppError::InvalidArgument(
                "--max-chunks must be at least 1".into(),
            ));
        }
        Ok(Self {
            model: a.model,
            url: a.robot,
            token: a.token,
            episodes: a.episodes,
            seed: a.seed,
            execute: a.execute,
            max_chunks: a.max_chunks,
            time_scale: a.time_scale,
            instruction: a.instruction,
            auto_confirm: a.auto_confirm,
            timeout,
            json: a.json,
        })
    }
}
