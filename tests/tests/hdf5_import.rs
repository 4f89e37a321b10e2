//! The robomimic and LIBERO HDF5 importer against files written by h5py
//! (`tests/python/robomimic_fixture.py`, the test venv): every demo, in the order of its number,
//! becomes a trajectory-only episode whose poses, gripper, rate and instruction are the file's;
//! the episode is written and read back, shown by the viewer, and refused by what needs point
//! clouds; a given depth camera makes clouds that lie on the scene's surfaces in its image's
//! colours; bad files are errors naming the file, the demo and the key. Needs the venv, so it is
//! ignored by a plain `cargo test`; `scripts/check.sh` runs it with `--ignored`.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::float_cmp)]

use std::path::Path;
use std::sync::OnceLock;

use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use umr_app::commands::convert::{ConvertOptions, convert, episode_file_name};
use umr_app::viewer::ViewerState;
use umr_core::episode::npy::{ArrayData, NpyArray};
use umr_core::episode::npz::read_npz_arrays_file;
use umr_core::episode::read_npz_file;
use umr_core::import::{ImportOptions, read_episodes};
use umr_core::segmentation::TeacherConfig;
use umr_core::segmentation::teacher::{SegmentationError, TeacherRun};

const ROBOMIMIC: [(&str, usize); 4] = [
    ("demo_0", 30),
    ("demo_1", 45),
    ("demo_2", 12),
    ("demo_10", 20),
];
const LIBERO: [(&str, usize); 2] = [("demo_0", 25), ("demo_1", 18)];

fn fixtures() -> &'static Path {
    static DIR: OnceLock<tempfile::TempDir> = OnceLock::new();
    DIR.get_or_init(|| umr_tests::python_fixture("robomimic_fixture.py", &[]))
        .path()
}

fn truth(key: &str) -> (Vec<usize>, Vec<f64>) {
    let arrays = read_npz_arrays_file(&fixtures().join("truth.npz")).unwrap();
    let NpyArray { shape, data } = arrays
        .into_iter()
        .find(|(k, _)| k == key)
        .unwrap_or_else(|| panic!("{key}"))
        .1;
    match data {
        ArrayData::F64(v) => (shape, v),
        other => panic!("{key}: {}", other.descr()),
    }
}

#[test]
#[ignore = "needs the test venv (h5py): scripts/check.sh runs it"]
fn robomimic_demos_become_trajectory_only_episodes_with_the_files_poses_and_gripper() {
    let episodes = read_episodes(
        &fixtures().join("robomimic.hdf5"),
        &ImportOptions::default(),
    )
    .unwrap();
    assert_eq!(episodes.len(), ROBOMIMIC.len());
    for (imported, (demo, frames)) in episodes.iter().zip(ROBOMIMIC) {
        let episode = &imported.episode;
        assert_eq!(
            (episode.frames(), episode.points_per_frame()),
            (frames, 0),
            "{demo}"
        );
        let (_, pos) = truth(&format!("robomimic/{demo}/pos"));
        let (_, quat) = truth(&format!("robomimic/{demo}/quat"));
        let (_, actions) = truth(&format!("robomimic/{demo}/actions"));
        for t in 0..frames {
            let pose = episode.world_from_ee()[t];
            let expected = Vector3::new(pos[3 * t], pos[3 * t + 1], pos[3 * t + 2]);
            assert!(
                (pose.translation.vector - expected).norm() < 1e-12,
                "{demo} {t}"
            );
            let q = UnitQuaternion::from_quaternion(Quaternion::new(
                quat[4 * t + 3],
                quat[4 * t],
                quat[4 * t + 1],
                quat[4 * t + 2],
            ));
            assert!(pose.rotation.angle_to(&q) < 1e-9, "{demo} {t}");
            assert_eq!(episode.gripper()[t], f64::midpoint(actions[7 * t + 6], 1.0));
        }
        // env_args' control_freq is 10 Hz.
        assert!((episode.timestamps_s()[1] - 0.1).abs() < 1e-12, "{demo}");
        assert!(episode.extras().iter().any(|(k, _)| k == "actions"));
        assert!(episode.extras().iter().any(|(k, _)| k == "states"));
    }
}

