//! A declared mapping from the columns of a state (or action) row to the end-effector pose and
//! the gripper. Datasets store what their robot reports — joint positions as often as a pose —
//! so the importers never guess: the user declares the row's layout, left to right, as
//! comma-separated fields, and a layout that does not cover the row exactly is an error.
//!
//! | field | columns | meaning |
//! |---|---|---|
//! | `pos3` | 3 | end-effector position in the world frame (m) |
//! | `quat_xyzw4` | 4 | orientation as a unit quaternion, scalar last (robosuite, `scipy`) |
//! | `quat_wxyz4` | 4 | orientation as a unit quaternion, scalar first |
//! | `axis_angle3` | 3 | orientation as a rotation vector (LIBERO's `ee_ori`) |
//! | `gripper1` | 1 | gripper command, 0 open … 1 closed |
//! | `gripper_pm1` | 1 | gripper command, −1 open … +1 closed (robosuite's action) |
//! | `skipK` | K | columns to ignore (joint positions, velocities …) |
//!
//! Example: robomimic's 7-D action is `skip6,gripper_pm1`; a state of position, quaternion and
//! gripper is `pos3,quat_xyzw4,gripper1`. A layout without an orientation field gives the
//! identity orientation (a position-only state); the import report says so.

use std::fmt;
use std::str::FromStr;

use nalgebra::{Matrix4, Quaternion, Translation3, UnitQuaternion, Vector3};

/// One field of a layout.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LayoutField {
    /// `pos3`
    Position,
    /// `quat_xyzw4`
    QuatXyzw,
    /// `quat_wxyz4`
    QuatWxyz,
    /// `axis_angle3`
    AxisAngle,
    /// `gripper1`
    Gripper,
    /// `gripper_pm1`
    GripperPlusMinus,
    /// `skipK`
    Skip(usize),
}

impl LayoutField {
    fn name(self) -> &'static str {
        match self {
            Self::Position => "pos",
            Self::QuatXyzw => "quat_xyzw",
            Self::QuatWxyz => "quat_wxyz",
            Self::AxisAngle => "axis_angle",
            Self::Gripper => "gripper",
            Self::GripperPlusMinus => "gripper_pm",
            Self::Skip(_) => "skip",
        }
    }

    /// The number of columns it takes.
    #[must_use]
    pub fn width(self) -> usize {
        match self {
            Self::Position | Self::AxisAngle => 3,
            Self::QuatXyzw | Self::QuatWxyz => 4,
            Self::Gripper | Self::GripperPlusMinus => 1,
            Self::Skip(k) => k,
        }
    }

    fn is_rotation(self) -> bool {
        matches!(self, Self::QuatXyzw | Self::QuatWxyz | Self::AxisAngle)
    }

    fn is_gripper(self) -> bool {
        matches!(self, Self::Gripper | Self::GripperPlusMinus)
    }
}

/// A declared row layout: fields left to right.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StateLayout {
    fields: Vec<(LayoutField, usize)>,
    width: usize,
}

/// A layout that cannot be parsed, or that does not fit a row.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("state layout `{layout}`: {message}")]
pub struct LayoutError {
    /// The layout as written.
    pub layout: String,
    /// What is wrong.
    pub message: String,
}

impl FromStr for StateLayout {
    type Err = LayoutError;

