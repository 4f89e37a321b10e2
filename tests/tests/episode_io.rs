//! The episode NPZ reader and writer: every accepted variant, the written entries against
//! independently built `.npy` files, the error for every kind of bad input (naming file, key
//! and frame), mutated and truncated files, and the robosuite demonstrations kept in the
//! repository. `numpy_interop.rs` checks the same against numpy itself.

// Test code: a panic is a test failure, exact float comparisons are deliberate, and one
// table-like test lists every bad input.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::float_cmp,
    clippy::too_many_lines,
    clippy::cast_possible_wrap
)]

use nalgebra::{Matrix4, UnitQuaternion, Vector3};
use proptest::prelude::*;
use umr_core::EpisodeError;
use umr_core::episode::npy::ArrayData;

use umr_core::episode::npz::write_npz_bytes_reusing;
use umr_core::episode::{
    Compression, Episode, LayerKind, read_npz_bytes, read_npz_file, write_npz_bytes, write_npz_file,
};
use umr_tests::{
    c_to_fortran, f32_bytes, f64_bytes, npy_bytes, synthetic_episode, synthetic_poses, zip_bytes,
};

const T: usize = 4;
const N: usize = 5;
const FILE: &str = "demo.npz";

/// Raw NPY entries of a small valid episode, to be modified one at a time.
struct Entries(Vec<(String, Vec<u8>)>);

impl Entries {
    fn valid() -> Self {
        let points: Vec<f32> = (0..T * N * 3).map(|i| i as f32 * 0.01).collect();
        let poses: Vec<f64> = synthetic_poses(T)
            .iter()
            .flat_map(|p| row_major(&p.to_homogeneous()))
            .collect();
        let gripper = [0.0f32, 0.2, 0.9, 1.0];
        let timestamps = [0.0, 0.1, 0.2, 0.3];
        Self(vec![
            (
                "points".into(),
                npy_bytes("<f4", false, &[T, N, 3], &f32_bytes(&points, false)),
            ),
            (
                "ee_pose".into(),
                npy_bytes("<f8", false, &[T, 4, 4], &f64_bytes(&poses, false)),
            ),
            (
                "gripper".into(),
                npy_bytes("<f4", false, &[T], &f32_bytes(&gripper, false)),
            ),
            (
                "timestamps".into(),
                npy_bytes("<f8", false, &[T], &f64_bytes(&timestamps, false)),
            ),
        ])
    }

    fn set(mut self, key: &str, npy: Vec<u8>) -> Self {
        self.0.retain(|(k, _)| k != key);
        self.0.push((key.into(), npy));
        self
    }

    fn without(mut self, key: &str) -> Self {
        self.0.retain(|(k, _)| k != key);
        self
    }

    fn zip(&self, deflate: bool) -> Vec<u8> {
        let named: Vec<(String, Vec<u8>)> = self
            .0
            .iter()
            .map(|(k, v)| (format!("{k}.npy"), v.clone()))
            .collect();
        zip_bytes(&named, deflate)
    }

    fn read(&self) -> Result<Episode, EpisodeError> {
        read_npz_bytes(FILE, &self.zip(true))
    }
}

fn row_major(m: &Matrix4<f64>) -> Vec<f64> {
    m.transpose().iter().copied().collect()
}

fn poses_with(frame: usize, edit: impl Fn(&mut Matrix4<f64>)) -> Vec<u8> {
    let mut mats: Vec<Matrix4<f64>> = synthetic_poses(T)
        .iter()
        .map(nalgebra::Isometry3::to_homogeneous)
        .collect();
    edit(&mut mats[frame]);
    let flat: Vec<f64> = mats.iter().flat_map(row_major).collect();
    npy_bytes("<f8", false, &[T, 4, 4], &f64_bytes(&flat, false))
}

fn assert_error(result: Result<Episode, EpisodeError>, needles: &[&str]) {
    let message = result.expect_err("expected an error").to_string();
    assert!(
        message.starts_with(FILE),
        "error does not name the file: {message}"
    );
    for needle in needles {
        assert!(
            message.contains(needle),
            "error `{message}` does not mention `{needle}`"
        );
    }
}

/// The `.npy` file numpy writes for an array, built by the tests' own header writer.
fn expected_npy(descr: &str, shape: &[usize], data: &[u8]) -> Vec<u8> {
    npy_bytes(descr, false, shape, data)
}