#[test]
#[ignore = "needs the test venv (h5py): scripts/check.sh runs it"]
fn libero_demos_read_their_rotation_vectors_and_instruction() {
    let episodes =
        read_episodes(&fixtures().join("libero.hdf5"), &ImportOptions::default()).unwrap();
    assert_eq!(episodes.len(), LIBERO.len());
    for (imported, (demo, frames)) in episodes.iter().zip(LIBERO) {
        let episode = &imported.episode;
        assert_eq!(episode.frames(), frames);
        assert_eq!(episode.instruction(), Some("put the bowl on the plate"));
        let (_, rotvec) = truth(&format!("libero/{demo}/rotvec"));
        for t in 0..frames {
            let expected = UnitQuaternion::from_scaled_axis(Vector3::new(
                rotvec[3 * t],
                rotvec[3 * t + 1],
                rotvec[3 * t + 2],
            ));
            assert!(episode.world_from_ee()[t].rotation.angle_to(&expected) < 1e-9);
        }
        assert!((episode.timestamps_s()[1] - 0.05).abs() < 1e-12);
    }
}

#[test]
#[ignore = "needs the test venv (h5py): scripts/check.sh runs it"]
fn a_trajectory_only_episode_converts_opens_in_the_viewer_and_is_refused_by_segmentation() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("episodes");
    let report = convert(&ConvertOptions {
        input: fixtures().join("robomimic.hdf5"),
        output: out.clone(),
        ..ConvertOptions::default()
    })
    .unwrap();
    assert!(report.contains("wrote 4 episodes"), "{report}");
    let path = out.join(episode_file_name(3));
    let written = read_npz_file(&path).unwrap();
    assert_eq!((written.frames(), written.points_per_frame()), (20, 0));
    let mut state = ViewerState::default();
    assert!(state.open_path(&path), "{:?}", state.error());
    assert_eq!(state.frames(), 20);
    let error = TeacherRun::new(std::sync::Arc::new(written), TeacherConfig::default())
        .err()
        .unwrap();
    assert!(matches!(error, SegmentationError::NoPoints), "{error}");
    assert!(error.to_string().contains("trajectory-only"));
    // What works on poses alone works; DES refuses.
    let info = umr_app::commands::info(&path, false).unwrap();
    assert!(info.contains("20"), "{info}");
    let flow = umr_app::commands::flow_report(&path, 3, 8).unwrap();
    assert!(
        umr_app::commands::flow::render(&flow, true)
            .unwrap()
            .contains("ego")
    );
    let error = umr_core::des::Des::new(
        std::sync::Arc::new(read_npz_file(&path).unwrap()),
        umr_core::des::DesConfig::default(),
    )
    .err()
    .unwrap();
    assert!(error.to_string().contains("trajectory-only"), "{error}");
}

#[test]
#[ignore = "needs the test venv (h5py): scripts/check.sh runs it"]
fn bad_files_name_the_file_demo_and_key() {
    let message = read_episodes(
        &fixtures().join("demo_bad_actions.hdf5"),
        &ImportOptions::default(),
    )
    .unwrap_err()
    .to_string();
    assert!(
        message.contains("demo_bad_actions.hdf5, episode 0 (demo_0)")
            && message.contains("data/demo_0/actions")
            && message.contains("--action-layout"),
        "{message}"
    );
    let declared = ImportOptions {
        action_layout: Some("skip5,gripper_pm1".parse().unwrap()),
        ..ImportOptions::default()
    };
    let episodes = read_episodes(&fixtures().join("demo_bad_actions.hdf5"), &declared).unwrap();
    assert_eq!(episodes[0].episode.frames(), 8);
    let message = read_episodes(
        &fixtures().join("robomimic.hdf5"),
        &ImportOptions {
            episode: Some(4),
            ..ImportOptions::default()
        },
    )
    .unwrap_err()
    .to_string();
    assert!(message.contains("episode 4 does not exist"), "{message}");
    // An HDF5 file that is not robomimic's: the truth file's arrays written as HDF5 by h5py
    // would do, but a cut file is enough to name the file.
    let bytes = std::fs::read(fixtures().join("libero.hdf5")).unwrap();
    let cut = fixtures().join("cut.hdf5");
    std::fs::write(&cut, &bytes[..bytes.len() / 3]).unwrap();
    let message = read_episodes(&cut, &ImportOptions::default())
        .unwrap_err()
        .to_string();
    assert!(message.contains("cut.hdf5"), "{message}");
}

