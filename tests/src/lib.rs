//! Helpers shared by the workspace integration tests in `tests/tests/`: the robosuite
//! demonstrations kept in the repository (`tests/data/`, the bundled sample), the test venv's
//! Python, synthetic episodes, and hand-made NPY/NPZ files for the format variants that
//! `umr_core` itself never writes (big-endian, Fortran order, float16, `(T, 7)` poses, ...),
//! and for the browser test a static file server and a `WebDriver` client.

// Test support: a failed helper is a failed test, so panicking with a message is the intent.
#![allow(clippy::missing_panics_doc, clippy::expect_used)]

pub mod hands;
pub mod rosbridge_client;
pub mod scenes;
pub mod static_server;
pub mod webdriver;

use std::io::{Cursor, Write};
use std::path::PathBuf;

use nalgebra::{Isometry3, Matrix4, Vector3};
use umr_core::episode::layer_names::LABELS;
use umr_core::episode::npy::{ArrayData, NpyArray};
use umr_core::episode::truth::Truth;
use umr_core::episode::{Episode, EpisodeParts, Layer};

/// The workspace root.
#[must_use]
pub fn workspace_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The bundled sample demonstration (`assets/sample_lift.npz`: `lift_s0_e00` at 4096 points,
/// with its truth labels as the `labels` layer).
#[must_use]
pub fn sample_path() -> PathBuf {
    workspace_dir().join("assets").join("sample_lift.npz")
}

/// A file of `tests/data/` (see its README), failing loudly when it is missing.
#[must_use]
pub fn test_data_path(name: &str) -> PathBuf {
    let path = workspace_dir().join("tests").join("data").join(name);
    assert!(path.is_file(), "test data {} not found", path.display());
    path
}

/// The robosuite Lift demonstrations kept in the repository, reduced from the shared ones:
/// `lift_s0_e00` is the bundled sample (4096 points), `lift_s0_e01` and `lift_s0_e02` are in
/// `tests/data/` at 2048 points. Each comes with its `.truth.npz` over the same points.
#[must_use]
pub fn robosuite_lift_episodes() -> Vec<RobosuiteEpisode> {
    let sample = RobosuiteEpisode {
        name: "lift_s0_e00".into(),
        episode: sample_path(),
        truth: test_data_path("sample_lift.truth.npz"),
    };
    let reduced = ["lift_s0_e01", "lift_s0_e02"].map(|name| RobosuiteEpisode {
        name: name.into(),
        episode: test_data_path(&format!("{name}.npz")),
        truth: test_data_path(&format!("{name}.truth.npz")),
    });
    std::iter::once(sample).chain(reduced).collect()
}

/// The two-cube robosuite demonstrations (`stackon_*`: cube A placed on cube B; `stack_*`: A
/// placed on the table, B never touched), each with its truth: the reduced copies in
/// `tests/data/` (2048 points), or with `UMR_STACK_DATA` set, every `stack*.npz` with a
/// `.truth.npz` in that folder (the full-size shared ones, `bench/two_objects.sh`).
#[must_use]
pub fn robosuite_stack_episodes() -> Vec<RobosuiteEpisode> {
    let folder = std::env::var_os("UMR_STACK_DATA")
        .map_or_else(|| workspace_dir().join("tests").join("data"), PathBuf::from);
    let mut names: Vec<String> = std::fs::read_dir(&folder)
        .unwrap_or_else(|e| panic!("cannot list {}: {e}", folder.display()))
        .filter_map(|entry| {
            let name = entry.ok()?.file_name().into_string().ok()?;
            let stem = name.strip_suffix(".npz")?;
            let truth = std::path::Path::new(stem)
                .extension()
                .is_some_and(|e| e.eq_ignore_ascii_case("truth"));
            (stem.starts_with("stack") && !truth).then(|| stem.to_string())
        })
        .collect();
    names.sort();
    assert!(!names.is_empty(), "no stack*.npz in {}", folder.display());
    names
        .into_iter()
        .map(|name| RobosuiteEpisode {
            episode: folder.join(format!("{name}.npz")),
            truth: folder.join(format!("{name}.truth.npz")),
            name,
        })
        .collect()
}

/// A robosuite demonstration and its ground truth.
#[derive(Debug, Clone)]
pub struct RobosuiteEpisode {
    /// The shared episode it was reduced from.
    pub name: String,
    /// The episode NPZ.
    pub episode: PathBuf,
    /// Its `.truth.npz` (labels and `obj_pose`).
    pub truth: PathBuf,
}

impl RobosuiteEpisode {
    /// The episode, read.
    #[must_use]
    pub fn read(&self) -> Episode {
        umr_core::episode::read_npz_file(&self.episode).expect("test episode reads")
    }

    /// The episode with its truth labels as the `labels` layer (as the sample already has).
    #[must_use]
    pub fn read_labelled(&self) -> (Episode, Truth) {
        let mut episode = self.read();
        let truth = Truth::read_file(&self.truth, episode.frames(), episode.points_per_frame())
            .expect("test truth reads");
        episode
            .set_layer(Layer {
                name: LABELS.into(),
                array: NpyArray {
                    shape: vec![episode.frames(), episode.points_per_frame()],
                    data: ArrayData::I64(truth.labels.clone()),
                },
            })
            .expect("labels fit");
        (episode, truth)
    }
}

/// The Python of the test venv (`scripts/python-env.sh`): `$UMR_PYTHON`, else
/// `<workspace>/.venv/bin/python`; failing loudly when neither exists.
#[must_use]
pub fn venv_python() -> PathBuf {
    let path = std::env::var_os("UMR_PYTHON").map_or_else(
        || workspace_dir().join(".venv").join("bin").join("python"),
        PathBuf::from,
    );
    assert!(
        path.is_file(),
        "{} not found: create the test venv with scripts/python-env.sh (or set UMR_PYTHON)",
        path.display()
    );
    path
}

/// A temporary directory holding what `tests/python/SCRIPT` writes into it when run by the test
/// venv's Python with `args` after the directory (the importers' fixture writers); failing
/// loudly when the script does.
#[must_use]
pub fn python_fixture(script: &str, args: &[&str]) -> tempfile::TempDir {
    let dir = tempfile::tempdir().expect("a temporary directory");
    let status = std::process::Command::new(venv_python())
        .arg(workspace_dir().join("tests").join("python").join(script))
        .arg(dir.path())
        .args(args)
        .status()
        .expect("run the test venv's python");
    assert!(status.success(), "tests/python/{script} failed");
    dir
}

/// Feed `trials` mutated copies of `bytes` to `read` (every third cut short, the others with
/// 1–7 bits flipped, drawn from `seed`): each must read or fail with an error whose message
/// contains `names`; a panic fails the test with the trial's number. Returns how many failed.
pub fn mutation_errors(
    bytes: &[u8],
    seed: u64,
    trials: usize,
    names: &str,
    read: &dyn Fn(&[u8]) -> Result<(), String>,
) -> usize {
    let mut rng = umr_core::rng::SplitMix64::new(seed);
    let mut below = |n: usize| {
        let bound = std::num::NonZeroU64::new(n.max(1) as u64).expect("positive");
        usize::try_from(rng.below(bound)).expect("below a usize")
    };
    let mut errors = 0;
    for trial in 0..trials {
        let mut mutated = bytes.to_vec();
        if trial % 3 == 0 {
            mutated.truncate(below(bytes.len()));
        } else {
            for _ in 0..=trial % 7 {
                let at = below(mutated.len());
                mutated[at] ^= 1 << below(8);
            }
        }
        match std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| read(&mutated))) {
            Ok(Ok(())) => {}
            Ok(Err(message)) => {
                errors += 1;
                assert!(message.contains(names), "trial {trial}: {message}");
            }
            Err(payload) => {
                eprintln!("mutation trial {trial} panicked");
                std::panic::resume_unwind(payload)
            }
        }
    }
    errors
}

