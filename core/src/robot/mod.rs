//! The robot link's platform-independent half: the rosbridge v2 protocol, the standard ROS 2
//! messages it carries, the safety gate with its limits, the trajectories the app sends, and the
//! simulated robot. No I/O: the native server (`umr robot`), the app's client and the browser
//! all use these.
//!
//! Frames: `base` is the robot's base frame, in which it reports `base_from_ee` on
//! `/umr/ee_state` and takes commands. A demonstration's motion is sent as its Ego Trajectory
//! (eq. 4) re-anchored at the robot's pose ([`trajectory`]).

pub mod episode_start;
pub mod gate;
pub mod json_fields;
pub mod messages;
pub mod point_cloud;
pub mod rosbridge;
pub mod safety;
pub mod sim_robot;
pub mod topics;
pub mod trajectory;
