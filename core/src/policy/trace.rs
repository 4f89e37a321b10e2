//! A forward-pass trace: the inputs and outputs of one velocity evaluation, as named arrays
//! (written to NPZ by `umr infer --trace`), so that an independent implementation can recompute
//! the network from the same raw inputs and the checkpoint and compare (`bench/policy_numpy.py`
//! does, in `NumPy`).
//!
//! The trace holds what is not a pure function of the checkpoint: the subsampled cloud and its
//! colours (FPS), the gripper state, the token centres and neighbours (FPS and kNN; `-1` pads a missing centre
//! and a short neighbour list), the instruction, the pose `C_t`, the state `x_τ` of both
//! streams and τ. The outputs are `PriorSeg`'s logits and both streams' velocities. Everything
//! else (relative coordinates, Ego coordinates, the bag of words, the bridge features of
//! eq. 11, every layer) the reader recomputes.

use std::ops::Deref;

use super::coupling::Action10;
use super::infer::Inference;
use super::model::Policy;
use crate::episode::npy::{ArrayData, NpyArray};

fn f32s(shape: &[usize], values: Vec<f32>) -> NpyArray {
    NpyArray {
        shape: shape.to_vec(),
        data: ArrayData::F32(values),
    }
}

#[allow(clippy::cast_possible_wrap)]
fn indices(shape: &[usize], values: Vec<i64>) -> NpyArray {
    NpyArray {
        shape: shape.to_vec(),
        data: ArrayData::I64(values),
    }
}

/// `lists[i]` padded with −1 to `width`, `count` rows (missing rows all −1).
#[allow(clippy::cast_possible_wrap)]
fn padded(lists: &[Vec<usize>], count: usize, width: usize) -> Vec<i64> {
    (0..count)
        .flat_map(|i| {
            (0..width).map(move |j| {
                lists
                    .get(i)
                    .and_then(|l| l.get(j))
                    .map_or(-1, |&v| v as i64)
            })
        })
        .collect()
}

fn rows(chunk: &[Action10]) -> Vec<f32> {
    chunk.iter().flatten().copied().collect()
}

/// `centres` padded with −1 to `count`.
#[allow(clippy::cast_possible_wrap)]
fn padded_centres(centres: &[usize], count: usize) -> Vec<i64> {
    (0..count)
        .map(|i| centres.get(i).map_or(-1, |&c| c as i64))
        .collect()
}

/// The trace of the velocity evaluation at `inference`'s current state.
///
/// # Errors
/// candle's.
#[allow(clippy::cast_possible_wrap)] // point counts are far below 2^63
pub fn forward_trace<P: Deref<Target = Policy>>(
    inference: &Inference<P>,
) -> candle_core::Result<Vec<(String, NpyArray)>> {
    let observation = inference.observation();
    let config = inference.config();
    let groups = inference.token_groups();
    let n = observation.points_world.len();
    let h = config.horizon;
    let (fine, coarse) = (config.fine_tokens, config.coarse_tokens);
    let velocity = inference.velocity()?;
    let [x_world, x_ego] = inference.normalized();
    let pose = observation.world_from_ee.to_homogeneous();
    let flat = |v: &[[f32; 3]]| v.iter().flatten().copied().collect::<Vec<f32>>();
    let arrays = [
        (
            "points_world",
            f32s(&[n, 3], flat(&observation.points_world)),
        ),
        ("colors", f32s(&[n, 3], flat(&observation.colors))),
        (
            "cloud_len",
            indices(&[], vec![observation.cloud_len() as i64]),
        ),
        (
            "world_from_ee",
            NpyArray {
                shape: vec![4, 4],
                data: ArrayData::F64((0..16).map(|i| pose[(i / 4, i % 4)]).collect()),
            },
        ),
        (
            "instruction",
            NpyArray::unicode_scalar(&observation.instruction),
        ),
        (
            "gripper",
            NpyArray {
                shape: vec![],
                data: ArrayData::F64(vec![observation.gripper]),
            },
        ),
        (
            "fine_centres",
            indices(&[fine], padded_centres(&groups.fine_centres, fine)),
        ),
        (
            "fine_neighbours",
            indices(
                &[fine, config.fine_neighbours],
                padded(&groups.fine_neighbours, fine, config.fine_neighbours),
            ),
        ),
        (
            "coarse_centres",
            indices(&[coarse], padded_centres(&groups.coarse_centres, coarse)),
        ),
        (
            "coarse_neighbours",
            indices(
                &[coarse, config.coarse_neighbours],
                padded(&groups.coarse_neighbours, coarse, config.coarse_neighbours),
            ),
        ),
        ("x_world", f32s(&[h, 10], rows(x_world))),
        ("x_ego", f32s(&[h, 10], rows(x_ego))),
        (
            "tau",
            NpyArray {
                shape: vec![],
                data: ArrayData::F64(vec![inference.tau()]),
            },
        ),
        (
            "prior_seg_logits",
            f32s(&[n], inference.prior_seg_logits().to_vec()),
        ),
        ("velocity_world", f32s(&[h, 10], rows(&velocity[0]))),
        ("velocity_ego", f32s(&[h, 10], rows(&velocity[1]))),
    ];
    Ok(arrays
        .into_iter()
        .map(|(name, array)| (name.to_string(), array))
        .collect())
}