#[test]
fn written_entries_are_the_npy_files_numpy_writes_in_both_compressions() {
    // An independent check of the writer: the zip crate's own reader opens what we write, and
    // every entry is byte for byte the `.npy` file built here from the episode's values.
    let episode = synthetic_episode(7, 33);
    let (t, n) = (7, 33);
    let flat_points: Vec<f32> = episode.points().iter().flatten().copied().collect();
    let colors: Vec<u8> = episode
        .colors()
        .unwrap()
        .iter()
        .flatten()
        .copied()
        .collect();
    let poses: Vec<f64> = episode
        .ee_pose_matrices()
        .iter()
        .flat_map(|m| (0..4).flat_map(move |r| (0..4).map(move |c| m[(r, c)])))
        .collect();
    let gripper: Vec<f32> = episode.gripper().iter().map(|&g| g as f32).collect();
    let instruction: Vec<u8> = "pick up the cube"
        .chars()
        .flat_map(|c| u32::from(c).to_le_bytes())
        .collect();
    let k = episode.camera_intrinsics().unwrap();
    let k_rows: Vec<f64> = (0..3)
        .flat_map(|r| (0..3).map(move |c| k[(r, c)]))
        .collect();
    let e = episode.camera_extrinsics().unwrap();
    let e_rows: Vec<f64> = (0..4)
        .flat_map(|r| (0..4).map(move |c| e[(r, c)]))
        .collect();
    let expected: Vec<(&str, Vec<u8>)> = vec![
        (
            "points.npy",
            expected_npy("<f4", &[t, n, 3], &f32_bytes(&flat_points, false)),
        ),
        ("colors.npy", expected_npy("|u1", &[t, n, 3], &colors)),
        (
            "ee_pose.npy",
            expected_npy("<f8", &[t, 4, 4], &f64_bytes(&poses, false)),
        ),
        (
            "gripper.npy",
            expected_npy("<f4", &[t], &f32_bytes(&gripper, false)),
        ),
        (
            "timestamps.npy",
            expected_npy("<f8", &[t], &f64_bytes(episode.timestamps_s(), false)),
        ),
        ("instruction.npy", expected_npy("<U16", &[], &instruction)),
        (
            "camera_intrinsics.npy",
            expected_npy("<f8", &[3, 3], &f64_bytes(&k_rows, false)),
        ),
        (
            "camera_extrinsics.npy",
            expected_npy("<f8", &[4, 4], &f64_bytes(&e_rows, false)),
        ),
    ];
    let mut sizes = Vec::new();
    for compression in [Compression::Stored, Compression::Deflated] {
        let bytes = write_npz_bytes(&episode, compression).unwrap();
        sizes.push(bytes.len());
        let mut archive = zip::ZipArchive::new(std::io::Cursor::new(&bytes)).unwrap();
        let names: Vec<String> = (0..archive.len())
            .map(|i| archive.by_index(i).unwrap().name().unwrap().into_owned())
            .collect();
        let expected_names: Vec<&str> = expected.iter().map(|(k, _)| *k).collect();
        assert_eq!(names, expected_names, "{compression:?}");
        for (name, want) in &expected {
            let mut entry = archive.by_name(name).unwrap();
            let method = entry.compression();
            assert_eq!(
                method,
                match compression {
                    Compression::Stored => zip::CompressionMethod::Stored,
                    Compression::Deflated => zip::CompressionMethod::Deflated,
                },
                "{name}"
            );
            let mut got = Vec::new();
            std::io::Read::read_to_end(&mut entry, &mut got).unwrap();
            assert!(
                &got == want,
                "{compression:?}: `{name}` is not the expected .npy"
            );
        }
    }
    assert!(sizes[1] < sizes[0], "deflate does not shrink: {sizes:?}");
}

#[test]
fn robosuite_demonstrations_have_the_documented_content() {
    for source in umr_tests::robosuite_lift_episodes() {
        let episode = source.read();
        let summary = umr_core::episode::EpisodeSummary::of(&episode);
        let events: Vec<(usize, &str)> = summary
            .gripper_events
            .iter()
            .map(|e| (e.frame, e.kind.name()))
            .collect();
        assert_eq!(
            events,
            vec![(70, "close"), (185, "open")],
            "{}",
            source.name
        );
        assert!((summary.duration_s - 221.0 * 0.05).abs() < 1e-9);
        assert!(episode.camera_intrinsics().is_some() && episode.camera_extrinsics().is_some());
        assert_eq!(
            episode.instruction(),
            Some("pick up the cube and place it on the table")
        );
    }
}

