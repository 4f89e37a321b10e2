//! The `LeRobot` v3 importer against a dataset written by pyarrow as `LeRobot` lays it out
//! (`tests/python/lerobot_fixture.py`, the test venv; the `lerobot` package itself needs torch):
//! episodes packed several to a data file come apart by `episode_index`, with the declared state
//! and action layouts, the file's timestamps and the tasks as instructions, from the directory
//! and from a zip of it; what is not declared, not v3 or only video is an error naming the file
//! and the field. Needs the venv, so it is ignored by a plain `cargo test`; `scripts/check.sh`
//! runs it with `--ignored`.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::float_cmp)]

use std::path::Path;
use std::sync::OnceLock;

use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use umr_core::episode::npy::ArrayData;
use umr_core::episode::npz::read_npz_arrays_file;
use umr_core::import::{ImportOptions, read_episodes};

const LENGTHS: [usize; 3] = [21, 34, 13];
const TASKS: [&str; 2] = ["pick up the red cube", "stack the cube on the green one"];
const FPS: f64 = 15.0;

fn fixtures() -> &'static Path {
    static DIR: OnceLock<tempfile::TempDir> = OnceLock::new();
    DIR.get_or_init(|| umr_tests::python_fixture("lerobot_fixture.py", &[]))
        .path()
}

fn options() -> ImportOptions {
    ImportOptions {
        state_layout: Some("pos3,quat_xyzw4,gripper1".parse().unwrap()),
        ..ImportOptions::default()
    }
}

fn truth(key: &str) -> Vec<f64> {
    let arrays = read_npz_arrays_file(&fixtures().join("truth.npz")).unwrap();
    match &arrays.iter().find(|(k, _)| k == key).unwrap().1.data {
        ArrayData::F64(v) => v.clone(),
        other => panic!("{key}: {}", other.descr()),
    }
}

#[test]
#[ignore = "needs the test venv (pyarrow): scripts/check.sh runs it"]
fn episodes_packed_in_data_files_come_apart_with_their_layouts_times_and_tasks() {
    for input in ["dataset", "dataset.zip"] {
        let episodes = read_episodes(&fixtures().join(input), &options())
            .unwrap_or_else(|e| panic!("{input}: {e}"));
        assert_eq!(episodes.len(), LENGTHS.len(), "{input}");
        for (e, imported) in episodes.iter().enumerate() {
            let episode = &imported.episode;
            assert_eq!(
                (episode.frames(), episode.points_per_frame()),
                (LENGTHS[e], 0)
            );
            assert_eq!(episode.instruction(), Some(TASKS[e % 2]), "{input} {e}");
            let state = truth(&format!("state_{e}"));
            for t in 0..LENGTHS[e] {
                let s = &state[t * 8..t * 8 + 8];
                let pose = episode.world_from_ee()[t];
                assert!((pose.translation.vector - Vector3::new(s[0], s[1], s[2])).norm() < 1e-9);
                let q = UnitQuaternion::from_quaternion(Quaternion::new(s[6], s[3], s[4], s[5]));
                assert!(pose.rotation.angle_to(&q) < 1e-6);
                assert_eq!(episode.gripper()[t], s[7]);
                #[allow(clippy::cast_precision_loss)]
                let expected = t as f64 / FPS;
                assert!((episode.timestamps_s()[t] - expected).abs() < 1e-6);
            }
            assert!(episode.extras().iter().any(|(k, _)| k == "action"));
        }
    }
    // The gripper from the action instead: the same commands, from -1 … +1.
    let from_action = read_episodes(
        &fixtures().join("dataset"),
        &ImportOptions {
            state_layout: Some("pos3,quat_xyzw4,skip1".parse().unwrap()),
            action_layout: Some("skip6,gripper_pm1".parse().unwrap()),
            ..ImportOptions::default()
        },
    )
    .unwrap();
    let from_state = read_episodes(&fixtures().join("dataset"), &options()).unwrap();
    for (a, s) in from_action.iter().zip(&from_state) {
        assert_eq!(a.episode.gripper(), s.episode.gripper());
    }
}

#[test]
#[ignore = "needs the test venv (pyarrow): scripts/check.sh runs it"]
fn undeclared_layouts_old_versions_and_lone_files_are_errors_naming_them() {
    let message = read_episodes(&fixtures().join("dataset"), &ImportOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        message.contains("episode 0")
            && message.contains("observation.state")
            && message.contains("--state-layout"),
        "{message}"
    );
    let dir = tempfile::tempdir().unwrap();
    let copy = dir.path().join("old");
    std::fs::create_dir_all(copy.join("meta")).unwrap();
    let info = std::fs::read_to_string(fixtures().join("dataset/meta/info.json")).unwrap();
    std::fs::write(copy.join("meta/info.json"), info.replace("v3.0", "v2.1")).unwrap();
    let message = read_episodes(&copy, &options()).unwrap_err().to_string();
    assert!(
        message.contains("meta/info.json") && message.contains("v2.1"),
        "{message}"
    );
    // Only a video feature: out of scope, and the error says so.
    let video_only = info.replace("\"observation.state\"", "\"observation.joints\"");
    std::fs::write(
        copy.join("meta/info.json"),
        video_only.replace("v2.1", "v3.0"),
    )
    .unwrap();
    let message = read_episodes(&copy, &options()).unwrap_err().to_string();
    assert!(
        message.contains("observation.images.front") && message.contains("out of scope"),
        "{message}"
    );
    let lone = fixtures().join("dataset/data/chunk-000/file-000.parquet");
    let message = read_episodes(&lone, &options()).unwrap_err().to_string();
    assert!(message.contains("meta/info.json"), "{message}");
    let message = read_episodes(
        &fixtures().join("dataset"),
        &ImportOptions {
            episode: Some(3),
            ..options()
        },
    )
    .unwrap_err()
    .to_string();
    assert!(message.contains("episode 3 does not exist"), "{message}");
}

#[test]
#[ignore = "needs the test venv (pyarrow): scripts/check.sh runs it"]
fn mutated_and_cut_data_files_are_errors_never_panics() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("dataset");
    for key in [
        "meta/info.json",
        "meta/tasks.parquet",
        "data/chunk-000/file-000.parquet",
        "data/chunk-000/file-001.parquet",
    ] {
        let target = root.join(key);
        std::fs::create_dir_all(target.parent().unwrap()).unwrap();
        std::fs::copy(fixtures().join("dataset").join(key), target).unwrap();
    }
    let file = root.join("data/chunk-000/file-000.parquet");
    let bytes = std::fs::read(&file).unwrap();
    let errors = umr_tests::mutation_errors(&bytes, 9, 200, "dataset", &|mutated| {
        std::fs::write(&file, mutated).unwrap();
        read_episodes(&root, &options())
            .map(|_| ())
            .map_err(|e| e.to_string())
    });
    assert!(errors > 50, "only {errors} of 200 mutations were errors");
}
