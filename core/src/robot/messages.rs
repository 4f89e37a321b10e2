//! The standard ROS 2 messages the robot link uses, as rosbridge writes them in JSON, read
//! field by field ([`super::json_fields`]) so that a refusal names the field.
//!
//! Only stock types (`geometry_msgs`, `std_msgs`, `trajectory_msgs`, `std_srvs`,
//! `builtin_interfaces`): a ROS 2 stack needs no custom package. ROS 2 time is
//! `{"sec", "nanosec"}`; ROS 1's `{"secs", "nsecs"}` is accepted too. Poses convert to the
//! project's [`Pose`] (`frame_from_ee`), quaternions normalised; a quaternion of norm far from
//! one (below 0.5 or above 2) is refused rather than guessed at.

use nalgebra::{Quaternion as NaQuaternion, Translation3, UnitQuaternion};
use serde_json::{Value, json};

use super::json_fields::{Field, FieldError};
use crate::geometry::Pose;

/// `builtin_interfaces/msg/Time` or `Duration`, in seconds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stamp {
    /// Seconds (may be fractional).
    pub seconds: f64,
}

impl Stamp {
    /// Read `{"sec", "nanosec"}` or ROS 1's `{"secs", "nsecs"}`; missing means zero.
    ///
    /// # Errors
    /// When a member is not an integer in range.
    pub fn read(field: &Field<'_>) -> Result<Self, FieldError> {
        if !field.is_present() {
            return Ok(Self { seconds: 0.0 });
        }
        field.object()?;
        let (sec_key, nsec_key) =
            if field.get("secs").is_present() || field.get("nsecs").is_present() {
                ("secs", "nsecs")
            } else {
                ("sec", "nanosec")
            };
        let sec = field
            .get(sec_key)
            .i64_in(i64::from(i32::MIN), i64::from(i32::MAX), 0)?;
        let nanosec = field.get(nsec_key).i64_in(0, 999_999_999, 0)?;
        Ok(Self {
            seconds: sec as f64 + nanosec as f64 * 1e-9,
        })
    }

    /// ROS 2 JSON: whole seconds rounded down and the nanoseconds in `0..1e9`.
    #[must_use]
    pub fn to_json(self) -> Value {
        let sec = self.seconds.floor();
        let nanosec = ((self.seconds - sec) * 1e9)
            .round()
            .clamp(0.0, 999_999_999.0);
        // Both are whole numbers in range: `sec` by `floor`, `nanosec` by the clamp.
        #[allow(clippy::cast_sign_loss)]
        let nanosec = nanosec as u64;
        json!({"sec": sec as i64, "nanosec": nanosec})
    }
}

/// `std_msgs/msg/Header` (ROS 2 has no `seq`; one sent is ignored).
#[derive(Debug, Clone, PartialEq)]
pub struct Header {
    /// `stamp`.
    pub stamp: Stamp,
    /// `frame_id`.
    pub frame_id: String,
}

impl Header {
    /// Read a header; missing members are zero / empty.
    ///
    /// # Errors
    /// When a member has the wrong type.
    pub fn read(field: &Field<'_>) -> Result<Self, FieldError> {
        let stamp = Stamp::read(&field.get("stamp"))?;
        let frame_id = field
            .get("frame_id")
            .opt_str()?
            .unwrap_or_default()
            .to_owned();
        Ok(Self { stamp, frame_id })
    }

    /// JSON.
    #[must_use]
    pub fn to_json(&self) -> Value {
        json!({"stamp": self.stamp.to_json(), "frame_id": self.frame_id})
    }
}

/// Read `{x, y, z}` (a `Point` or `Vector3`), every member required and finite.
///
/// # Errors
/// The first missing or non-finite member.
pub fn read_xyz(field: &Field<'_>) -> Result<[f64; 3], FieldError> {
    field.object()?;
    Ok([
        field.get("x").f64()?,
        field.get("y").f64()?,
        field.get("z").f64()?,
    ])
}

/// Read a `geometry_msgs/msg/Quaternion` into a unit quaternion.
///
/// # Errors
/// A missing or non-finite member, or a norm outside `[0.5, 2]` (not a rotation).
pub fn read_quaternion(field: &Field<'_>) -> Result<UnitQuaternion<f64>, FieldError> {
    field.object()?;
    let q = NaQuaternion::new(
        field.get("w").f64()?,
        field.get("x").f64()?,
        field.get("y").f64()?,
        field.get("z").f64()?,
    );
    let norm = q.norm();
    if !(0.5..=2.0).contains(&norm) {
        return Err(field.error(format!("has norm {norm:.3}; a rotation needs norm 1")));
    }
    Ok(UnitQuaternion::from_quaternion(q))
}