#[test]
fn truth_labels_import_as_a_per_point_layer() {
    let source = &umr_tests::robosuite_lift_episodes()[1];
    let mut episode = source.read();
    let n = episode.points_per_frame();
    let arrays = umr_core::episode::npz::read_npz_arrays_file(&source.truth).unwrap();
    let imported = episode.import_layers(arrays).unwrap();
    // `labels` is per point; `obj_pose` (T, 4, 4) and `obj_body` (a name) are not layers.
    assert_eq!(imported, vec!["labels".to_string()]);
    let layer = episode.layer("labels").unwrap();
    assert_eq!(layer.kind(), LayerKind::Point);
    let labels = episode.labels().unwrap();
    // The cube's share of the 2048 points: 47-125 of 8192 in the shared episodes.
    let cube = labels[..n].iter().filter(|&&l| l == 1).count();
    assert!((6..=40).contains(&cube), "cube points in frame 0: {cube}");
    assert!(labels.iter().all(|l| (0..=4).contains(l)));
}

#[test]
fn quaternion_poses_are_accepted() {
    let poses = synthetic_poses(T);
    let flat: Vec<f64> = poses
        .iter()
        .flat_map(|p| {
            let q = p.rotation.quaternion();
            let t = p.translation.vector;
            [t.x, t.y, t.z, q.i, q.j, q.k, q.w]
        })
        .collect();
    let episode = Entries::valid()
        .set(
            "ee_pose",
            npy_bytes("<f8", false, &[T, 7], &f64_bytes(&flat, false)),
        )
        .read()
        .unwrap();
    for (a, b) in episode.world_from_ee().iter().zip(&poses) {
        assert!((a.to_homogeneous() - b.to_homogeneous()).abs().max() < 1e-12);
    }
    // A norm 5e-4 off is normalised; 1e-2 off is an error naming the frame.
    let mut slightly = flat.clone();
    for v in &mut slightly[3..7] {
        *v *= 1.0005;
    }
    assert!(
        Entries::valid()
            .set(
                "ee_pose",
                npy_bytes("<f8", false, &[T, 7], &f64_bytes(&slightly, false))
            )
            .read()
            .is_ok()
    );
    let mut off = flat;
    for v in &mut off[7 + 3..7 + 7] {
        *v *= 1.01;
    }
    assert_error(
        Entries::valid()
            .set(
                "ee_pose",
                npy_bytes("<f8", false, &[T, 7], &f64_bytes(&off, false)),
            )
            .read(),
        &["ee_pose", "frame 1", "norm"],
    );
}

#[test]
fn float16_and_float64_points_are_accepted() {
    let reference = Entries::valid().read().unwrap();
    let values: Vec<f64> = reference
        .points()
        .iter()
        .flatten()
        .map(|&v| f64::from(v))
        .collect();
    let f64_episode = Entries::valid()
        .set(
            "points",
            npy_bytes("<f8", false, &[T, N, 3], &f64_bytes(&values, false)),
        )
        .read()
        .unwrap();
    assert_eq!(f64_episode.points(), reference.points());
    // float16: 0.5 and 1.0 and 2^-24 (smallest subnormal) and -3.25.
    let halves: [u16; 4] = [0x3800, 0x3c00, 0x0001, 0xc280];
    let mut data = Vec::new();
    for i in 0..T * N * 3 {
        data.extend_from_slice(&halves[i % 4].to_le_bytes());
    }
    let episode = Entries::valid()
        .set("points", npy_bytes("<f2", false, &[T, N, 3], &data))
        .read()
        .unwrap();
    let expected = [0.5f32, 1.0, 2f32.powi(-24), -3.25];
    for (i, v) in episode.points().iter().flatten().enumerate() {
        assert_eq!(*v, expected[i % 4]);
    }
    // An f16 infinity is reported with its frame.
    let mut bad = data;
    let at = (2 * N * 3 + 4) * 2;
    bad[at..at + 2].copy_from_slice(&0x7c00u16.to_le_bytes());
    assert_error(
        Entries::valid()
            .set("points", npy_bytes("<f2", false, &[T, N, 3], &bad))
            .read(),
        &["points", "frame 2"],
    );
}

