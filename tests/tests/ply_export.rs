//! `umr export-ply` against `plyfile`, the Python PLY library (`tests/python/ply_check.py`, the
//! test venv): one frame of an episode with colours and per-point layers of every dtype the
//! format maps reads back with each property's name, PLY type and value, and the frame's pose
//! in the comments. Needs the venv, so it is ignored by a plain `cargo test`; `scripts/check.sh`
//! runs it with `--ignored`.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::float_cmp)]

use std::process::Command;

use umr_app::commands::export_ply::{ExportPlyOptions, run};
use umr_core::episode::npy::{ArrayData, NpyArray};
use umr_core::episode::{Compression, Episode, Layer, read_npz_file, write_npz_file};

fn layer(name: &str, shape: &[usize], data: ArrayData) -> Layer {
    Layer {
        name: name.into(),
        array: NpyArray {
            shape: shape.to_vec(),
            data,
        },
    }
}

/// The bundled sample with layers of the dtypes PLY maps: 64-bit integers that fit in 32 bits
/// become `int`, ones that do not become `double`; booleans `uchar`; float64 `double`.
fn episode_with_layers() -> Episode {
    let mut episode = read_npz_file(&umr_tests::sample_path()).unwrap();
    let (t, n) = (episode.frames(), episode.points_per_frame());
    let count = t * n;
    #[allow(clippy::cast_possible_wrap, clippy::cast_precision_loss)]
    let layers = [
        layer(
            "q",
            &[t, n],
            ArrayData::F32((0..count).map(|i| i as f32 * 0.5).collect()),
        ),
        layer(
            "small_ids",
            &[t, n],
            ArrayData::I64((0..count).map(|i| (i % 7) as i64 - 3).collect()),
        ),
        layer(
            "big_ids",
            &[t, n],
            ArrayData::I64((0..count).map(|i| (i as i64) << 33).collect()),
        ),
        layer(
            "flag",
            &[t, n],
            ArrayData::Bool((0..count).map(|i| i.is_multiple_of(3)).collect()),
        ),
        layer(
            "distance",
            &[t, n],
            ArrayData::F64((0..count).map(|i| i as f64 * 1e-3).collect()),
        ),
        layer("per_frame", &[t], ArrayData::F32(vec![1.0; t])),
    ];
    for l in layers {
        episode.set_layer(l).unwrap();
    }
    episode
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-15 * b.abs().max(1.0)
}

#[test]
#[ignore = "needs the test venv's plyfile (scripts/python-env.sh); scripts/check.sh runs it"]
fn a_frame_reads_back_in_plyfile_with_its_colours_layers_and_pose() {
    let dir = tempfile::tempdir().unwrap();
    let episode = episode_with_layers();
    let n = episode.points_per_frame();
    let input = dir.path().join("episode.npz");
    write_npz_file(&input, &episode, Compression::Stored).unwrap();
    let output = dir.path().join("frame.ply");
    let frame = 100;
    let report = run(&ExportPlyOptions {
        input: input.clone(),
        frame,
        output: output.clone(),
        force: false,
    })
    .unwrap();
    assert!(report.contains("4096 points"), "{report}");
    let indices = [0usize, 1234, n - 1];
    let out = Command::new(umr_tests::venv_python())
        .arg(
            umr_tests::workspace_dir()
                .join("tests")
                .join("python")
                .join("ply_check.py"),
        )
        .arg(&output)
        .args(indices.map(|i| i.to_string()))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let read: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(read["count"], n);
    assert_eq!(read["format"], "<");
    let properties: Vec<(String, String)> = read["properties"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| (p[0].as_str().unwrap().into(), p[1].as_str().unwrap().into()))
        .collect();
    let type_of = |name: &str| {
        properties.iter().find(|(p, _)| p == name).map_or_else(
            || panic!("no property {name} in {properties:?}"),
            |(_, t)| t.as_str(),
        )
    };
    assert_eq!(type_of("x"), "float32");
    assert_eq!(type_of("red"), "uint8");
    assert_eq!(type_of("labels"), "int32");
    assert_eq!(type_of("q"), "float32");
    assert_eq!(type_of("small_ids"), "int32");
    assert_eq!(type_of("big_ids"), "float64");
    assert_eq!(type_of("flag"), "uint8");
    assert_eq!(type_of("distance"), "float64");
    // A per-frame layer is no vertex property.
    assert!(properties.iter().all(|(p, _)| p != "per_frame"));
    let points = episode.frame_points(frame);
    let colors = episode.frame_colors(frame).unwrap();
    let labels = episode.labels().unwrap();
    for i in indices {
        let row = &read["rows"][i.to_string()];
        let k = frame * n + i;
        // serde_json's float parsing may be one unit in the last place off; f32 values are
        // compared as f32, f64 ones to 1e-15.
        #[allow(clippy::cast_possible_truncation)]
        let as_f32 = |v: &serde_json::Value| v.as_f64().unwrap() as f32;
        assert_eq!(as_f32(&row["x"]), points[i][0]);
        assert_eq!(as_f32(&row["z"]), points[i][2]);
        assert_eq!(row["green"].as_u64().unwrap(), u64::from(colors[i][1]));
        assert_eq!(row["labels"].as_i64().unwrap(), labels[k]);
        #[allow(clippy::cast_precision_loss, clippy::cast_possible_wrap)]
        {
            assert_eq!(as_f32(&row["q"]), k as f32 * 0.5);
            assert_eq!(row["small_ids"].as_i64().unwrap(), (k % 7) as i64 - 3);
            assert!(close(
                row["big_ids"].as_f64().unwrap(),
                ((k as i64) << 33) as f64
            ));
            assert_eq!(
                row["flag"].as_u64().unwrap(),
                u64::from(k.is_multiple_of(3))
            );
            assert!(close(row["distance"].as_f64().unwrap(), k as f64 * 1e-3));
        }
    }
    let comments: Vec<&str> = read["comments"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c.as_str().unwrap())
        .collect();
    let pose = comments
        .iter()
        .find_map(|c| c.strip_prefix("world_from_ee "))
        .unwrap();
    let values: Vec<f64> = pose.split(' ').map(|v| v.parse().unwrap()).collect();
    let m = read_npz_file(&input).unwrap().ee_pose_matrices()[frame];
    assert_eq!(values.len(), 16);
    for (i, v) in values.iter().enumerate() {
        assert_eq!(*v, m[(i / 4, i % 4)]);
    }
}

#[test]
fn a_frame_past_the_end_is_an_error_naming_the_file_and_nothing_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let output = dir.path().join("frame.ply");
    let message = run(&ExportPlyOptions {
        input: umr_tests::sample_path(),
        frame: 222,
        output: output.clone(),
        force: false,
    })
    .unwrap_err()
    .to_string();
    assert!(
        message.contains("sample_lift.npz") && message.contains("past the last frame"),
        "{message}"
    );
    assert!(!output.exists());
}