/// Read a `geometry_msgs/msg/Pose` (`position`, `orientation`) or, with
/// `translation`/`rotation` keys, a `geometry_msgs/msg/Transform`.
///
/// # Errors
/// The first bad member.
pub fn read_pose(
    field: &Field<'_>,
    translation_key: &str,
    rotation_key: &str,
) -> Result<Pose, FieldError> {
    field.object()?;
    let t = read_xyz(&field.get(translation_key))?;
    let q = read_quaternion(&field.get(rotation_key))?;
    Ok(Pose::from_parts(Translation3::new(t[0], t[1], t[2]), q))
}

/// A pose as `geometry_msgs/msg/Pose` JSON.
#[must_use]
pub fn pose_json(pose: &Pose) -> Value {
    let t = pose.translation.vector;
    let q = pose.rotation.quaternion();
    json!({
        "position": {"x": t.x, "y": t.y, "z": t.z},
        "orientation": {"x": q.i, "y": q.j, "z": q.k, "w": q.w},
    })
}

/// A pose as `geometry_msgs/msg/Transform` JSON.
#[must_use]
pub fn transform_json(pose: &Pose) -> Value {
    let t = pose.translation.vector;
    let q = pose.rotation.quaternion();
    json!({
        "translation": {"x": t.x, "y": t.y, "z": t.z},
        "rotation": {"x": q.i, "y": q.j, "z": q.k, "w": q.w},
    })
}

/// `geometry_msgs/msg/PoseStamped`.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseStamped {
    /// `header`.
    pub header: Header,
    /// `pose` as `frame_from_ee`.
    pub pose: Pose,
}

impl PoseStamped {
    /// Read from a `msg`.
    ///
    /// # Errors
    /// The first bad field.
    pub fn read(field: &Field<'_>) -> Result<Self, FieldError> {
        field.object()?;
        Ok(Self {
            header: Header::read(&field.get("header"))?,
            pose: read_pose(&field.get("pose"), "position", "orientation")?,
        })
    }

    /// JSON.
    #[must_use]
    pub fn to_json(&self) -> Value {
        json!({"header": self.header.to_json(), "pose": pose_json(&self.pose)})
    }
}

/// The `data` of `std_msgs/msg/Float64`, finite.
///
/// # Errors
/// When missing or not finite.
pub fn read_float64(field: &Field<'_>) -> Result<f64, FieldError> {
    field.object()?;
    field.get("data").f64()
}

/// The `data` of `std_msgs/msg/Bool` (also `std_srvs/srv/SetBool`'s request).
///
/// # Errors
/// When missing or not a boolean.
pub fn read_bool(field: &Field<'_>) -> Result<bool, FieldError> {
    field.object()?;
    field.get("data").bool()
}

/// The `data` of `std_msgs/msg/UInt64`.
///
/// # Errors
/// When missing or not a non-negative integer.
pub fn read_uint64(field: &Field<'_>) -> Result<u64, FieldError> {
    field.object()?;
    field.get("data").u64()
}

/// The `clock` of `rosgraph_msgs/msg/Clock`, which must be present.
///
/// # Errors
/// When missing or not a time.
pub fn read_clock(field: &Field<'_>) -> Result<Stamp, FieldError> {
    field.object()?;
    let clock = field.get("clock");
    clock.object()?;
    Stamp::read(&clock)
}

/// The `data` of `std_msgs/msg/UInt32`.
///
/// # Errors
/// When missing or not an integer in `0..=u32::MAX`.
pub fn read_uint32(field: &Field<'_>) -> Result<u32, FieldError> {
    field.object()?;
    let data = field.get("data");
    let value = data.u64()?;
    u32::try_from(value)
        .map_err(|_| data.error(format!("must be at most {}, not {value}", u32::MAX)))
}

/// One point of `trajectory_msgs/msg/MultiDOFJointTrajectory` for the single joint `ee`.
#[derive(Debug, Clone, PartialEq)]
pub struct EePoint {
    /// `time_from_start` in seconds.
    pub time_s: f64,
    /// `transforms[0]` as `frame_from_ee`.
    pub pose: Pose,
}

/// `trajectory_msgs/msg/MultiDOFJointTrajectory` with `joint_names: ["ee"]`; an empty one
/// means "stop and hold".
#[derive(Debug, Clone, PartialEq)]
pub struct EeTrajectoryMsg {
    /// `header` (`stamp` zero: start on receipt).
    pub header: Header,
    /// The points.
    pub points: Vec<EePoint>,
}