    fn from_str(text: &str) -> Result<Self, LayoutError> {
        let fail = |message: String| LayoutError {
            layout: text.to_owned(),
            message,
        };
        let mut fields = Vec::new();
        let mut width = 0;
        for token in text.split(',').map(str::trim) {
            let digits = token.len() - token.chars().rev().take_while(char::is_ascii_digit).count();
            let (name, count) = token.split_at(digits);
            let count: usize = count.parse().map_err(|_| {
                fail(format!(
                    "field `{token}` has no column count (write e.g. `pos3`, `skip7`)"
                ))
            })?;
            let field = match name {
                "pos" => LayoutField::Position,
                "quat_xyzw" => LayoutField::QuatXyzw,
                "quat_wxyz" => LayoutField::QuatWxyz,
                "axis_angle" => LayoutField::AxisAngle,
                "gripper" => LayoutField::Gripper,
                "gripper_pm" => LayoutField::GripperPlusMinus,
                "skip" if count > 0 => LayoutField::Skip(count),
                _ => {
                    return Err(fail(format!(
                        "unknown field `{token}` (known: pos3, quat_xyzw4, quat_wxyz4, axis_angle3, gripper1, gripper_pm1, skipK)"
                    )));
                }
            };
            if field.width() != count {
                return Err(fail(format!(
                    "field `{token}`: `{}` takes {} columns",
                    field.name(),
                    field.width()
                )));
            }
            let repeated = fields.iter().any(|(f, _): &(LayoutField, usize)| {
                !matches!(field, LayoutField::Skip(_))
                    && (*f == field
                        || (f.is_rotation() && field.is_rotation())
                        || (f.is_gripper() && field.is_gripper()))
            });
            if repeated {
                return Err(fail(format!(
                    "field `{token}` repeats what an earlier field declares"
                )));
            }
            fields.push((field, width));
            width += count;
        }
        let layout = Self { fields, width };
        if layout.has_rotation() && !layout.has_pose() {
            return Err(fail(
                "it declares an orientation without a position (`pos3`)".into(),
            ));
        }
        Ok(layout)
    }
}

impl fmt::Display for StateLayout {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let names: Vec<String> = self
            .fields
            .iter()
            .map(|(field, _)| format!("{}{}", field.name(), field.width()))
            .collect();
        write!(f, "{}", names.join(","))
    }
}

impl StateLayout {
    /// The number of columns it covers.
    #[must_use]
    pub fn width(&self) -> usize {
        self.width
    }

    /// Whether it declares an end-effector position.
    #[must_use]
    pub fn has_pose(&self) -> bool {
        self.column(LayoutField::Position).is_some()
    }

    /// Whether it declares an orientation.
    #[must_use]
    pub fn has_rotation(&self) -> bool {
        self.fields.iter().any(|(f, _)| f.is_rotation())
    }

    /// Whether it declares a gripper command.
    #[must_use]
    pub fn has_gripper(&self) -> bool {
        self.fields.iter().any(|(f, _)| f.is_gripper())
    }

    fn column(&self, field: LayoutField) -> Option<usize> {
        self.fields
            .iter()
            .find(|(f, _)| *f == field)
            .map(|(_, at)| *at)
    }

    /// Check that rows of `columns` columns are what the layout covers.
    pub fn check_fits(&self, columns: usize) -> Result<(), LayoutError> {
        if columns == self.width {
            Ok(())
        } else {
            Err(LayoutError {
                layout: self.to_string(),
                message: format!("covers {} columns but the rows have {columns}", self.width),
            })
        }
    }

    /// `world_from_ee` of one row (of [`Self::width`] columns), or why the row gives none
    /// (a quaternion of zero length). `None` when the layout declares no position.
    #[must_use]
    pub fn world_from_ee(&self, row: &[f64]) -> Option<Result<Matrix4<f64>, String>> {
        let at = self.column(LayoutField::Position)?;
        if row.len() < self.width {
            return Some(Err(format!(
                "the row has {} columns, the layout covers {}",
                row.len(),
                self.width
            )));
        }
        let translation = Translation3::new(row[at], row[at + 1], row[at + 2]);
        let rotation =
            self.fields.iter().find_map(|(field, at)| {
                let at = *at;
                let quaternion = |w: f64, x: f64, y: f64, z: f64| {
                    let q = Quaternion::new(w, x, y, z);
                    if q.norm() > 1e-9 && q.norm().is_finite() {
                        Ok(UnitQuaternion::from_quaternion(q))
                    } else {
                        Err(format!("quaternion {q:?} has no direction"))
                    }
                };
                match field {
                    LayoutField::QuatXyzw => {
                        Some(quaternion(row[at + 3], row[at], row[at + 1], row[at + 2]))
                    }
                    LayoutField::QuatWxyz => {
                        Some(quaternion(row[at], row[at + 1], row[at + 2], row[at + 3]))
                    }
                    LayoutField::AxisAngle => Some(Ok(UnitQuaternion::from_scaled_axis(
                        Vector3::new(row[at], row[at + 1], row[at + 2]),
                    ))),
                    _ => None,
                }
            });
        Some(match rotation.unwrap_or(Ok(UnitQuaternion::identity())) {
            Ok(rotation) => {
                Ok(nalgebra::Isometry3::from_parts(translation, rotation).to_homogeneous())
            }
            Err(message) => Err(message),
        })
    }