#[test]
fn fortran_order_and_big_endian_arrays_read_the_same() {
    let reference = Entries::valid().read().unwrap();
    let points: Vec<f32> = reference.points().iter().flatten().copied().collect();
    let poses: Vec<f64> = reference
        .ee_pose_matrices()
        .iter()
        .flat_map(row_major)
        .collect();
    let fortran_points = c_to_fortran(&f32_bytes(&points, false), &[T, N, 3], 4);
    let fortran_poses = c_to_fortran(&f64_bytes(&poses, true), &[T, 4, 4], 8);
    let episode = Entries::valid()
        .set(
            "points",
            npy_bytes("<f4", true, &[T, N, 3], &fortran_points),
        )
        .set(
            "ee_pose",
            npy_bytes(">f8", true, &[T, 4, 4], &fortran_poses),
        )
        .set(
            "gripper",
            npy_bytes(">f4", false, &[T], &f32_bytes(&[0.0, 0.2, 0.9, 1.0], true)),
        )
        .set(
            "timestamps",
            npy_bytes(">f8", false, &[T], &f64_bytes(&[0.0, 0.1, 0.2, 0.3], true)),
        )
        .read()
        .unwrap();
    assert_eq!(episode, reference);
    // Stored (np.savez) archives read the same as compressed ones.
    assert_eq!(
        read_npz_bytes(FILE, &Entries::valid().zip(false)).unwrap(),
        reference
    );
}

#[test]
fn labels_and_other_arrays_are_kept_as_layers_and_written_back() {
    let labels: Vec<u8> = (0..T * N)
        .flat_map(|i| ((i % 3) as i32).to_le_bytes())
        .collect();
    let labels_fortran = c_to_fortran(&labels, &[T, N], 4);
    let foreground: Vec<f32> = (0..T * N).map(|i| i as f32 / 20.0).collect();
    let cue: Vec<f64> = (0..T).map(|i| i as f64).collect();
    let obj_pose: Vec<f64> = (0..T)
        .flat_map(|_| row_major(&Matrix4::identity()))
        .collect();
    let entries = Entries::valid()
        .set("labels", npy_bytes("<i4", true, &[T, N], &labels_fortran))
        .set(
            "foreground",
            npy_bytes(">f4", false, &[T, N], &f32_bytes(&foreground, true)),
        )
        .set(
            "cue_contact",
            npy_bytes("<f8", false, &[T], &f64_bytes(&cue, false)),
        )
        .set(
            "obj_pose",
            npy_bytes("<f8", false, &[T, 4, 4], &f64_bytes(&obj_pose, false)),
        );
    let episode = entries.read().unwrap();
    let names: Vec<&str> = episode.layers().iter().map(|l| l.name.as_str()).collect();
    assert_eq!(names, vec!["labels", "foreground", "cue_contact"]);
    let labels_layer = episode.layer("labels").unwrap();
    assert_eq!(labels_layer.kind(), LayerKind::Point);
    assert_eq!(
        labels_layer.array.data,
        ArrayData::I32((0..T * N).map(|i| (i % 3) as i32).collect())
    );
    assert_eq!(
        episode.layer("foreground").unwrap().array.data,
        ArrayData::F32(foreground)
    );
    assert_eq!(
        episode.layer("cue_contact").unwrap().kind(),
        LayerKind::Frame
    );
    assert_eq!(episode.extras().len(), 1);
    let back = read_npz_bytes(
        FILE,
        &write_npz_bytes(&episode, Compression::Deflated).unwrap(),
    )
    .unwrap();
    assert_eq!(back, episode);
    // A known layer with the wrong frame count is an error, not an extra entry.
    assert_error(
        Entries::valid()
            .set(
                "foreground",
                npy_bytes(
                    "<f4",
                    false,
                    &[T - 1, N],
                    &f32_bytes(&[0.5; (T - 1) * N], false),
                ),
            )
            .read(),
        &["foreground", "3 frames"],
    );
    assert_error(
        Entries::valid()
            .set(
                "cue_contact",
                npy_bytes("<f8", false, &[T, 2], &f64_bytes(&[0.0; T * 2], false)),
            )
            .read(),
        &["cue_contact", "shape"],
    );
    // Labels that are floats, or of the wrong shape, are errors.
    assert_error(
        Entries::valid()
            .set(
                "labels",
                npy_bytes("<f4", false, &[T, N], &f32_bytes(&[0.0; T * N], false)),
            )
            .read(),
        &["labels", "integer"],
    );
    assert_error(
        Entries::valid()
            .set(
                "labels",
                npy_bytes("<i4", false, &[T, N + 1], &[0u8; T * (N + 1) * 4]),
            )
            .read(),
        &["labels", "shape"],
    );
}

