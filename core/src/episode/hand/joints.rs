//! The 21 hand keypoints and the two joint orders they come in.
//!
//! * `OpenPose`'s, which `WiLoR` and `HaMeR` output: 0 wrist; 1–4 thumb CMC, MCP, IP, tip;
//!   5–8 index MCP, PIP, DIP, tip; 9–12 middle; 13–16 ring; 17–20 little.
//! * MANO's own: 0 wrist; 1–3 index, 4–6 middle, 7–9 little, 10–12 ring, 13–15 thumb (each
//!   from the palm outwards), then the five tips 16–20 in the order thumb, index, middle, ring,
//!   little.

use std::fmt;
use std::str::FromStr;

/// Number of keypoints per hand.
pub const HAND_KEYPOINTS: usize = 21;

/// The order of a hand's 21 keypoints.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum HandOrder {
    /// `OpenPose` (`WiLoR`, `HaMeR`): fingers thumb to little, each from the palm to the tip.
    #[default]
    OpenPose,
    /// MANO: index, middle, little, ring, thumb joints, then the tips thumb to little.
    Mano,
}

impl HandOrder {
    /// Its name on the command line and in the `hand_order` key.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::OpenPose => "openpose",
            Self::Mano => "mano",
        }
    }

    /// Where the joints the virtual gripper uses sit in this order.
    #[must_use]
    pub fn joints(self) -> HandJoints {
        match self {
            Self::OpenPose => HandJoints {
                wrist: 0,
                thumb: [1, 2, 3, 4],
                index: [5, 6, 7, 8],
                knuckles: [5, 9, 13, 17],
            },
            Self::Mano => HandJoints {
                wrist: 0,
                thumb: [13, 14, 15, 16],
                index: [1, 2, 3, 17],
                knuckles: [1, 4, 10, 7],
            },
        }
    }
}

impl fmt::Display for HandOrder {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for HandOrder {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        match s.to_ascii_lowercase().as_str() {
            "openpose" => Ok(Self::OpenPose),
            "mano" => Ok(Self::Mano),
            other => Err(format!(
                "unknown hand joint order `{other}` (expected `openpose` or `mano`)"
            )),
        }
    }
}

/// Indices, into one frame's 21 keypoints, of the joints the virtual gripper is built from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct HandJoints {
    /// The wrist.
    pub wrist: usize,
    /// Thumb CMC, MCP, IP and tip.
    pub thumb: [usize; 4],
    /// Index MCP, PIP, DIP and tip.
    pub index: [usize; 4],
    /// The MCP knuckles of the index, middle, ring and little fingers.
    pub knuckles: [usize; 4],
}

impl HandJoints {
    /// The thumb's tip.
    #[must_use]
    pub fn thumb_tip(&self) -> usize {
        self.thumb[3]
    }

    /// The index finger's tip.
    #[must_use]
    pub fn index_tip(&self) -> usize {
        self.index[3]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_orders_name_every_keypoint_at_most_once_and_parse_back() {
        for order in [HandOrder::OpenPose, HandOrder::Mano] {
            let j = order.joints();
            let mut used: Vec<usize> = [j.wrist]
                .iter()
                .chain(&j.thumb)
                .chain(&j.index)
                .chain(&j.knuckles[1..])
                .copied()
                .collect();
            assert_eq!(
                j.knuckles[0], j.index[0],
                "{order}: the index knuckle is its MCP"
            );
            used.sort_unstable();
            used.dedup();
            assert_eq!(used.len(), 12, "{order}");
            assert!(used.iter().all(|&i| i < HAND_KEYPOINTS));
            assert_eq!(order.name().parse::<HandOrder>(), Ok(order));
        }
        assert!("mediapipe".parse::<HandOrder>().is_err());
        // MANO's tips come last, thumb first.
        assert_eq!(HandOrder::Mano.joints().thumb_tip(), 16);
        assert_eq!(HandOrder::Mano.joints().index_tip(), 17);
        assert_eq!(HandOrder::OpenPose.joints().index_tip(), 8);
    }
}
