//! The DP3 / `DemoGen` zarr importer against replay buffers written by zarr 2 and numcodecs
//! (`tests/python/dp3_fixture.py`, the test venv): every store (directory, `zarr.ZipStore`, a
//! zip of the directory as a browser upload has it) and every codec numcodecs' Blosc writes by
//! default reads back exactly the arrays numpy holds; the declared layouts give the poses and
//! the gripper; `umr convert` writes one episode or all; what is not declared, does not fit or
//! is not supported is an error naming the file, the array and the field. Needs the venv, so it
//! is ignored by a plain `cargo test`; `scripts/check.sh` runs it with `--ignored`.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::float_cmp)]

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use umr_app::commands::convert::{ConvertOptions, convert, episode_file_name};
use umr_core::episode::npy::{ArrayData, NpyArray};
use umr_core::episode::npz::read_npz_arrays_file;
use umr_core::episode::read_npz_file;
use umr_core::import::{ImportOptions, Imported, StateLayout, read_episodes};

const LENGTHS: [usize; 3] = [37, 50, 23];
const POINTS: usize = 256;
const STATE_LAYOUT: &str = "skip7,pos3,quat_xyzw4";
const ACTION_LAYOUT: &str = "skip6,gripper_pm1";

/// The fixtures, written once per test process.
fn fixtures() -> &'static Path {
    static DIR: OnceLock<tempfile::TempDir> = OnceLock::new();
    DIR.get_or_init(|| {
        let lengths: Vec<String> = LENGTHS.iter().map(ToString::to_string).collect();
        umr_tests::python_fixture(
            "dp3_fixture.py",
            &[
                "--points",
                &POINTS.to_string(),
                "--lengths",
                &lengths.join(","),
            ],
        )
    })
    .path()
}

fn options() -> ImportOptions {
    ImportOptions {
        state_layout: Some(STATE_LAYOUT.parse().unwrap()),
        action_layout: Some(ACTION_LAYOUT.parse().unwrap()),
        ..ImportOptions::default()
    }
}

fn truth() -> Vec<(String, NpyArray)> {
    read_npz_arrays_file(&fixtures().join("truth.npz")).unwrap()
}

fn f32s(arrays: &[(String, NpyArray)], key: &str) -> Vec<f32> {
    match &arrays.iter().find(|(k, _)| k == key).unwrap().1.data {
        ArrayData::F32(v) => v.clone(),
        other => panic!("{key}: {}", other.descr()),
    }
}

/// Check the episodes read against numpy's arrays, row by row.
fn check_against_truth(name: &str, episodes: &[Imported]) {
    let truth = truth();
    let (cloud, state, action) = (
        f32s(&truth, "point_cloud"),
        f32s(&truth, "state"),
        f32s(&truth, "action"),
    );
    assert_eq!(episodes.len(), LENGTHS.len(), "{name}");
    let mut row = 0;
    for (k, imported) in episodes.iter().enumerate() {
        let episode = &imported.episode;
        assert_eq!((imported.index, imported.of), (k, LENGTHS.len()), "{name}");
        assert_eq!(episode.frames(), LENGTHS[k], "{name} episode {k}");
        assert_eq!(episode.points_per_frame(), POINTS, "{name}");
        for t in 0..episode.frames() {
            let r = row + t;
            let expected = &cloud[r * POINTS * 6..(r + 1) * POINTS * 6];
            let colors = episode.frame_colors(t).unwrap();
            for (i, (p, c)) in episode.frame_points(t).iter().zip(colors).enumerate() {
                let e = &expected[i * 6..i * 6 + 6];
                assert_eq!(
                    p,
                    &[e[0], e[1], e[2]],
                    "{name} episode {k} frame {t} point {i}"
                );
                #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
                let rgb = [e[3] as u8, e[4] as u8, e[5] as u8];
                assert_eq!(c, &rgb, "{name} episode {k} frame {t} colour {i}");
            }
            let s: Vec<f64> = state[r * 14..(r + 1) * 14]
                .iter()
                .map(|&v| f64::from(v))
                .collect();
            let pose = Isometry3::from_parts(
                Translation3::new(s[7], s[8], s[9]),
                UnitQuaternion::from_quaternion(Quaternion::new(s[13], s[10], s[11], s[12])),
            );
            let got = episode.world_from_ee()[t];
            assert!(
                (got.translation.vector - pose.translation.vector).norm() < 1e-9,
                "{name} episode {k} frame {t}"
            );
            assert!(got.rotation.angle_to(&pose.rotation) < 1e-6, "{name}");
            let grip = f64::from(action[r * 7 + 6]);
            assert_eq!(
                episode.gripper()[t],
                f64::midpoint(grip, 1.0),
                "{name} frame {t}"
            );
        }
        row += episode.frames();
    }
}