#[test]
#[ignore = "needs the test venv (h5py): scripts/check.sh runs it"]
fn mutated_and_cut_files_are_errors_never_panics() {
    let bytes = std::fs::read(fixtures().join("robomimic.hdf5")).unwrap();
    let errors = umr_tests::mutation_errors(&bytes, 5, 300, "mutated.hdf5", &|mutated| {
        umr_core::import::read_episodes_bytes("mutated.hdf5", mutated, &ImportOptions::default())
            .map(|_| ())
            .map_err(|e| e.to_string())
    });
    assert!(errors > 50, "only {errors} of 300 mutations were errors");
}

#[test]
#[ignore = "needs the test venv (h5py): scripts/check.sh runs it"]
fn a_given_depth_camera_makes_clouds_on_the_table_and_box_in_the_images_colours() {
    use umr_core::import::depth_cloud::{CameraSpec, DepthEncoding};
    // tests/python/robomimic_fixture.py's DEPTH_CAMERA.
    let pinhole = [30.0, 30.0, 16.0, 12.0];
    let pose = [
        1.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, -1.0, 1.0, 0.0, 0.0, 0.0, 1.0,
    ];
    let (height, width, frames) = (24usize, 32usize, 6usize);
    let camera = CameraSpec::new(
        "agentview",
        pinhole,
        pose,
        DepthEncoding::Normalized {
            near_m: 0.05,
            far_m: 4.0,
        },
        None,
    )
    .unwrap();
    let options = ImportOptions {
        camera: Some(camera),
        ..ImportOptions::default()
    };
    let episode = read_episodes(&fixtures().join("robomimic_depth.hdf5"), &options)
        .unwrap()
        .remove(0)
        .episode;
    // Frame t lost t pixels to the far plane; every frame keeps the fewest any frame has.
    assert_eq!(episode.points_per_frame(), height * width - (frames - 1));
    assert!(episode.camera_intrinsics().is_some() && episode.camera_extrinsics().is_some());
    let (_, image) = truth("depth/image");
    let colors = episode.colors().unwrap();
    for t in 0..frames {
        let points = episode.frame_points(t);
        for (i, p) in points.iter().enumerate() {
            let top = (f64::from(p[2]) - 0.05).abs() < 1e-4;
            assert!(top || f64::from(p[2]).abs() < 1e-4, "frame {t} point {p:?}");
            // Back into the camera: x_C = x, y_C = −y, z_C = 1 − z.
            let z = 1.0 - f64::from(p[2]);
            let u = f64::from(p[0]) * 30.0 / z + 16.0 - 0.5;
            let v = -f64::from(p[1]) * 30.0 / z + 12.0 - 0.5;
            assert!(
                (u - u.round()).abs() < 1e-3 && (v - v.round()).abs() < 1e-3,
                "{u} {v}"
            );
            #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
            let (u, v) = (u.round() as usize, v.round() as usize);
            let at = ((t * height + v) * width + u) * 3;
            let color = colors[t * episode.points_per_frame() + i];
            #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
            let expected = [image[at] as u8, image[at + 1] as u8, image[at + 2] as u8];
            assert_eq!(color, expected, "frame {t} pixel ({u}, {v})");
            // The box covers |u - 16| < 6 and |v - 12| < 4.
            let in_box = (u as f64 - 16.0).abs() < 6.0 && (v as f64 - 12.0).abs() < 4.0;
            assert_eq!(top, in_box, "pixel ({u}, {v})");
        }
    }
    // A camera whose depth is not in the file names the key.
    let message = read_episodes(
        &fixtures().join("robomimic.hdf5"),
        &ImportOptions {
            episode: Some(0),
            ..options
        },
    )
    .unwrap_err()
    .to_string();
    assert!(
        message.contains("obs/agentview_depth") && message.contains("missing"),
        "{message}"
    );
}