/// The Python of the robosuite integration's venv (`integrations/robosuite/setup.sh`):
/// `$UMR_ROBOSUITE_PYTHON`, else `<workspace>/integrations/robosuite/.venv/bin/python`; failing
/// loudly when neither exists.
#[must_use]
pub fn robosuite_python() -> PathBuf {
    let path = std::env::var_os("UMR_ROBOSUITE_PYTHON").map_or_else(
        || {
            workspace_dir()
                .join("integrations/robosuite/.venv")
                .join("bin")
                .join("python")
        },
        PathBuf::from,
    );
    assert!(
        path.is_file(),
        "{} not found: create the robosuite venv with integrations/robosuite/setup.sh (or set UMR_ROBOSUITE_PYTHON)",
        path.display()
    );
    path
}

/// A smooth synthetic trajectory: the end-effector moves and turns a little every frame.
#[must_use]
pub fn synthetic_poses(frames: usize) -> Vec<Isometry3<f64>> {
    (0..frames)
        .map(|i| {
            let s = i as f64;
            Isometry3::new(
                Vector3::new(0.1 + 0.01 * s, -0.2 + 0.004 * s * s / 10.0, 0.9 - 0.005 * s),
                Vector3::new(0.03 * s, -0.02 * s, 0.3 + 0.05 * s),
            )
        })
        .collect()
}