impl EeTrajectoryMsg {
    /// Read from a `msg`.
    ///
    /// # Errors
    /// A joint name other than `["ee"]`, a point without exactly one transform, or a bad field.
    pub fn read(field: &Field<'_>) -> Result<Self, FieldError> {
        let (header, points) = read_single_joint(field, "ee", |p| {
            let pose = only_item(&p.get("transforms"), "transform (joint \"ee\")", |t| {
                read_pose(t, "translation", "rotation")
            })?;
            Ok(EePoint {
                time_s: Stamp::read(&p.get("time_from_start"))?.seconds,
                pose,
            })
        })?;
        Ok(Self { header, points })
    }

    /// JSON.
    #[must_use]
    pub fn to_json(&self) -> Value {
        let points: Vec<Value> = self
            .points
            .iter()
            .map(|p| {
                json!({
                    "transforms": [transform_json(&p.pose)],
                    "velocities": [],
                    "accelerations": [],
                    "time_from_start": Stamp { seconds: p.time_s }.to_json(),
                })
            })
            .collect();
        single_joint_json(&self.header, "ee", &points)
    }
}

/// One point of `trajectory_msgs/msg/JointTrajectory` for the single joint `gripper`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GripperPoint {
    /// `time_from_start` in seconds.
    pub time_s: f64,
    /// `positions[0]`: 0 open … 1 closed.
    pub closed: f64,
}

/// `trajectory_msgs/msg/JointTrajectory` with `joint_names: ["gripper"]`.
#[derive(Debug, Clone, PartialEq)]
pub struct GripperTrajectoryMsg {
    /// `header`.
    pub header: Header,
    /// The points.
    pub points: Vec<GripperPoint>,
}

impl GripperTrajectoryMsg {
    /// Read from a `msg`.
    ///
    /// # Errors
    /// A joint name other than `["gripper"]`, a position outside `[0, 1]`, or a bad field.
    pub fn read(field: &Field<'_>) -> Result<Self, FieldError> {
        let (header, points) = read_single_joint(field, "gripper", |p| {
            let closed = only_item(&p.get("positions"), "position (joint \"gripper\")", |q| {
                let closed = q.f64()?;
                if (0.0..=1.0).contains(&closed) {
                    Ok(closed)
                } else {
                    Err(q.error(format!("{closed} is outside 0 (open) ..= 1 (closed)")))
                }
            })?;
            Ok(GripperPoint {
                time_s: Stamp::read(&p.get("time_from_start"))?.seconds,
                closed,
            })
        })?;
        Ok(Self { header, points })
    }

    /// JSON.
    #[must_use]
    pub fn to_json(&self) -> Value {
        let points: Vec<Value> = self
            .points
            .iter()
            .map(|p| {
                json!({
                    "positions": [p.closed],
                    "velocities": [],
                    "accelerations": [],
                    "effort": [],
                    "time_from_start": Stamp { seconds: p.time_s }.to_json(),
                })
            })
            .collect();
        single_joint_json(&self.header, "gripper", &points)
    }
}

