//! What the policy sees at frame t (paper Sec. III-B.1), with every index chosen outside the
//! network so that it is deterministic and can be handed to an independent implementation:
//!
//! - the cloud subsampled to a fixed size by farthest-point sampling (FPS) from a seeded start;
//! - a virtual gripper cloud, points on a parallel-jaw model whose fingers open with the gripper
//!   state, placed at `C_t = W T_{E,t}` (the official code represents the robot state as points);
//! - the token centres: fine ones by FPS on the foreground (the teacher's q in training,
//!   `PriorSeg`'s at inference) plus the gripper points, coarse ones by FPS on the background,
//!   each with its k nearest points; fewer candidates than centres pads with a mask.
//!
//! Coordinates exist in both frames: World (W) and Ego (`E_t`, `p^E = C_t⁻¹ p^W`).

use crate::rng::SplitMix64;

/// Farthest-point sampling: `count` indices into `points` (all of them when there are fewer),
/// starting from a seeded random point, each next one the farthest from those chosen.
#[must_use]
pub fn farthest_point_sampling(points: &[[f32; 3]], count: usize, seed: u64) -> Vec<usize> {
    if points.is_empty() || count == 0 {
        return Vec::new();
    }
    if count >= points.len() {
        return (0..points.len()).collect();
    }
    let mut chosen = Vec::with_capacity(count);
    let mut nearest = vec![f32::INFINITY; points.len()];
    let mut current = SplitMix64::new(seed).index(points.len()).unwrap_or(0);
    for _ in 0..count {
        chosen.push(current);
        let c = points[current];
        let mut best = (0usize, -1f32);
        for (i, p) in points.iter().enumerate() {
            let d = (p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2) + (p[2] - c[2]).powi(2);
            if d < nearest[i] {
                nearest[i] = d;
            }
            if nearest[i] > best.1 {
                best = (i, nearest[i]);
            }
        }
        current = best.0;
    }
    chosen
}

/// The `k` nearest of `points` to `centre` (brute force, ties by index), nearest first; fewer
/// when there are fewer points.
#[must_use]
pub fn nearest_indices(points: &[[f32; 3]], centre: [f32; 3], k: usize) -> Vec<usize> {
    let mut order: Vec<(f32, usize)> = points
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let d = (p[0] - centre[0]).powi(2)
                + (p[1] - centre[1]).powi(2)
                + (p[2] - centre[2]).powi(2);
            (d, i)
        })
        .collect();
    let k = k.min(order.len());
    if k == 0 {
        return Vec::new();
    }
    order.select_nth_unstable_by(k - 1, |a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    order.truncate(k);
    order.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    order.into_iter().map(|(_, i)| i).collect()
}

/// Half the opening of the virtual gripper's fingers when fully open (m).
pub const GRIPPER_HALF_OPENING_M: f32 = 0.04;
/// Length of the virtual fingers along the approach axis (m).
pub const FINGER_LENGTH_M: f32 = 0.05;

/// Points on a parallel-jaw gripper in its own frame E (fingers along −z… 0 toward the tool
/// point, opening along y), `count` of them: a palm bar and two fingers, which close from
/// [`GRIPPER_HALF_OPENING_M`] at `gripper = 0` (open) to 0 at 1 (closed).
#[must_use]
#[allow(clippy::cast_precision_loss)]
pub fn virtual_gripper_in_ee(count: usize, gripper: f64) -> Vec<[f32; 3]> {
    #[allow(clippy::cast_possible_truncation)]
    let half = GRIPPER_HALF_OPENING_M * (1.0 - gripper.clamp(0.0, 1.0) as f32);
    let per_part = count.div_ceil(3).max(1);
    (0..count)
        .map(|i| {
            let part = i / per_part;
            let s = (i % per_part) as f32 / (per_part.max(2) - 1) as f32;
            match part {
                // The palm: a bar across the opening, behind the fingers.
                0 => [
                    0.0,
                    (2.0 * s - 1.0) * GRIPPER_HALF_OPENING_M,
                    -FINGER_LENGTH_M,
                ],
                1 => [0.0, half, -FINGER_LENGTH_M * (1.0 - s)],
                _ => [0.0, -half, -FINGER_LENGTH_M * (1.0 - s)],
            }
        })
        .collect()
}

/// The token centres and groups of one stream's cloud (indices into the observation's points,
/// which are the subsampled cloud followed by the gripper points).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct TokenGroups {
    /// Fine centres (foreground and gripper), at most the configured number.
    pub fine_centres: Vec<usize>,
    /// Their k nearest points each.
    pub fine_neighbours: Vec<Vec<usize>>,
    /// Coarse centres (background).
    pub coarse_centres: Vec<usize>,
    /// Their k nearest points each.
    pub coarse_neighbours: Vec<Vec<usize>>,
}

