//! What `umr robot` is started with, and the checks made before it listens.

use std::net::SocketAddr;
use std::time::Duration;

use umr_core::robot::safety::SafetyLimits;

/// The server's settings.
#[derive(Debug, Clone)]
pub struct ServerConfig {
    /// Where to listen (port 0: any free port).
    pub listen: SocketAddr,
    /// The token every client must send in an `auth` op first; required off loopback.
    pub token: Option<String>,
    /// Run the built-in simulated robot (`false`: another client is the robot).
    pub simulate: bool,
    /// The safety gate's limits.
    pub limits: SafetyLimits,
    /// Motion stops when the commanding client's heartbeat is older than this.
    pub heartbeat_timeout: Duration,
    /// The control period of the simulated robot and of the watchdog.
    pub control_period: Duration,
    /// Run the watchdog, the limits' timing and the stamps on the simulated time that the
    /// robot behind the gate publishes on `/clock` (ROS's `use_sim_time`); needs `!simulate`.
    pub use_sim_time: bool,
}

impl Default for ServerConfig {
    fn default() -> Self {
        Self {
            listen: SocketAddr::from(([127, 0, 0, 1], 9090)),
            token: None,
            simulate: true,
            limits: SafetyLimits::default(),
            heartbeat_timeout: Duration::from_millis(100),
            control_period: Duration::from_millis(10),
            use_sim_time: false,
        }
    }
}

/// Why the server cannot start.
#[derive(Debug, thiserror::Error)]
pub enum ServerError {
    /// A non-loopback address without a token.
    #[error(
        "{0} is reachable from other machines: refusing to start without --token (every client must then authenticate)"
    )]
    NeedsToken(SocketAddr),
    /// An empty token.
    #[error("the token must not be empty")]
    EmptyToken,
    /// Simulated time without a simulator behind the gate.
    #[error(
        "--use-sim-time needs --no-sim: the simulator behind the gate publishes /clock, the built-in robot runs on the wall clock"
    )]
    SimTimeNeedsExternalRobot,
    /// Limits out of range.
    #[error("safety limits: {0}")]
    Limits(#[from] umr_core::ConfigError),
    /// Binding failed.
    #[error("cannot listen on {addr}: {source}")]
    Bind {
        /// The address.
        addr: SocketAddr,
        /// Why.
        source: std::io::Error,
    },
    /// The runtime could not start.
    #[error("cannot start the server's runtime: {0}")]
    Runtime(std::io::Error),
}

impl ServerConfig {
    /// Check the settings.
    ///
    /// # Errors
    /// A non-loopback bind without a token, an empty token, or limits out of range.
    pub fn validate(&self) -> Result<(), ServerError> {
        if self.token.as_deref().is_some_and(str::is_empty) {
            return Err(ServerError::EmptyToken);
        }
        if !self.listen.ip().is_loopback() && self.token.is_none() {
            return Err(ServerError::NeedsToken(self.listen));
        }
        if self.use_sim_time && self.simulate {
            return Err(ServerError::SimTimeNeedsExternalRobot);
        }
        self.limits.validate()?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn non_loopback_binds_need_a_token() {
        let open = ServerConfig {
            listen: "0.0.0.0:9090".parse().unwrap(),
            ..ServerConfig::default()
        };
        assert!(matches!(open.validate(), Err(ServerError::NeedsToken(_))));
        let with_token = ServerConfig {
            token: Some("s3cret".into()),
            ..open
        };
        assert!(with_token.validate().is_ok());
        assert!(ServerConfig::default().validate().is_ok());
        let empty = ServerConfig {
            token: Some(String::new()),
            ..ServerConfig::default()
        };
        assert!(matches!(empty.validate(), Err(ServerError::EmptyToken)));
        let sim_time_with_builtin = ServerConfig {
            use_sim_time: true,
            ..ServerConfig::default()
        };
        assert!(matches!(
            sim_time_with_builtin.validate(),
            Err(ServerError::SimTimeNeedsExternalRobot)
        ));
        let sim_time = ServerConfig {
            use_sim_time: true,
            simulate: false,
            ..ServerConfig::default()
        };
        assert!(sim_time.validate().is_ok());
    }
}
