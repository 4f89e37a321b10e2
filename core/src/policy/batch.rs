//! From observations and flow states to the network's tensors: the cloud and its virtual
//! gripper ([`Observation`]), the token groups with their relative-coordinate features in both
//! frames, the hashed bag of words, and the conjugate-bridge features of eq. 11:
//!
//! ```text
//!   Ego:   G_τ^E = C_t B_τ C_t⁻¹      B_τ from `x_τ^E` (rot6d projected to SO(3) first)
//!   World: G_τ^W = W_τ C_t⁻¹          W_τ from `x_τ^W`
//! ```
//!
//! Both are the World Flow the stream's current estimate implies; when the streams agree
//! (`x^W = Φ_C(x^E)` in physical units) they are the same pose.

use candle_core::{Device, Result, Tensor};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use super::config::PolicyConfig;
use super::coupling::{Action10, Normalization};
use super::model::{
    BRIDGE_FEATURES, FlowTensors, ObservationTensors, POINT_FEATURES, STATE_FEATURES, StreamTokens,
    tau_features, tensor,
};
use super::observation::{
    TokenGroups, farthest_point_sampling, token_groups, virtual_gripper_in_ee,
};
use crate::episode::Episode;
use crate::geometry::point_frames::{points_in_ee, transform_point};
use crate::geometry::rot6d;
use crate::geometry::se3::Pose;

/// What the policy sees at one frame: the subsampled cloud followed by the virtual gripper.
#[derive(Debug, Clone, PartialEq)]
pub struct Observation {
    /// `C_t = W T_{E,t}`.
    pub world_from_ee: Pose,
    /// Gripper state, 0 open … 1 closed.
    pub gripper: f64,
    /// Points in W: `cloud_points` of the cloud, then `gripper_points` of the gripper.
    pub points_world: Vec<[f32; 3]>,
    /// Colours in [0, 1] (the gripper's are 0).
    pub colors: Vec<[f32; 3]>,
    /// Points of the cloud (the frame's indices of the subsample), in order.
    pub cloud_indices: Vec<usize>,
    /// The instruction.
    pub instruction: String,
}

impl Observation {
    /// The observation of `frame` of `episode` (valid frame), the cloud subsampled by FPS from
    /// `seed`; a cloud smaller than `cloud_points` repeats its points.
    #[must_use]
    pub fn from_episode(episode: &Episode, frame: usize, config: &PolicyConfig, seed: u64) -> Self {
        Self::from_cloud(
            episode.frame_points(frame),
            episode.frame_colors(frame),
            episode.world_from_ee()[frame],
            episode.gripper()[frame],
            episode.instruction().unwrap_or_default(),
            config,
            seed,
        )
    }

    /// The observation of a raw cloud in W (a robot's `/umr/points`, say) with the hand at
    /// `world_from_ee` and the gripper command `gripper`: subsampled by FPS from `seed`, a
    /// cloud smaller than `cloud_points` repeating its points; no colours read as mid grey.
    #[must_use]
    pub fn from_cloud(
        points: &[[f32; 3]],
        colors: Option<&[[u8; 3]]>,
        world_from_ee: Pose,
        gripper: f64,
        instruction: &str,
        config: &PolicyConfig,
        seed: u64,
    ) -> Self {
        let mut indices = farthest_point_sampling(points, config.cloud_points, seed);
        let chosen = indices.len().max(1);
        while indices.len() < config.cloud_points && !points.is_empty() {
            indices.push(indices[indices.len() % chosen]);
        }
        Self::new(
            world_from_ee,
            gripper,
            indices.iter().map(|&i| points[i]).collect(),
            indices
                .iter()
                .map(|&i| {
                    colors
                        .and_then(|c| c.get(i))
                        .map_or([0.5; 3], |c| c.map(|v| f32::from(v) / 255.0))
                })
                .collect(),
            indices,
            instruction,
            config,
        )
    }

    /// An observation from a cloud already subsampled (`cloud_indices` say where each point
    /// came from), with the virtual gripper added at `world_from_ee`.
    #[must_use]
    pub fn new(
        world_from_ee: Pose,
        gripper: f64,
        mut points_world: Vec<[f32; 3]>,
        mut colors: Vec<[f32; 3]>,
        cloud_indices: Vec<usize>,
        instruction: &str,
        config: &PolicyConfig,
    ) -> Self {
        for p in virtual_gripper_in_ee(config.gripper_points, gripper) {
            points_world.push(transform_point(&world_from_ee, p));
            colors.push([0.0; 3]);
        }
        Self {
            world_from_ee,
            gripper,
            points_world,
            colors,
            cloud_indices,
            instruction: instruction.to_string(),
        }
    }