#[test]
fn optional_keys_default() {
    let episode = Entries::valid().without("timestamps").read().unwrap();
    assert_eq!(episode.timestamps_s(), &[0.0, 0.05, 0.1, 0.15]);
    assert!(
        episode.colors().is_none()
            && episode.instruction().is_none()
            && episode.layers().is_empty()
    );
}

#[test]
fn small_rotation_drift_is_fixed_and_clean_poses_are_kept_bit_for_bit() {
    let clean = Entries::valid().read().unwrap();
    let original: Vec<Matrix4<f64>> = synthetic_poses(T)
        .iter()
        .map(nalgebra::Isometry3::to_homogeneous)
        .collect();
    assert_eq!(clean.ee_pose_matrices(), original.as_slice());
    let drifted = Entries::valid()
        .set("ee_pose", poses_with(2, |m| m[(0, 0)] += 1e-5))
        .read()
        .unwrap();
    let r = drifted.ee_pose_matrices()[2]
        .fixed_view::<3, 3>(0, 0)
        .into_owned();
    assert!(
        (r.transpose() * r - nalgebra::Matrix3::identity())
            .abs()
            .max()
            < 1e-12
    );
    assert!((drifted.ee_pose_matrices()[2] - original[2]).abs().max() < 1e-4);
    assert_eq!(drifted.ee_pose_matrices()[1], original[1]);
}

