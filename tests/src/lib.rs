//! Helpers shared by the workspace integration tests in `tests/tests/`: where the shared data
//! lives, synthetic episodes, and hand-made NPY/NPZ files for the format variants that
//! `umr_core` itself never writes (big-endian, Fortran order, float16, `(T, 7)` poses, ...),
//! and for the browser test a static file server and a `WebDriver` client.

// Test support: a failed helper is a failed test, so panicking with a message is the intent.
#![allow(clippy::missing_panics_doc, clippy::expect_used)]

pub mod scenes;
pub mod static_server;
pub mod webdriver;

use std::io::{Cursor, Write};
use std::path::PathBuf;

use nalgebra::{Isometry3, Matrix4, Vector3};
use umr_core::episode::{Episode, EpisodeParts};

/// The shared material: `$UMR_SHARED_DIR`, else `<workspace root>/../shared`.
#[must_use]
pub fn shared_dir() -> PathBuf {
    match std::env::var_os("UMR_SHARED_DIR") {
        Some(dir) => PathBuf::from(dir),
        None => PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("..")
            .join("..")
            .join("shared"),
    }
}

/// A shared robosuite episode (`lift_s0_e0{index}.npz`), failing loudly when it is missing.
#[must_use]
pub fn shared_episode_path(index: usize) -> PathBuf {
    let path = shared_dir()
        .join("data")
        .join("robosuite_lift")
        .join(format!("lift_s0_e0{index}.npz"));
    assert!(
        path.is_file(),
        "shared demonstration {} not found: set UMR_SHARED_DIR to the shared material",
        path.display()
    );
    path
}

/// Its ground truth (`.truth.npz`).
#[must_use]
pub fn shared_truth_path(index: usize) -> PathBuf {
    shared_episode_path(index).with_extension("truth.npz")
}

/// The bundled sample demonstration.
#[must_use]
pub fn sample_path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join("assets")
        .join("sample_lift.npz")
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