    /// Points of the cloud (before the gripper's).
    #[must_use]
    pub fn cloud_len(&self) -> usize {
        self.cloud_indices.len()
    }
}

/// The hashed bag of words of `instruction` (FNV-1a of each lower-cased alphanumeric word,
/// modulo `vocabulary`), normalised to sum to 1 (all zero for no words).
#[must_use]
#[allow(clippy::cast_possible_truncation, clippy::cast_precision_loss)]
pub fn bag_of_words(instruction: &str, vocabulary: usize) -> Vec<f32> {
    let buckets = vocabulary.max(1);
    let mut counts = vec![0f32; buckets];
    let mut words = 0usize;
    for word in instruction
        .split(|c: char| !c.is_alphanumeric())
        .filter(|w| !w.is_empty())
    {
        let mut hash: u64 = 0xcbf2_9ce4_8422_2325;
        for byte in word.to_lowercase().bytes() {
            hash = (hash ^ u64::from(byte)).wrapping_mul(0x0100_0000_01b3);
        }
        counts[(hash % buckets as u64) as usize] += 1.0;
        words += 1;
    }
    if words > 0 {
        for c in &mut counts {
            *c /= words as f32;
        }
    }
    counts
}

/// The robot state's features: the gripper, `C_t`'s translation in units of `unit_m`, and its
/// rot6d.
#[must_use]
#[allow(clippy::cast_possible_truncation)]
pub fn state_features(world_from_ee: &Pose, gripper: f64, unit_m: f64) -> [f32; STATE_FEATURES] {
    let t = world_from_ee.translation.vector / unit_m;
    let r6 = rot6d::encode(&world_from_ee.rotation.to_rotation_matrix());
    [
        gripper, t.x, t.y, t.z, r6[0], r6[1], r6[2], r6[3], r6[4], r6[5],
    ]
    .map(|v| v as f32)
}

/// 1 for a point of the virtual gripper, 0 for one of the cloud.
fn gripper_flag(observation: &Observation, i: usize) -> f32 {
    if i >= observation.cloud_len() {
        1.0
    } else {
        0.0
    }
}

/// Append the features (neighbours relative to their centre, colour, flag), the centres and
/// the mask of `count` tokens of `k` neighbours each; missing centres are zeros, masked out.
/// Coordinates are in units of `unit_m`.
fn write_tokens(
    (coordinates, observation, unit_m): (&[[f32; 3]], &Observation, f32),
    (centres, neighbours): (&[usize], &[Vec<usize>]),
    (count, k): (usize, usize),
    [features, centre_out, mask]: [&mut Vec<f32>; 3],
) {
    for slot in 0..count {
        let (Some(&c), Some(list)) = (centres.get(slot), neighbours.get(slot)) else {
            features.extend(std::iter::repeat_n(0.0, k * POINT_FEATURES));
            centre_out.extend([0.0; 3]);
            mask.push(0.0);
            continue;
        };
        let centre = coordinates[c];
        for j in 0..k {
            let i = list[j.min(list.len().saturating_sub(1))];
            let p = coordinates[i];
            features.extend([
                (p[0] - centre[0]) / unit_m,
                (p[1] - centre[1]) / unit_m,
                (p[2] - centre[2]) / unit_m,
            ]);
            features.extend(observation.colors[i]);
            features.push(gripper_flag(observation, i));
        }
        centre_out.extend(centre.map(|v| v / unit_m));
        mask.push(1.0);
    }
}

/// `PriorSeg`'s input (B, N, 7): every point of each observation in Ego coordinates (in units
/// of `unit_m`), its colour and the gripper flag.
///
/// # Errors
/// candle's, when the observations have different point counts.
#[allow(clippy::cast_possible_truncation)]
pub fn seg_points_tensor(
    observations: &[Observation],
    unit_m: f64,
    device: &Device,
) -> Result<Tensor> {
    let n = observations.first().map_or(0, |o| o.points_world.len());
    let mut values = Vec::with_capacity(observations.len() * n * POINT_FEATURES);
    for observation in observations {
        let ego = points_in_ee(&observation.world_from_ee, &observation.points_world);
        for (i, p) in ego.iter().enumerate() {
            values.extend(p.map(|v| v / unit_m as f32));
            values.extend(observation.colors[i]);
            values.push(gripper_flag(observation, i));
        }
    }
    tensor(values, &[observations.len(), n, POINT_FEATURES], device)
}