    /// The gripper command of one row in [0, 1] (0 open), `None` when the layout declares none.
    /// `gripper_pm1` maps −1 … +1 onto 0 … 1, clamped (policy outputs overshoot a little).
    #[must_use]
    pub fn gripper(&self, row: &[f64]) -> Option<f64> {
        self.fields.iter().find_map(|(field, at)| match field {
            LayoutField::Gripper => row.get(*at).copied(),
            LayoutField::GripperPlusMinus => {
                row.get(*at).map(|&v| f64::midpoint(v, 1.0).clamp(0.0, 1.0))
            }
            _ => None,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layouts_parse_round_trip_and_refuse_what_they_cannot_mean() {
        let layout: StateLayout = "pos3, quat_xyzw4,gripper1".parse().unwrap();
        assert_eq!(layout.to_string(), "pos3,quat_xyzw4,gripper1");
        assert_eq!(layout.width(), 8);
        assert!(layout.check_fits(8).is_ok());
        assert!(
            layout
                .check_fits(9)
                .unwrap_err()
                .to_string()
                .contains("have 9")
        );
        for (text, says) in [
            ("pos3,quat_xyzw3", "takes 4"),
            ("pos,gripper1", "column count"),
            ("pos3,euler3", "unknown field `euler3`"),
            ("pos3,quat_xyzw4,axis_angle3", "repeats"),
            ("gripper1,gripper_pm1", "repeats"),
            ("quat_xyzw4,skip3", "without a position"),
            ("skip0", "unknown"),
        ] {
            let message = text.parse::<StateLayout>().unwrap_err().to_string();
            assert!(message.contains(says), "{text}: {message}");
        }
    }

    #[test]
    fn rows_give_the_pose_and_gripper_they_declare() {
        let rotation = UnitQuaternion::from_euler_angles(0.3, -0.2, 1.1);
        let q = rotation.quaternion();
        let xyzw: StateLayout = "skip2,pos3,quat_xyzw4,gripper_pm1".parse().unwrap();
        let row = [9.0, 9.0, 0.1, 0.2, 0.3, q.i, q.j, q.k, q.w, 0.5];
        let pose = xyzw.world_from_ee(&row).unwrap().unwrap();
        let expected = nalgebra::Isometry3::from_parts(Translation3::new(0.1, 0.2, 0.3), rotation)
            .to_homogeneous();
        assert!((pose - expected).abs().max() < 1e-12);
        assert!((xyzw.gripper(&row).unwrap() - 0.75).abs() < 1e-12);
        let wxyz: StateLayout = "pos3,quat_wxyz4".parse().unwrap();
        let row = [0.1, 0.2, 0.3, q.w, q.i, q.j, q.k];
        assert!(
            (wxyz.world_from_ee(&row).unwrap().unwrap() - expected)
                .abs()
                .max()
                < 1e-12
        );
        assert_eq!(wxyz.gripper(&row), None);
        let axis: StateLayout = "pos3,axis_angle3".parse().unwrap();
        let v = rotation.scaled_axis();
        let row = [0.1, 0.2, 0.3, v.x, v.y, v.z];
        assert!(
            (axis.world_from_ee(&row).unwrap().unwrap() - expected)
                .abs()
                .max()
                < 1e-12
        );
        let zero: StateLayout = "pos3,quat_xyzw4".parse().unwrap();
        assert!(zero.world_from_ee(&[0.0; 7]).unwrap().is_err());
        let grip: StateLayout = "skip6,gripper_pm1".parse().unwrap();
        assert!(grip.world_from_ee(&[0.0; 7]).is_none());
        assert_eq!(
            grip.gripper(&[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.3]),
            Some(1.0)
        );
    }
}