#[test]
#[ignore = "needs the test venv (zarr, numcodecs): scripts/check.sh runs it"]
fn every_store_and_codec_numcodecs_writes_reads_back_as_numpy_has_it() {
    for name in [
        "zstd_shuffle.zarr",
        "lz4_shuffle.zarr",
        "lz4hc_noshuffle.zarr",
        "zlib_shuffle.zarr",
        "raw.zarr",
        "zipstore.zarr.zip",
        "uploaded.zip",
    ] {
        let episodes = read_episodes(&fixtures().join(name), &options())
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        check_against_truth(name, &episodes);
    }
}

#[test]
#[ignore = "needs the test venv (zarr, numcodecs): scripts/check.sh runs it"]
fn one_episode_reads_alone_and_a_missing_one_is_named() {
    let path = fixtures().join("zstd_shuffle.zarr");
    let all = read_episodes(&path, &options()).unwrap();
    let one = read_episodes(
        &path,
        &ImportOptions {
            episode: Some(1),
            ..options()
        },
    )
    .unwrap();
    assert_eq!(one.len(), 1);
    assert_eq!(one[0].index, 1);
    assert_eq!(one[0].episode, all[1].episode);
    let message = read_episodes(
        &path,
        &ImportOptions {
            episode: Some(3),
            ..options()
        },
    )
    .unwrap_err()
    .to_string();
    assert!(
        message.contains("zstd_shuffle.zarr") && message.contains("episode 3 does not exist"),
        "{message}"
    );
}

fn error_of(name: &str, options: &ImportOptions) -> String {
    read_episodes(&fixtures().join(name), options)
        .unwrap_err()
        .to_string()
}