/// The observations' tensors, the fine centres chosen among the points marked foreground
/// (`foreground[b]` per cloud point; gripper points always count), and the groups used.
///
/// # Errors
/// candle's.
pub fn observation_tensors(
    observations: &[Observation],
    foreground: &[Vec<bool>],
    config: &PolicyConfig,
    seed: u64,
    device: &Device,
) -> Result<(ObservationTensors, Vec<TokenGroups>)> {
    let batch = observations.len();
    let mut groups = Vec::with_capacity(batch);
    // Per stream: fine features, centres, mask, coarse features, centres, mask.
    let mut parts: [[Vec<f32>; 6]; 2] = Default::default();
    let mut words = Vec::new();
    let mut state = Vec::new();
    for (b, observation) in observations.iter().enumerate() {
        let n = observation.points_world.len();
        let mut is_foreground = vec![true; n];
        for (i, flag) in is_foreground
            .iter_mut()
            .enumerate()
            .take(observation.cloud_len())
        {
            *flag = foreground
                .get(b)
                .and_then(|f| f.get(i))
                .copied()
                .unwrap_or(false);
        }
        let group = token_groups(
            &observation.points_world,
            &is_foreground,
            (config.fine_tokens, config.fine_neighbours),
            (config.coarse_tokens, config.coarse_neighbours),
            seed ^ b as u64,
        );
        let ego = points_in_ee(&observation.world_from_ee, &observation.points_world);
        for (s, coordinates) in [&observation.points_world, &ego].into_iter().enumerate() {
            let [ff, fc, fm, cf, cc, cm] = &mut parts[s];
            let points = (
                coordinates.as_slice(),
                observation,
                config.coordinate_unit_m() as f32,
            );
            write_tokens(
                points,
                (&group.fine_centres, &group.fine_neighbours),
                (config.fine_tokens, config.fine_neighbours),
                [ff, fc, fm],
            );
            write_tokens(
                points,
                (&group.coarse_centres, &group.coarse_neighbours),
                (config.coarse_tokens, config.coarse_neighbours),
                [cf, cc, cm],
            );
        }
        words.extend(bag_of_words(&observation.instruction, config.vocabulary));
        state.extend(state_features(
            &observation.world_from_ee,
            observation.gripper,
            config.coordinate_unit_m(),
        ));
        groups.push(group);
    }

    let streams = parts.map(|[ff, fc, fm, cf, cc, cm]| -> Result<StreamTokens> {
        Ok(StreamTokens {
            fine_features: tensor(
                ff,
                &[
                    batch,
                    config.fine_tokens,
                    config.fine_neighbours,
                    POINT_FEATURES,
                ],
                device,
            )?,
            fine_centres: tensor(fc, &[batch, config.fine_tokens, 3], device)?,
            fine_mask: tensor(fm, &[batch, config.fine_tokens], device)?,
            coarse_features: tensor(
                cf,
                &[
                    batch,
                    config.coarse_tokens,
                    config.coarse_neighbours,
                    POINT_FEATURES,
                ],
                device,
            )?,
            coarse_centres: tensor(cc, &[batch, config.coarse_tokens, 3], device)?,
            coarse_mask: tensor(cm, &[batch, config.coarse_tokens], device)?,
        })
    });
    let [world, ego] = streams;
    Ok((
        ObservationTensors {
            streams: [world?, ego?],
            seg_points: seg_points_tensor(observations, config.coordinate_unit_m(), device)?,
            words: tensor(words, &[batch, config.vocabulary], device)?,
            state: tensor(state, &[batch, STATE_FEATURES], device)?,
        },
        groups,
    ))
}

/// The pose a physical 10-vector encodes, its rot6d projected to SO(3) (Gram–Schmidt); a
/// degenerate rotation part gives the identity rotation.
#[must_use]
pub fn pose_of(v: &Action10) -> Pose {
    let r6 = [v[3], v[4], v[5], v[6], v[7], v[8]].map(f64::from);
    let rotation = rot6d::decode(&r6).map_or_else(
        |_| UnitQuaternion::identity(),
        |r| UnitQuaternion::from_rotation_matrix(&r),
    );
    Isometry3::from_parts(
        Translation3::from(Vector3::new(
            f64::from(v[0]),
            f64::from(v[1]),
            f64::from(v[2]),
        )),
        rotation,
    )
}