#[test]
fn every_bad_input_is_an_error_naming_file_key_and_frame() {
    assert_error(read_npz_bytes(FILE, b"this is not a zip"), &["zip"]);
    let full = Entries::valid().zip(true);
    assert_error(read_npz_bytes(FILE, &full[..full.len() - 30]), &[]);
    for key in ["points", "ee_pose", "gripper"] {
        assert_error(Entries::valid().without(key).read(), &["missing", key]);
    }
    assert_error(
        Entries::valid()
            .set(
                "points",
                npy_bytes("<i4", false, &[T, N, 3], &vec![0u8; T * N * 12]),
            )
            .read(),
        &["points", "float"],
    );
    assert_error(
        Entries::valid()
            .set(
                "points",
                npy_bytes("<f4", false, &[T, N * 3], &vec![0u8; T * N * 12]),
            )
            .read(),
        &["points", "shape"],
    );
    assert_error(
        Entries::valid()
            .set(
                "points",
                npy_bytes("<f4", false, &[T, N, 3], &vec![0u8; T * N * 12 - 4]),
            )
            .read(),
        &["points", "bytes"],
    );
    assert_error(
        Entries::valid()
            .set(
                "gripper",
                npy_bytes("<f4", false, &[T - 1], &f32_bytes(&[0.0; T - 1], false)),
            )
            .read(),
        &["gripper", "3 frames", "4"],
    );
    assert_error(
        Entries::valid()
            .set("gripper", npy_bytes("<i8", false, &[T], &[0u8; T * 8]))
            .read(),
        &["gripper", "float"],
    );
    assert_error(
        Entries::valid()
            .set(
                "timestamps",
                npy_bytes(
                    "<f8",
                    false,
                    &[T + 1],
                    &f64_bytes(&[0.0, 1.0, 2.0, 3.0, 4.0], false),
                ),
            )
            .read(),
        &["timestamps", "5 frames"],
    );
    assert_error(
        Entries::valid()
            .set(
                "colors",
                npy_bytes("|u1", false, &[T + 2, N, 3], &[0u8; (T + 2) * N * 3]),
            )
            .read(),
        &["colors", "6 frames"],
    );
    assert_error(
        Entries::valid()
            .set(
                "colors",
                npy_bytes("<f4", false, &[T, N, 3], &vec![0u8; T * N * 12]),
            )
            .read(),
        &["colors", "uint8"],
    );
    let mut points: Vec<f32> = vec![0.5; T * N * 3];
    points[3 * N * 3 + 1] = f32::NAN;
    assert_error(
        Entries::valid()
            .set(
                "points",
                npy_bytes("<f4", false, &[T, N, 3], &f32_bytes(&points, false)),
            )
            .read(),
        &["points", "frame 3", "NaN"],
    );
    assert_error(
        Entries::valid()
            .set("ee_pose", poses_with(1, |m| m[(0, 3)] = f64::INFINITY))
            .read(),
        &["ee_pose", "frame 1", "inf"],
    );
    assert_error(
        Entries::valid()
            .set("ee_pose", poses_with(2, |m| m[(0, 0)] += 0.01))
            .read(),
        &["ee_pose", "frame 2", "orthonormal"],
    );
    assert_error(
        Entries::valid()
            .set("ee_pose", poses_with(3, |m| m[(3, 0)] = 0.5))
            .read(),
        &["ee_pose", "frame 3", "bottom row"],
    );
    assert_error(
        Entries::valid()
            .set("ee_pose", poses_with(0, |m| m.row_mut(2).neg_mut()))
            .read(),
        &["ee_pose", "frame 0", "determinant"],
    );
    assert_error(
        Entries::valid()
            .set("ee_pose", poses_with(0, |m| m.row_mut(3).fill(0.0)))
            .read(),
        &["ee_pose", "frame 0"],
    );
    assert_error(
        Entries::valid()
            .set(
                "ee_pose",
                npy_bytes("<f8", false, &[T, 3, 4], &vec![0u8; T * 96]),
            )
            .read(),
        &["ee_pose", "shape"],
    );
    assert_error(
        Entries::valid()
            .set(
                "timestamps",
                npy_bytes("<f8", false, &[T], &f64_bytes(&[0.0, 0.1, 0.1, 0.3], false)),
            )
            .read(),
        &["timestamps", "frame 2"],
    );
    assert_error(
        Entries::valid()
            .set(
                "timestamps",
                npy_bytes(
                    "<f8",
                    false,
                    &[T],
                    &f64_bytes(&[0.0, 0.1, f64::NAN, 0.3], false),
                ),
            )
            .read(),
        &["timestamps", "frame 2"],
    );
    assert_error(
        Entries::valid()
            .set(
                "gripper",
                npy_bytes("<f4", false, &[T], &f32_bytes(&[0.0, 0.2, 1.5, 1.0], false)),
            )
            .read(),
        &["gripper", "frame 2", "1.5"],
    );
    assert_error(
        Entries::valid()
            .set(
                "gripper",
                npy_bytes(
                    "<f4",
                    false,
                    &[T],
                    &f32_bytes(&[0.0, -0.1, 0.0, 1.0], false),
                ),
            )
            .read(),
        &["gripper", "frame 1"],
    );
    // A trajectory-only episode (N = 0) cannot carry colours for points it does not have.
    assert_error(
        Entries::valid()
            .set("points", npy_bytes("<f4", false, &[T, 0, 3], &[]))
            .set(
                "colors",
                npy_bytes("|u1", false, &[T, N, 3], &[7u8; T * N * 3]),
            )
            .read(),
        &["colors"],
    );
    assert_error(
        Entries::valid()
            .set("points", npy_bytes("<f4", false, &[0, N, 3], &[]))
            .set("ee_pose", npy_bytes("<f8", false, &[0, 4, 4], &[]))
            .set("gripper", npy_bytes("<f4", false, &[0], &[]))
            .without("timestamps")
            .read(),
        &["points", "no frames"],
    );
    assert_error(
        Entries::valid()
            .set(
                "points",
                b"\x93NUMPY\x01\x00\x10\x00{'descr': '<f4'".to_vec(),
            )
            .read(),
        &["points"],
    );
    assert_error(
        Entries::valid()
            .set("instruction", npy_bytes("<f8", false, &[2], &[0u8; 16]))
            .read(),
        &["instruction", "string"],
    );
    assert_error(
        Entries::valid()
            .set(
                "camera_intrinsics",
                npy_bytes("<f8", false, &[4, 4], &[0u8; 128]),
            )
            .read(),
        &["camera_intrinsics", "shape"],
    );
}

