//! The errors of `umr_core`. Every message names what was wrong and where: the file, the NPZ
//! key, the frame index and the offending value.

use std::fmt;

use crate::episode::npy::NpyError;
use crate::fs::FileError;

/// An error of an operation on the contents of a file, with the file named in front, so that
/// errors of in-memory work (DES, segmentation, geometry) still say which file they concern.
///
/// ```
/// use umr_core::error::InFile;
/// use umr_core::GeometryError;
/// let e = InFile::new("a.npz", GeometryError::ZeroHorizon);
/// assert_eq!(e.to_string(), "a.npz: the horizon must be at least 1");
/// ```
#[derive(Debug, thiserror::Error)]
#[error("{file}: {error}")]
pub struct InFile<E: std::error::Error + 'static> {
    /// The file.
    pub file: String,
    /// What went wrong.
    #[source]
    pub error: E,
}

impl<E: std::error::Error + 'static> InFile<E> {
    /// `error` about `file`.
    pub fn new(file: impl fmt::Display, error: E) -> Self {
        Self {
            file: file.to_string(),
            error,
        }
    }
}

/// A setting outside the range it is defined on, naming the field (as in the config struct),
/// the range and the value.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{field} must be {expected}, not {value}")]
pub struct ConfigError {
    /// The field, e.g. `translate_m`.
    pub field: &'static str,
    /// What it must be, e.g. `a finite distance >= 0`.
    pub expected: &'static str,
    /// The value given.
    pub value: String,
}

impl ConfigError {
    /// Check that `value` of `field` satisfies `ok`, else name what it must be.
    pub fn check<T: fmt::Display>(
        field: &'static str,
        value: T,
        ok: bool,
        expected: &'static str,
    ) -> Result<(), Self> {
        if ok {
            Ok(())
        } else {
            Err(Self {
                field,
                expected,
                value: value.to_string(),
            })
        }
    }
}

/// Errors of the geometry functions.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GeometryError {
    /// A 6-D rotation whose columns do not define a unique rotation.
    #[error("degenerate 6-D rotation: {reason}")]
    DegenerateRot6d {
        /// What made it degenerate.
        reason: String,
    },
    /// A 10-D action with a NaN or infinite entry.
    #[error("action entry {index} is not finite ({value})")]
    NonFiniteAction {
        /// Index in the 10-vector.
        index: usize,
        /// The value.
        value: f64,
    },
    /// A chunk was requested on a trajectory with no poses.
    #[error("the trajectory has no frames")]
    EmptyTrajectory,
    /// `H = 0`.
    #[error("the horizon must be at least 1")]
    ZeroHorizon,
    /// The frame index is past the end of the trajectory.
    #[error("frame {frame} is out of range: the episode has {frames} frames (0..={last})", last = frames.saturating_sub(1))]
    FrameOutOfRange {
        /// The requested frame.
        frame: usize,
        /// Number of frames.
        frames: usize,
    },
    /// Pose and gripper sequences differ in length.
    #[error("{poses} poses but {gripper} gripper values")]
    LengthMismatch {
        /// Number of poses.
        poses: usize,
        /// Number of gripper values.
        gripper: usize,
    },
}

/// An error reading, validating or writing an episode, naming the file it concerns.
#[derive(Debug, thiserror::Error)]
pub struct EpisodeError {
    /// The file (or buffer name) the error is about.
    pub file: String,
    /// What is wrong.
    pub kind: EpisodeErrorKind,
}

impl fmt::Display for EpisodeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.file, self.kind)
    }
}

impl EpisodeError {
    /// Attach a file name to an error kind.
    pub fn new(file: impl Into<String>, kind: EpisodeErrorKind) -> Self {
        Self {
            file: file.into(),
            kind,
        }
    }
}

/// What is wrong with an episode file or value.
#[derive(Debug, thiserror::Error)]
pub enum EpisodeErrorKind {
    /// The file could not be opened, read or written.
    #[error("{action}: {error}")]
    Io {
        /// What was being done.
        action: &'static str,
        /// The operating-system error.
        error: std::io::Error,
    },
    /// Not a zip archive, or a truncated or corrupted one.
    #[error("not a readable NPZ (zip) archive: {0}")]
    Archive(String),
    /// A required key is absent.
    #[error("missing required key `{0}`")]
    MissingKey(&'static str),
    /// An array is not a readable `.npy` file.
    #[error("key `{key}`: {error}")]
    Npy {
        /// The NPZ key.
        key: String,
        /// What is wrong with it.
        #[source]
        error: NpyError,
    },
    /// An array has the wrong dtype or shape, or a value it may not hold.
    #[error("key `{key}`: {message}")]
    BadArray {
        /// The NPZ key.
        key: String,
        /// What is wrong.
        message: String,
    },
    /// An array's frame count disagrees with `points`.
    #[error("key `{key}` has {found} frames but `points` has {expected}")]
    FrameCountMismatch {
        /// The NPZ key.
        key: String,
        /// Its first dimension.
        found: usize,
        /// The number of frames of `points`.
        expected: usize,
    },
    /// A NaN or infinite value.
    #[error("key `{key}`, frame {frame}: non-finite value {value}")]
    NonFinite {
        /// The NPZ key.
        key: String,
        /// Frame index.
        frame: usize,
        /// The value.
        value: f64,
    },
    /// A hand demonstration's keypoints that give no virtual gripper.
    #[error("key `hand_keypoints` ({order} order), frame {frame}: {message}")]
    HandFrame {
        /// Frame index.
        frame: usize,
        /// The joint order they were read in.
        order: &'static str,
        /// What is wrong.
        message: String,
    },
    /// An end-effector pose that is not a rigid transform.
    #[error("key `ee_pose`, frame {frame}: {message}")]
    BadPose {
        /// Frame index.
        frame: usize,
        /// What is wrong.
        message: String,
    },
    /// Timestamps must increase strictly.
    #[error("key `timestamps`, frame {frame}: {value} s does not come after {previous} s of frame {prev_frame}", prev_frame = frame - 1)]
    NonIncreasingTimestamps {
        /// Frame index (≥ 1).
        frame: usize,
        /// Its timestamp.
        value: f64,
        /// The previous timestamp.
        previous: f64,
    },
    /// Gripper value outside [0, 1].
    #[error("key `gripper`, frame {frame}: value {value} is outside [0, 1]")]
    GripperOutOfRange {
        /// Frame index.
        frame: usize,
        /// The value.
        value: f64,
    },
    /// A frame count or point count of zero.
    #[error("key `points`: {0}")]
    Empty(&'static str),
    /// A file or directory of no format UMR Studio reads, or asked for what its format has not.
    #[error("{0}")]
    Format(String),
}

impl From<FileError> for EpisodeError {
    fn from(error: FileError) -> Self {
        Self::new(
            error.file,
            EpisodeErrorKind::Io {
                action: error.action,
                error: error.error,
            },
        )
    }
}
