//! The gripper command over an episode: when it is closed, its closed runs, and the events
//! where it changes state. Every consumer (segmentation cues, DES carries, phase scores, the
//! summary, the viewer's timeline) reads the runs from here, so they agree on what "closed"
//! means.
//!
//! A frame is closed when `g_t ≥ 0.5`. A closed run is a maximal `[close, open)` of closed
//! frames; `open = T` when it never opens. Events sit at the first frame of a new state: a
//! close event at `close` unless the run starts at frame 0 (the episode begins closed, nothing
//! closed), an open event at `open` unless the run lasts to the end.

use serde::Serialize;

/// Gripper threshold: a value ≥ 0.5 is closed.
pub const GRIPPER_CLOSED_THRESHOLD: f64 = 0.5;

/// Whether a gripper command is closed.
#[must_use]
pub fn is_closed(command: f64) -> bool {
    command >= GRIPPER_CLOSED_THRESHOLD
}

/// A maximal run of closed frames, half-open.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ClosedRun {
    /// First closed frame.
    pub close: usize,
    /// First open frame after it (the frame count when it never opens).
    pub open: usize,
}

/// The closed runs of `gripper`, in order.
///
/// ```
/// use umr_core::episode::gripper::{ClosedRun, closed_runs};
/// let runs = closed_runs(&[1.0, 0.0, 0.2, 0.9, 1.0, 0.1, 0.8]);
/// assert_eq!(runs, vec![
///     ClosedRun { close: 0, open: 1 },
///     ClosedRun { close: 3, open: 5 },
///     ClosedRun { close: 6, open: 7 },
/// ]);
/// ```
#[must_use]
pub fn closed_runs(gripper: &[f64]) -> Vec<ClosedRun> {
    let mut out = Vec::new();
    let mut start = None;
    for (t, &g) in gripper.iter().enumerate() {
        match (start, is_closed(g)) {
            (None, true) => start = Some(t),
            (Some(close), false) => {
                out.push(ClosedRun { close, open: t });
                start = None;
            }
            _ => {}
        }
    }
    if let Some(close) = start {
        out.push(ClosedRun {
            close,
            open: gripper.len(),
        });
    }
    out
}

/// Direction of a gripper event.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum GripperEventKind {
    /// The command crossed 0.5 upwards.
    Close,
    /// The command crossed 0.5 downwards.
    Open,
}

impl GripperEventKind {
    /// `close` or `open`, as in JSON.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Close => "close",
            Self::Open => "open",
        }
    }
}

/// A gripper event at the first frame of the new state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct GripperEvent {
    /// Frame index (0-based).
    pub frame: usize,
    /// Close or open.
    pub kind: GripperEventKind,
}

/// Gripper events: frame `t` is an event when `g[t-1]` and `g[t]` lie on different sides of
/// 0.5 (the boundaries of the closed runs inside the episode).
///
/// ```
/// use umr_core::episode::gripper::{gripper_events, GripperEventKind};
/// let events = gripper_events(&[0.0, 0.2, 0.9, 1.0, 0.1]);
/// assert_eq!(events.len(), 2);
/// assert_eq!((events[0].frame, events[0].kind), (2, GripperEventKind::Close));
/// assert_eq!((events[1].frame, events[1].kind), (4, GripperEventKind::Open));
/// // Closed from the first frame: a run, but no close event.
/// assert_eq!(gripper_events(&[1.0, 1.0, 0.0]).len(), 1);
/// ```
#[must_use]
pub fn gripper_events(gripper: &[f64]) -> Vec<GripperEvent> {
    let mut events = Vec::new();
    for run in closed_runs(gripper) {
        if run.close > 0 {
            events.push(GripperEvent {
                frame: run.close,
                kind: GripperEventKind::Close,
            });
        }
        if run.open < gripper.len() {
            events.push(GripperEvent {
                frame: run.open,
                kind: GripperEventKind::Open,
            });
        }
    }
    events
}