/// The bridge features (translation, rot6d) of one stream's physical chunk: `G^E = C B C⁻¹`
/// for Ego (`stream` 1), `G^W = W C⁻¹` for World (0).
#[must_use]
#[allow(clippy::cast_possible_truncation)]
pub fn bridge_features(
    world_from_ee_t: &Pose,
    stream: usize,
    physical: &[Action10],
) -> Vec<[f32; BRIDGE_FEATURES]> {
    let inverse = world_from_ee_t.inverse();
    physical
        .iter()
        .map(|v| {
            let pose = pose_of(v);
            let bridge = if stream == 1 {
                world_from_ee_t * pose * inverse
            } else {
                pose * inverse
            };
            let t = bridge.translation.vector;
            let r6 = rot6d::encode(&bridge.rotation.to_rotation_matrix());
            [t.x, t.y, t.z, r6[0], r6[1], r6[2], r6[3], r6[4], r6[5]].map(|x| x as f32)
        })
        .collect()
}

/// The flow state of a batch: each sample's normalised `x_τ` per stream (index 0 World, 1 Ego),
/// its pose `C_t` and τ; the bridges are computed from the denormalised `x_τ`, their
/// translations in units of `unit_m`.
///
/// # Errors
/// candle's.
#[allow(clippy::cast_possible_truncation)]
pub fn flow_tensors(
    x: &[[Vec<Action10>; 2]],
    (world_from_ee, tau): (&[Pose], &[f64]),
    stats: &[Normalization; 2],
    unit_m: f64,
    device: &Device,
) -> Result<FlowTensors> {
    let batch = x.len();
    let horizon = x.first().map_or(0, |s| s[0].len());
    let mut values: [Vec<f32>; 2] = Default::default();
    let mut bridges: [Vec<f32>; 2] = Default::default();
    let mut taus = Vec::new();
    for (b, sample) in x.iter().enumerate() {
        for s in 0..2 {
            let physical: Vec<Action10> =
                sample[s].iter().map(|v| stats[s].denormalize(v)).collect();
            values[s].extend(sample[s].iter().flatten());
            for mut bridge in bridge_features(&world_from_ee[b], s, &physical) {
                for v in &mut bridge[..3] {
                    *v /= unit_m as f32;
                }
                bridges[s].extend(bridge);
            }
        }
        taus.extend(tau_features(tau[b]));
    }
    let [xw, xe] = values;
    let [bw, be] = bridges;
    Ok(FlowTensors {
        x: [
            tensor(xw, &[batch, horizon, 10], device)?,
            tensor(xe, &[batch, horizon, 10], device)?,
        ],
        bridges: [
            tensor(bw, &[batch, horizon, BRIDGE_FEATURES], device)?,
            tensor(be, &[batch, horizon, BRIDGE_FEATURES], device)?,
        ],
        tau: tensor(taus, &[batch, super::model::TAU_FEATURES], device)?,
    })
}

#[cfg(test)]
#[allow(clippy::float_cmp)]
mod tests {
    use nalgebra::{Isometry3, Vector3};

    use super::{bag_of_words, bridge_features};
    use crate::geometry::action10::Action;
    use crate::policy::coupling::{Action10, phi};

    #[test]
    #[allow(clippy::cast_possible_truncation)]
    fn the_bridges_agree_when_the_streams_agree_and_differ_when_they_do_not() {
        let c = Isometry3::new(Vector3::new(0.5, -0.1, 0.8), Vector3::new(0.4, 0.2, -1.3));
        let ego: Vec<Action10> = (0..4)
            .map(|k| {
                let s = f64::from(k);
                Action {
                    pose: Isometry3::new(
                        Vector3::new(0.01 * s, 0.0, -0.02 * s),
                        Vector3::new(0.0, 0.05 * s, 0.1),
                    ),
                    gripper: 0.5,
                }
                .to_vector()
                .map(|v| v as f32)
            })
            .collect();
        let world: Vec<Action10> = ego.iter().map(|a| phi(&c, a)).collect();
        let (bw, be) = (bridge_features(&c, 0, &world), bridge_features(&c, 1, &ego));
        for (w, e) in bw.iter().zip(&be) {
            assert!(
                w.iter().zip(e).all(|(a, b)| (a - b).abs() < 1e-5),
                "{w:?} {e:?}"
            );
        }
        let mut off = world.clone();
        off[2][0] += 0.05;
        let bw = bridge_features(&c, 0, &off);
        assert!((bw[2][0] - be[2][0]).abs() > 0.01);
    }

    #[test]
    fn words_hash_into_buckets_and_sum_to_one() {
        let bag = bag_of_words("Pick up the RED cube.", 64);
        assert_eq!(bag.len(), 64);
        assert!((bag.iter().sum::<f32>() - 1.0).abs() < 1e-6);
        assert_eq!(bag, bag_of_words("pick up the red cube", 64));
        assert!(bag_of_words("", 8).iter().all(|v| *v == 0.0));
    }
}