/// Read a single-joint trajectory (`MultiDOFJointTrajectory` or `JointTrajectory`): its header,
/// and each point through `read_point`; `joint_names` must be `[joint]` unless it has no points.
fn read_single_joint<T>(
    field: &Field<'_>,
    joint: &str,
    read_point: impl Fn(&Field<'_>) -> Result<T, FieldError>,
) -> Result<(Header, Vec<T>), FieldError> {
    field.object()?;
    let header = Header::read(&field.get("header"))?;
    let names_field = field.get("joint_names");
    let names = names_field.items()?;
    let points_field = field.get("points");
    let point_fields = points_field.items()?;
    if !point_fields.is_empty() && (names.len() != 1 || names[0].str()? != joint) {
        return Err(names_field.error(format!("must be [\"{joint}\"]")));
    }
    let points = point_fields
        .iter()
        .map(read_point)
        .collect::<Result<_, _>>()?;
    Ok((header, points))
}

/// A single-joint trajectory's JSON around its points' JSON.
fn single_joint_json(header: &Header, joint: &str, points: &[Value]) -> Value {
    json!({"header": header.to_json(), "joint_names": [joint], "points": points})
}

/// Read the one element of the array `list` (one per joint, and there is one joint).
fn only_item<T>(
    list: &Field<'_>,
    what: &str,
    read: impl FnOnce(&Field<'_>) -> Result<T, FieldError>,
) -> Result<T, FieldError> {
    let items = list.items()?;
    match items.as_slice() {
        [item] => read(item),
        _ => Err(list.error(format!("must hold one {what}, not {}", items.len()))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::json_fields::parse_lenient;
    use nalgebra::Vector3;

    #[test]
    fn clocks_and_uint32s_are_read_or_refused_by_name() {
        let clock = json!({"clock": {"sec": 12, "nanosec": 500_000_000}});
        let read = read_clock(&Field::root("msg", &clock)).unwrap();
        assert!((read.seconds - 12.5).abs() < 1e-12);
        let missing = read_clock(&Field::root("msg", &json!({}))).unwrap_err();
        assert_eq!(missing.to_string(), "msg.clock: is missing");
        assert_eq!(
            read_uint32(&Field::root("msg", &json!({"data": 7}))).unwrap(),
            7
        );
        let big =
            read_uint32(&Field::root("msg", &json!({"data": 5_000_000_000_u64}))).unwrap_err();
        assert!(
            big.to_string()
                .starts_with("msg.data: must be at most 4294967295"),
            "{big}"
        );
        assert!(read_uint32(&Field::root("msg", &json!({}))).is_err());
    }

    #[test]
    fn pose_stamped_round_trips_and_accepts_ros1_time() {
        let pose = Pose::new(Vector3::new(0.4, -0.1, 0.3), Vector3::new(0.2, -0.3, 1.0));
        let msg = PoseStamped {
            header: Header {
                stamp: Stamp { seconds: 12.25 },
                frame_id: "base".into(),
            },
            pose,
        };
        let v = msg.to_json();
        assert_eq!(v["header"]["stamp"]["nanosec"], 250_000_000);
        let back = PoseStamped::read(&Field::root("msg", &v)).unwrap();
        assert!((back.pose.translation.vector - pose.translation.vector).norm() < 1e-12);
        assert!(back.pose.rotation.angle_to(&pose.rotation) < 1e-12);
        assert!((back.header.stamp.seconds - 12.25).abs() < 1e-9);

        let ros1 = serde_json::json!({"secs": 3, "nsecs": 500_000_000});
        assert!((Stamp::read(&Field::root("stamp", &ros1)).unwrap().seconds - 3.5).abs() < 1e-12);
    }

    #[test]
    fn bad_fields_are_named() {
        let v = parse_lenient(
            r#"{"joint_names":["ee"],"points":[{"transforms":[{"translation":{"x":0,"y":0,"z":0},"rotation":{"x":0,"y":0,"z":0,"w":1}}]},
               {"transforms":[{"translation":{"x":0,"y":NaN,"z":0},"rotation":{"x":0,"y":0,"z":0,"w":1}}]}]}"#,
        )
        .unwrap();
        let err = EeTrajectoryMsg::read(&Field::root("msg", &v)).unwrap_err();
        assert_eq!(err.path, "msg.points[1].transforms[0].translation.y");

        let zero_q = serde_json::json!({"pose": {"position": {"x": 0, "y": 0, "z": 0},
            "orientation": {"x": 0, "y": 0, "z": 0, "w": 0}}});
        let err = PoseStamped::read(&Field::root("msg", &zero_q)).unwrap_err();
        assert_eq!(err.path, "msg.pose.orientation");

        let names =
            serde_json::json!({"joint_names": ["finger"], "points": [{"positions": [0.5]}]});
        assert_eq!(
            GripperTrajectoryMsg::read(&Field::root("msg", &names))
                .unwrap_err()
                .path,
            "msg.joint_names"
        );
        let range =
            serde_json::json!({"joint_names": ["gripper"], "points": [{"positions": [1.5]}]});
        assert_eq!(
            GripperTrajectoryMsg::read(&Field::root("msg", &range))
                .unwrap_err()
                .path,
            "msg.points[0].positions[0]"
        );
    }

    #[test]
    fn trajectories_round_trip() {
        let traj = EeTrajectoryMsg {
            header: Header {
                stamp: Stamp { seconds: 0.0 },
                frame_id: "base".into(),
            },
            points: (0..3)
                .map(|i| EePoint {
                    time_s: 0.05 * f64::from(i),
                    pose: Pose::translation(0.4 + 0.01 * f64::from(i), 0.0, 0.2),
                })
                .collect(),
        };
        let back = EeTrajectoryMsg::read(&Field::root("msg", &traj.to_json())).unwrap();
        assert_eq!(back.points.len(), 3);
        assert!((back.points[2].time_s - 0.1).abs() < 1e-9);
        let grip = GripperTrajectoryMsg {
            header: traj.header.clone(),
            points: vec![
                GripperPoint {
                    time_s: 0.0,
                    closed: 0.0,
                },
                GripperPoint {
                    time_s: 0.5,
                    closed: 1.0,
                },
            ],
        };
        assert_eq!(
            GripperTrajectoryMsg::read(&Field::root("msg", &grip.to_json())).unwrap(),
            grip
        );
        let empty = serde_json::json!({"joint_names": [], "points": []});
        assert!(
            EeTrajectoryMsg::read(&Field::root("msg", &empty))
                .unwrap()
                .points
                .is_empty()
        );
    }
}