#[test]
fn reading_a_file_names_it() {
    let missing = std::path::Path::new("/nonexistent/episode.npz");
    let message = read_npz_file(missing).unwrap_err().to_string();
    assert!(message.starts_with("/nonexistent/episode.npz"), "{message}");
}

#[test]
fn file_writes_are_atomic_and_name_their_target() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let path = dir.join("out.npz");
    let episode = synthetic_episode(3, 4);
    write_npz_file(&path, &episode, Compression::Stored).unwrap();
    write_npz_file(&path, &episode, Compression::Deflated).unwrap();
    assert_eq!(read_npz_file(&path).unwrap(), episode);
    let leftovers: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .filter_map(Result::ok)
        .map(|e| e.file_name())
        .collect();
    assert_eq!(leftovers.len(), 1, "temporary files left: {leftovers:?}");
    // The same file by another name is recognised (the commands' never-over-the-source check).
    assert!(umr_core::fs::is_same_file(
        &path,
        &dir.join(".").join("out.npz")
    ));
    assert!(!umr_core::fs::is_same_file(&path, &dir.join("other.npz")));
    // Writing into a missing directory is an error naming the target.
    let bad = dir.join("missing").join("x.npz");
    assert!(
        write_npz_file(&bad, &episode, Compression::Stored)
            .unwrap_err()
            .to_string()
            .contains("missing")
    );
}

/// Each entry of an archive: its name, compression method, CRC-32 and compressed bytes.
fn raw_entries(bytes: &[u8]) -> Vec<(String, zip::CompressionMethod, u32, Vec<u8>)> {
    let mut archive = zip::ZipArchive::new(std::io::Cursor::new(bytes)).unwrap();
    (0..archive.len())
        .map(|i| {
            let file = archive.by_index_raw(i).unwrap();
            let (name, method, crc) = (
                file.name().unwrap().into_owned(),
                file.compression(),
                file.crc32(),
            );
            let start = usize::try_from(file.data_start().unwrap()).unwrap();
            let size = usize::try_from(file.compressed_size()).unwrap();
            (name, method, crc, bytes[start..start + size].to_vec())
        })
        .collect()
}