#[test]
#[ignore = "needs the test venv (zarr, numcodecs): scripts/check.sh runs it"]
fn undeclared_or_misfit_layouts_and_unsupported_codecs_name_the_file_and_field() {
    let message = error_of("raw.zarr", &ImportOptions::default());
    assert!(
        message.contains("raw.zarr, episode 0")
            && message.contains("data/state")
            && message.contains("--state-layout"),
        "{message}"
    );
    let misfit = ImportOptions {
        state_layout: Some("pos3,quat_xyzw4,gripper1".parse().unwrap()),
        ..ImportOptions::default()
    };
    let message = error_of("raw.zarr", &misfit);
    assert!(
        message.contains("data/state") && message.contains("covers 8 columns but the rows have 14"),
        "{message}"
    );
    let no_gripper = ImportOptions {
        state_layout: Some(STATE_LAYOUT.parse().unwrap()),
        ..ImportOptions::default()
    };
    let message = error_of("raw.zarr", &no_gripper);
    assert!(
        message.contains("no gripper") && message.contains("--action-layout"),
        "{message}"
    );
    let message = error_of("bitshuffle.zarr", &options());
    assert!(
        message.contains("data/point_cloud/0.0.0") && message.contains("bit shuffle"),
        "{message}"
    );
    // A cut chunk.
    let dir = tempfile::tempdir().unwrap();
    let copy = dir.path().join("cut.zarr");
    copy_tree(&fixtures().join("lz4_shuffle.zarr"), &copy);
    let chunk = copy.join("data/state/2.0");
    let bytes = std::fs::read(&chunk).unwrap();
    std::fs::write(&chunk, &bytes[..bytes.len() / 2]).unwrap();
    let message = read_episodes(&copy, &options()).unwrap_err().to_string();
    assert!(
        message.contains("cut.zarr, episode 0") && message.contains("data/state/2.0"),
        "{message}"
    );
    // Episode ends that do not reach the last row (the fixture stores them raw).
    let ends: Vec<u8> = [37i64, 87, 100]
        .iter()
        .flat_map(|v| v.to_le_bytes())
        .collect();
    std::fs::write(copy.join("meta/episode_ends/0"), ends).unwrap();
    let message = read_episodes(&copy, &options()).unwrap_err().to_string();
    assert!(
        message.contains("meta/episode_ends")
            && message.contains("ends at row 100")
            && message.contains("110 rows"),
        "{message}"
    );
    // Not a zarr group at all.
    let message = read_episodes(dir.path(), &options())
        .unwrap_err()
        .to_string();
    assert!(
        message.contains("neither a zarr v2 group") && !message.contains("NPZ"),
        "{message}"
    );
    let layout: Result<StateLayout, _> = "pos3,quat3".parse();
    assert!(layout.is_err());
}

fn copy_tree(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for entry in std::fs::read_dir(from).unwrap() {
        let entry = entry.unwrap();
        let target = to.join(entry.file_name());
        if entry.file_type().unwrap().is_dir() {
            copy_tree(&entry.path(), &target);
        } else {
            std::fs::copy(entry.path(), target).unwrap();
        }
    }
}

fn convert_options(input: PathBuf, output: PathBuf) -> ConvertOptions {
    ConvertOptions {
        input,
        output,
        state_layout: Some(STATE_LAYOUT.parse().unwrap()),
        action_layout: Some(ACTION_LAYOUT.parse().unwrap()),
        ..ConvertOptions::default()
    }
}

#[test]
#[ignore = "needs the test venv (zarr, numcodecs): scripts/check.sh runs it"]
fn convert_writes_every_episode_into_a_directory_or_one_into_a_file() {
    let input = fixtures().join("zipstore.zarr.zip");
    let all = read_episodes(&input, &options()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("episodes");
    let report = convert(&convert_options(input.clone(), out.clone())).unwrap();
    assert!(report.contains("wrote 3 episodes"), "{report}");
    for imported in &all {
        let written = read_npz_file(&out.join(episode_file_name(imported.index))).unwrap();
        assert_eq!(written.points(), imported.episode.points());
        assert_eq!(written.gripper(), imported.episode.gripper());
        assert_eq!(written.world_from_ee(), imported.episode.world_from_ee());
        // The dataset's own rows stay in the episode.
        assert!(written.extras().iter().any(|(k, _)| k == "state"));
    }
    // Again without --force: nothing is replaced.
    let message = convert(&convert_options(input.clone(), out.clone()))
        .unwrap_err()
        .to_string();
    assert!(message.contains("episode_000.npz"), "{message}");
    let one = dir.path().join("one.npz");
    convert(&ConvertOptions {
        episode: Some(2),
        ..convert_options(input.clone(), one.clone())
    })
    .unwrap();
    assert_eq!(
        read_npz_file(&one).unwrap().points(),
        all[2].episode.points()
    );
    // An output inside the input directory is refused.
    let zarr = fixtures().join("raw.zarr");
    let message = convert(&convert_options(zarr.clone(), zarr.join("out")))
        .unwrap_err()
        .to_string();
    assert!(message.contains("raw.zarr"), "{message}");
    assert!(!zarr.join("out").exists());
}