#[cfg(test)]
mod tests {
    use super::forward_trace;
    use crate::episode::npy::ArrayData;
    use crate::geometry::se3::Pose;
    use crate::policy::batch::Observation;
    use crate::policy::config::PolicyConfig;
    use crate::policy::coupling::Normalization;
    use crate::policy::infer::Inference;
    use crate::policy::model::Policy;
    use crate::policy::params::Params;

    #[test]
    fn a_trace_names_every_input_and_output_with_its_shape() {
        let config = PolicyConfig::tiny();
        let mut params = Params::new(3);
        let policy = Policy::new(&mut params, &config).unwrap();
        let stats = [Normalization {
            mean: [0.0; 10],
            std: [1.0; 10],
        }; 2];
        let points: Vec<[f32; 3]> = (0..40u8)
            .map(|i| [f32::from(i) * 0.01, f32::from(i % 7) * 0.02, 0.8])
            .collect();
        let observation = Observation::new(
            Pose::identity(),
            0.3,
            points.clone(),
            vec![[0.5; 3]; points.len()],
            (0..points.len()).collect(),
            "lift the cube",
            &config,
        );
        let mut inference = Inference::new(&policy, stats, observation, 1).unwrap();
        inference.step().unwrap();
        let trace = forward_trace(&inference).unwrap();
        let shape = |name: &str| {
            trace
                .iter()
                .find(|(n, _)| n == name)
                .map(|(_, a)| a.shape.clone())
                .unwrap()
        };
        let n = 40 + config.gripper_points;
        assert_eq!(shape("points_world"), vec![n, 3]);
        assert_eq!(shape("prior_seg_logits"), vec![n]);
        assert_eq!(
            shape("fine_neighbours"),
            vec![config.fine_tokens, config.fine_neighbours]
        );
        assert_eq!(shape("velocity_ego"), vec![config.horizon, 10]);
        let tau = trace.iter().find(|(n, _)| n == "tau").unwrap();
        assert!(matches!(&tau.1.data, ArrayData::F64(v) if v == &[0.1]));
        // The velocity in the trace is the one the next step takes.
        let ArrayData::F32(v) = &trace
            .iter()
            .find(|(n, _)| n == "velocity_ego")
            .unwrap()
            .1
            .data
        else {
            panic!("f32")
        };
        let before = inference.normalized()[1].clone();
        inference.step().unwrap();
        let after = &inference.normalized()[1];
        for k in 0..config.horizon {
            for d in 0..10 {
                let expected = before[k][d] + 0.1 * v[k * 10 + d];
                assert!((after[k][d] - expected).abs() < 1e-5);
            }
        }
    }
}
