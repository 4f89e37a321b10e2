//! Dropping the demonstrator's hand from the clouds.
//!
//! A frame keeps the points whose `labels` differ from the hand's id. Frames keep different
//! numbers of points, and an episode has one N, so every frame keeps N' = the fewest any frame
//! keeps, picked evenly along its remaining points (points carry no identity across frames,
//! `docs/episode-format.md`). Colours and per-point layers follow the same points.

use crate::episode::Episode;
use crate::error::EpisodeErrorKind;

use super::HAND_LABEL_KEY;

/// How many points the hand covered.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct HandPointsDropped {
    /// The most hand points in one frame.
    pub most_in_a_frame: usize,
    /// Points per frame before and after.
    pub points_per_frame: (usize, usize),
}

/// `episode` without the points labelled `hand_label`.
pub fn drop_hand_points(
    episode: &Episode,
    hand_label: i64,
) -> Result<(Episode, HandPointsDropped), EpisodeErrorKind> {
    let labels = episode.labels().ok_or_else(|| EpisodeErrorKind::BadArray {
        key: HAND_LABEL_KEY.into(),
        message: format!("names instance {hand_label}, but the episode has no `labels`"),
    })?;
    let n = episode.points_per_frame();
    let kept: Vec<Vec<usize>> = labels
        .chunks(n)
        .map(|frame| {
            frame
                .iter()
                .enumerate()
                .filter(|&(_, &l)| l != hand_label)
                .map(|(i, _)| i)
                .collect()
        })
        .collect();
    let fewest = kept.iter().map(Vec::len).min().unwrap_or(0);
    if fewest == 0 {
        let frame = kept.iter().position(Vec::is_empty).unwrap_or(0);
        return Err(EpisodeErrorKind::BadArray {
            key: HAND_LABEL_KEY.into(),
            message: format!(
                "frame {frame}: every point is labelled {hand_label}, the hand; no scene is left"
            ),
        });
    }
    let picked: Vec<Vec<usize>> = kept
        .iter()
        .map(|k| (0..fewest).map(|i| k[i * k.len() / fewest]).collect())
        .collect();
    let dropped = HandPointsDropped {
        most_in_a_frame: n - fewest,
        points_per_frame: (n, fewest),
    };
    Ok((episode.select_points_per_frame(&picked)?, dropped))
}