#[test]
fn a_rewrite_copies_the_unchanged_entries_and_compresses_the_rest() {
    // A deflated source; the copy gains a layer and a changed gripper.
    let mut parts = synthetic_episode(40, 600).into_parts();
    let source_episode = Episode::new(parts.clone()).unwrap();
    let source = write_npz_bytes(&source_episode, Compression::Deflated).unwrap();
    parts.gripper[3] = 0.25;
    let mut rng = umr_core::rng::SplitMix64::new(9);
    parts.layers.push(umr_core::episode::Layer {
        name: "noise".into(),
        array: umr_core::episode::npy::NpyArray {
            shape: vec![40, 600],
            // Incompressible (full-precision random floats): stored, not deflated.
            data: ArrayData::F64(
                (0..40 * 600)
                    .map(|_| (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64)
                    .collect(),
            ),
        },
    });
    parts.layers.push(umr_core::episode::Layer {
        name: "zeros".into(),
        array: umr_core::episode::npy::NpyArray {
            shape: vec![40, 600],
            data: ArrayData::F32(vec![0.0; 40 * 600]),
        },
    });
    let edited = Episode::new(parts).unwrap();
    let reused = write_npz_bytes_reusing(&edited, Compression::Deflated, &source).unwrap();
    let plain = write_npz_bytes(&edited, Compression::Deflated).unwrap();
    // The same episode, the same entries in the same order, with the same contents.
    assert_eq!(read_npz_bytes(FILE, &reused).unwrap(), edited);
    let (ours, anew, theirs) = (
        raw_entries(&reused),
        raw_entries(&plain),
        raw_entries(&source),
    );
    let names = |entries: &[(String, zip::CompressionMethod, u32, Vec<u8>)]| -> Vec<String> {
        entries.iter().map(|e| e.0.clone()).collect()
    };
    assert_eq!(names(&ours), names(&anew));
    for ((name, method, crc, data), (_, _, crc_anew, _)) in ours.iter().zip(&anew) {
        assert_eq!(crc, crc_anew, "{name}");
        let in_source = theirs.iter().find(|e| &e.0 == name);
        match name.as_str() {
            // Unchanged: the source's compressed bytes, as they were.
            "points.npy" | "ee_pose.npy" | "timestamps.npy" => {
                assert_eq!(Some(data), in_source.map(|e| &e.3), "{name}");
            }
            "gripper.npy" => assert_ne!(Some(crc), in_source.map(|e| &e.2)),
            "noise.npy" => assert_eq!(*method, zip::CompressionMethod::Stored),
            "zeros.npy" => assert_eq!(*method, zip::CompressionMethod::Deflated),
            _ => {}
        }
    }
    // A stored source is not copied into a deflated output (nor anything from bytes that are
    // no archive).
    let stored = write_npz_bytes(&source_episode, Compression::Stored).unwrap();
    for from in [&stored[..], b"not a zip"] {
        let again = write_npz_bytes_reusing(&source_episode, Compression::Deflated, from).unwrap();
        assert!(
            raw_entries(&again)
                .iter()
                .filter(|e| e.0 == "points.npy")
                .all(|e| e.1 == zip::CompressionMethod::Deflated)
        );
        assert_eq!(read_npz_bytes(FILE, &again).unwrap(), source_episode);
    }
}

fn small_file() -> Vec<u8> {
    let mut episode = synthetic_episode(3, 4).into_parts();
    episode.layers.push(umr_core::episode::Layer {
        name: "labels".into(),
        array: umr_core::episode::npy::NpyArray {
            shape: vec![3, 4],
            data: ArrayData::I32(vec![1; 12]),
        },
    });
    write_npz_bytes(&Episode::new(episode).unwrap(), Compression::Stored).unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]

    #[test]
    fn mutated_files_never_panic(flips in prop::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..8)) {
        let mut bytes = small_file();
        for (at, value) in flips {
            let i = at.index(bytes.len());
            bytes[i] = value;
        }
        match read_npz_bytes(FILE, &bytes) {
            Ok(episode) => prop_assert!(episode.frames() >= 1),
            Err(error) => prop_assert!(error.to_string().starts_with(FILE)),
        }
    }

    #[test]
    fn truncated_files_are_errors(cut in any::<prop::sample::Index>()) {
        let bytes = small_file();
        let len = cut.index(bytes.len());
        let error = read_npz_bytes(FILE, &bytes[..len]).unwrap_err();
        prop_assert!(error.to_string().starts_with(FILE));
    }

    #[test]
    fn random_valid_episodes_round_trip(t in 1usize..6, n in 1usize..20, turn in -3.0..3.0f64) {
        let mut parts = umr_tests::synthetic_parts(t, n);
        let spin = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), turn).to_homogeneous();
        for m in &mut parts.ee_pose {
            *m = spin * *m;
        }
        let episode = Episode::new(parts).unwrap();
        let bytes = write_npz_bytes(&episode, Compression::Deflated).unwrap();
        prop_assert_eq!(read_npz_bytes(FILE, &bytes).unwrap(), episode);
    }
}

#[test]
fn a_trajectory_only_episode_reads_writes_back_and_is_framed_by_its_path() {
    let episode = Entries::valid()
        .set("points", npy_bytes("<f4", false, &[T, 0, 3], &[]))
        .read()
        .unwrap();
    assert_eq!((episode.frames(), episode.points_per_frame()), (T, 0));
    assert!(episode.frame_points(1).is_empty());
    let path: Vec<[f64; 3]> = episode
        .world_from_ee()
        .iter()
        .map(|p| p.translation.vector.into())
        .collect();
    let (lo, hi) = episode.bounds();
    for axis in 0..3 {
        let values = path.iter().map(|p| p[axis]);
        let (min, max) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
        assert!((f64::from(lo[axis]) - min).abs() < 1e-6, "axis {axis}");
        assert!((f64::from(hi[axis]) - max).abs() < 1e-6, "axis {axis}");
    }
    let bytes = write_npz_bytes(&episode, Compression::Stored).unwrap();
    assert_eq!(read_npz_bytes(FILE, &bytes).unwrap(), episode);
    // Points without poses to count the frames are still an error.
    assert_error(
        Entries::valid()
            .set("points", npy_bytes("<f4", false, &[0, 0, 3], &[]))
            .read(),
        &["points", "no frames"],
    );
}
