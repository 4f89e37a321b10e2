//! The app's end of the robot link: a rosbridge v2 client over `ewebsock` (native and
//! browser), used by the Robot panel and `umr replay`.

pub mod client;

pub use client::{LinkEvent, LinkState, RobotLink, RobotState};
