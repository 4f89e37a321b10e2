//! The robot link's topics and services, with their standard ROS 2 types (the table in
//! `docs/robot-link.md`).

/// Robot → app: the end-effector pose in the base frame, at the control rate.
pub const EE_STATE: &str = "/umr/ee_state";
/// Robot → app: the gripper, 0 open … 1 closed.
pub const GRIPPER_STATE: &str = "/umr/gripper_state";
/// Robot → app: whether the e-stop is latched, on change and at 1 Hz.
pub const ESTOP_STATE: &str = "/umr/estop_state";
/// Robot → app: whether the robot is armed (accepts motion), on change and at 1 Hz.
pub const ARMED_STATE: &str = "/umr/armed_state";
/// App → robot: a timed end-effector path (first point: the current pose at time 0); an
/// empty one means "stop and hold".
pub const EE_TRAJECTORY: &str = "/umr/ee_trajectory";
/// App → robot: the gripper along the same times.
pub const GRIPPER_TRAJECTORY: &str = "/umr/gripper_trajectory";
/// App → robot: a teleoperation target pose, approached at the rate limits.
pub const TELEOP_TARGET: &str = "/umr/teleop_target";
/// App → robot: a counter, at least 10 Hz while commanding.
pub const HEARTBEAT: &str = "/umr/heartbeat";
/// Robot → app, optional: the scene's points.
pub const POINTS: &str = "/umr/points";
/// Simulator → all, with `umr robot --use-sim-time`: simulated time (ROS's `use_sim_time`
/// convention); it must never go back.
pub const CLOCK: &str = "/clock";
/// Driver → simulator: start a new episode whose initial state this seed fixes.
pub const EPISODE_SEED: &str = "/umr/episode_seed";
/// Driver → simulator: JSON `{id, seed, object_moves}` ([`super::episode_start`]): a new
/// episode with objects moved after the seeded placement.
pub const EPISODE_START: &str = "/umr/episode_start";
/// Simulator → driver: JSON with `seed`, `step`, `reward`, `success`, `succeeded`, `done`,
/// `start_id` and `error` (of the last [`EPISODE_START`]).
pub const EPISODE_STATUS: &str = "/umr/episode_status";
/// Service: arm (`true`) or disarm (`false`).
pub const ARM: &str = "/umr/arm";
/// Service: latch the e-stop.
pub const ESTOP: &str = "/umr/estop";
/// Service: release the e-stop (the robot stays disarmed).
pub const CLEAR_ESTOP: &str = "/umr/clear_estop";
/// Service: the server's clock (rosapi's), used for round-trip timing.
pub const GET_TIME: &str = "/rosapi/get_time";

/// `geometry_msgs/msg/PoseStamped`.
pub const POSE_STAMPED: &str = "geometry_msgs/msg/PoseStamped";
/// `std_msgs/msg/Float64`.
pub const FLOAT64: &str = "std_msgs/msg/Float64";
/// `std_msgs/msg/Bool`.
pub const BOOL: &str = "std_msgs/msg/Bool";
/// `std_msgs/msg/UInt64`.
pub const UINT64: &str = "std_msgs/msg/UInt64";
/// `std_msgs/msg/UInt32`.
pub const UINT32: &str = "std_msgs/msg/UInt32";
/// `std_msgs/msg/String`.
pub const STRING: &str = "std_msgs/msg/String";
/// `rosgraph_msgs/msg/Clock`.
pub const CLOCK_TYPE: &str = "rosgraph_msgs/msg/Clock";
/// `trajectory_msgs/msg/MultiDOFJointTrajectory`.
pub const MULTI_DOF_JOINT_TRAJECTORY: &str = "trajectory_msgs/msg/MultiDOFJointTrajectory";
/// `trajectory_msgs/msg/JointTrajectory`.
pub const JOINT_TRAJECTORY: &str = "trajectory_msgs/msg/JointTrajectory";
/// `sensor_msgs/msg/PointCloud2`.
pub const POINT_CLOUD2: &str = "sensor_msgs/msg/PointCloud2";
/// `std_srvs/srv/SetBool`.
pub const SET_BOOL: &str = "std_srvs/srv/SetBool";
/// `std_srvs/srv/Trigger`.
pub const TRIGGER: &str = "std_srvs/srv/Trigger";
/// `rosapi/srv/GetTime`.
pub const GET_TIME_TYPE: &str = "rosapi/srv/GetTime";

/// The topics that command motion, which the safety gate checks.
pub const COMMAND_TOPICS: [&str; 3] = [EE_TRAJECTORY, GRIPPER_TRAJECTORY, TELEOP_TARGET];
