//! The app's end of the robot link: a rosbridge v2 client over `ewebsock` (native and
//! browser), used by the Robot panel, `umr replay`
//! and `umr drive`; [`policy_chunk`] runs the policy on the robot's live view.

pub mod client;
pub mod policy_chunk;

pub use client::{LinkEvent, LinkState, RobotLink, RobotState};
