//! `umr robot`: a rosbridge v2-compatible server with a topic and service relay, the safety
//! gate in front of whichever robot is connected, and a built-in simulated robot (native only).
//! The protocol, the gate and the robot model are `umr_core::robot`'s; this module adds the
//! clients, queues, clocks and sockets.

pub mod config;
pub mod hub;
pub mod outbox;
pub mod server;

pub use config::{ServerConfig, ServerError};
pub use hub::{Hub, HubStats};
pub use server::RobotServer;