/// Choose the token centres: fine ones by FPS among the points marked `foreground` (gripper
/// points count as foreground), coarse ones by FPS among the rest, each grouped with its
/// `k_fine` or `k_coarse` nearest points of the whole cloud. The groups do not depend on the
/// frame the coordinates are in (the two streams' points differ by one rigid motion), so one
/// set serves both streams.
#[must_use]
pub fn token_groups(
    points: &[[f32; 3]],
    foreground: &[bool],
    (fine, k_fine): (usize, usize),
    (coarse, k_coarse): (usize, usize),
    seed: u64,
) -> TokenGroups {
    let split = |want: bool| -> Vec<usize> {
        (0..points.len())
            .filter(|&i| foreground.get(i).copied().unwrap_or(false) == want)
            .collect()
    };
    let pick = |pool: Vec<usize>, count: usize, salt: u64| -> Vec<usize> {
        let coordinates: Vec<[f32; 3]> = pool.iter().map(|&i| points[i]).collect();
        farthest_point_sampling(&coordinates, count, seed ^ salt)
            .into_iter()
            .map(|j| pool[j])
            .collect()
    };
    let fine_centres = pick(split(true), fine, 0x51);
    let coarse_centres = pick(split(false), coarse, 0xC0);
    let group = |centres: &[usize], k: usize| -> Vec<Vec<usize>> {
        centres
            .iter()
            .map(|&c| nearest_indices(points, points[c], k))
            .collect()
    };
    TokenGroups {
        fine_neighbours: group(&fine_centres, k_fine),
        coarse_neighbours: group(&coarse_centres, k_coarse),
        fine_centres,
        coarse_centres,
    }
}

#[cfg(test)]
#[allow(clippy::float_cmp, clippy::cast_precision_loss)]
mod tests {
    use super::{
        GRIPPER_HALF_OPENING_M, farthest_point_sampling, nearest_indices, token_groups,
        virtual_gripper_in_ee,
    };

    fn grid() -> Vec<[f32; 3]> {
        (0..100)
            .map(|i| [(i % 10) as f32, (i / 10) as f32, 0.0])
            .collect()
    }

    #[test]
    fn fps_spreads_out_is_seeded_and_handles_small_clouds() {
        let points = grid();
        let chosen = farthest_point_sampling(&points, 4, 1);
        assert_eq!(chosen.len(), 4);
        assert_eq!(chosen, farthest_point_sampling(&points, 4, 1));
        // After the first point, the next is a corner farthest from it and the four are apart.
        let min_gap = chosen
            .iter()
            .flat_map(|&a| {
                chosen
                    .iter()
                    .filter(move |&&b| b != a)
                    .map(move |&b| (a, b))
            })
            .map(|(a, b)| {
                ((points[a][0] - points[b][0]).powi(2) + (points[a][1] - points[b][1]).powi(2))
                    .sqrt()
            })
            .fold(f32::INFINITY, f32::min);
        assert!(min_gap >= 4.0, "{chosen:?} {min_gap}");
        assert_eq!(farthest_point_sampling(&points[..3], 5, 1), vec![0, 1, 2]);
        assert!(farthest_point_sampling(&[], 5, 1).is_empty());
    }

    #[test]
    fn nearest_are_sorted_and_groups_split_foreground_from_background() {
        let points = grid();
        assert_eq!(nearest_indices(&points, [0.1, 0.0, 0.0], 3), vec![0, 1, 10]);
        assert_eq!(nearest_indices(&points[..2], [0.0; 3], 5), vec![0, 1]);
        let foreground: Vec<bool> = (0..100).map(|i| i % 10 < 3).collect();
        let groups = token_groups(&points, &foreground, (4, 5), (6, 8), 3);
        assert!(groups.fine_centres.iter().all(|&c| foreground[c]));
        assert!(groups.coarse_centres.iter().all(|&c| !foreground[c]));
        assert_eq!(groups.coarse_centres.len(), 6);
        assert!(groups.fine_neighbours.iter().all(|n| n.len() == 5));
        assert_eq!(groups.fine_neighbours[0][0], groups.fine_centres[0]);
        // Fewer foreground points than centres: as many centres as points.
        let few: Vec<bool> = (0..100).map(|i| i < 2).collect();
        assert_eq!(
            token_groups(&points, &few, (4, 5), (6, 8), 3)
                .fine_centres
                .len(),
            2
        );
    }

    #[test]
    fn the_virtual_gripper_closes_with_the_gripper_state() {
        let open = virtual_gripper_in_ee(30, 0.0);
        let closed = virtual_gripper_in_ee(30, 1.0);
        assert_eq!(open.len(), 30);
        let width = |pts: &[[f32; 3]]| pts[10..].iter().map(|p| p[1].abs()).fold(0.0, f32::max);
        assert!((width(&open) - GRIPPER_HALF_OPENING_M).abs() < 1e-6);
        assert!(width(&closed) < 1e-6);
    }
}