/// Valid parts of a synthetic episode with `frames` × `points` points, colours and a gripper
/// that closes at a third and opens at two thirds.
#[must_use]
pub fn synthetic_parts(frames: usize, points: usize) -> EpisodeParts {
    let poses = synthetic_poses(frames);
    let mut xyz = Vec::with_capacity(frames * points);
    let mut rgb = Vec::with_capacity(frames * points);
    for t in 0..frames {
        for i in 0..points {
            let a = (t * 31 + i * 17) as f32;
            xyz.push([
                (a * 0.013).sin() * 0.4,
                (a * 0.007).cos() * 0.3,
                0.75 + (i as f32) * 1e-3,
            ]);
            rgb.push([(i % 256) as u8, (t % 256) as u8, 128]);
        }
    }
    EpisodeParts {
        points_per_frame: points,
        points: xyz,
        colors: Some(rgb),
        ee_pose: poses.iter().map(Isometry3::to_homogeneous).collect(),
        gripper: (0..frames)
            .map(|t| {
                if 3 * t >= frames && 3 * t < 2 * frames {
                    1.0
                } else {
                    0.0
                }
            })
            .collect(),
        timestamps_s: Some((0..frames).map(|t| 0.1 * t as f64).collect()),
        instruction: Some("pick up the cube".into()),
        camera_intrinsics: Some(nalgebra::Matrix3::new(
            100.0, 0.0, 80.0, 0.0, 100.0, 80.0, 0.0, 0.0, 1.0,
        )),
        camera_extrinsics: Some(Matrix4::identity()),
        ..EpisodeParts::default()
    }
}

/// A valid synthetic episode.
#[must_use]
pub fn synthetic_episode(frames: usize, points: usize) -> Episode {
    Episode::new(synthetic_parts(frames, points)).expect("synthetic episode is valid")
}

/// An `.npy` file with an arbitrary header (`descr`, order, shape) and raw data bytes.
#[must_use]
pub fn npy_bytes(descr: &str, fortran_order: bool, shape: &[usize], data: &[u8]) -> Vec<u8> {
    let shape_text = match shape.len() {
        0 => "()".to_string(),
        1 => format!("({},)", shape[0]),
        _ => format!(
            "({})",
            shape
                .iter()
                .map(ToString::to_string)
                .collect::<Vec<_>>()
                .join(", ")
        ),
    };
    let order = if fortran_order { "True" } else { "False" };
    let mut header =
        format!("{{'descr': '{descr}', 'fortran_order': {order}, 'shape': {shape_text}, }}");
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(' ');
    }
    header.push('\n');
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    out.extend_from_slice(data);
    out
}

/// Little- or big-endian bytes of f64 values.
#[must_use]
pub fn f64_bytes(values: &[f64], big_endian: bool) -> Vec<u8> {
    values
        .iter()
        .flat_map(|v| {
            if big_endian {
                v.to_be_bytes()
            } else {
                v.to_le_bytes()
            }
        })
        .collect()
}

/// Little- or big-endian bytes of f32 values.
#[must_use]
pub fn f32_bytes(values: &[f32], big_endian: bool) -> Vec<u8> {
    values
        .iter()
        .flat_map(|v| {
            if big_endian {
                v.to_be_bytes()
            } else {
                v.to_le_bytes()
            }
        })
        .collect()
}

/// A zip of `(name, bytes)` entries, stored or Deflate-compressed.
#[must_use]
pub fn zip_bytes(entries: &[(String, Vec<u8>)], deflate: bool) -> Vec<u8> {
    let method = if deflate {
        zip::CompressionMethod::Deflated
    } else {
        zip::CompressionMethod::Stored
    };
    let mut zip = zip::ZipWriter::new(Cursor::new(Vec::new()));
    for (name, data) in entries {
        zip.start_file(
            name.as_str(),
            zip::write::SimpleFileOptions::default().compression_method(method),
        )
        .expect("start entry");
        zip.write_all(data).expect("write entry");
    }
    zip.finish().expect("finish zip").into_inner()
}

/// Reorder C-order elements of `shape` into Fortran order (each element `item` bytes).
#[must_use]
pub fn c_to_fortran(data: &[u8], shape: &[usize], item: usize) -> Vec<u8> {
    let count: usize = shape.iter().product();
    let mut out = vec![0u8; data.len()];
    let rank = shape.len();
    let mut c_strides = vec![1usize; rank];
    for d in (0..rank.saturating_sub(1)).rev() {
        c_strides[d] = c_strides[d + 1] * shape[d + 1];
    }
    let mut f_strides = vec![1usize; rank];
    for d in 1..rank {
        f_strides[d] = f_strides[d - 1] * shape[d - 1];
    }
    for c in 0..count {
        let f: usize = (0..rank)
            .map(|d| (c / c_strides[d]) % shape[d] * f_strides[d])
            .sum();
        out[f * item..(f + 1) * item].copy_from_slice(&data[c * item..(c + 1) * item]);
    }
    out
}
