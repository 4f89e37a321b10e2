//! The episode format against numpy itself (`tests/python/npz_interop.py`, run with the test
//! venv's Python): numpy writes an episode with `np.savez_compressed` and with `np.savez`, umr
//! reads it (every value where numpy put it), writes it back stored and deflated (anew, and
//! reusing numpy's unchanged entries), and numpy
//! finds every `.npy` member byte for byte as it wrote it, and reads the same arrays. Needs the
//! venv (`scripts/python-env.sh`), so it is ignored by a plain `cargo test`; `scripts/check.sh`
//! runs it with `--ignored`.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::float_cmp)]

use std::path::Path;
use std::process::Command;

use umr_core::episode::npz::write_npz_file_reusing;
use umr_core::episode::{Compression, read_npz_file, write_npz_file};

fn script() -> std::path::PathBuf {
    umr_tests::workspace_dir()
        .join("tests")
        .join("python")
        .join("npz_interop.py")
}

fn python(args: &[&std::ffi::OsStr]) -> String {
    let output = Command::new(umr_tests::venv_python())
        .arg(script())
        .args(args)
        .output()
        .expect("run the test venv's python");
    let stdout = String::from_utf8_lossy(&output.stdout).into_owned();
    assert!(
        output.status.success(),
        "npz_interop.py {args:?}: {stdout}{}",
        String::from_utf8_lossy(&output.stderr)
    );
    stdout
}

fn check_values(path: &Path) {
    let episode = read_npz_file(path).unwrap();
    assert_eq!((episode.frames(), episode.points_per_frame()), (6, 50));
    for t in 0..6 {
        for i in [0usize, 17, 49] {
            let p = episode.frame_points(t)[i];
            assert_eq!(p[0], (0.001 * i as f64 + 0.01 * t as f64) as f32, "{t} {i}");
            assert_eq!(p[1], (i as f64).sin() as f32);
            assert_eq!(p[2], ((t + i) as f64).cos() as f32);
            let c = episode.frame_colors(t).unwrap()[i];
            assert_eq!(
                c,
                [
                    ((i * 7 + t) % 256) as u8,
                    ((i + 3 * t) % 256) as u8,
                    ((2 * i) % 256) as u8
                ]
            );
        }
        let m = episode.ee_pose_matrices()[t];
        assert_eq!(m[(0, 0)], (0.1 * t as f64).cos());
        assert_eq!(m[(0, 3)], 0.1 * t as f64);
    }
    assert_eq!(episode.gripper(), &[0.0, 0.0, 1.0, 1.0, 1.0, 0.0]);
    assert_eq!(episode.instruction(), Some("pick up the cube"));
    let labels = episode.labels().unwrap();
    assert_eq!(labels[..4], [0, 1, 2, 0]);
    assert!(episode.layer("frame_score").is_some());
    // A string array is no layer: it is kept verbatim and written back.
    assert_eq!(episode.extras().len(), 1);
    assert_eq!(episode.extras()[0].0, "notes");
}

#[test]
#[ignore = "needs the test venv (scripts/python-env.sh); scripts/check.sh runs it"]
fn episodes_round_trip_through_numpy_byte_for_byte() {
    let tmp = tempfile::tempdir().unwrap();
    for (numpy_name, flag) in [("compressed.npz", None), ("stored.npz", Some("--stored"))] {
        let written_by_numpy = tmp.path().join(numpy_name);
        let mut args = vec!["write".as_ref(), written_by_numpy.as_os_str()];
        args.extend(flag.map(std::ffi::OsStr::new));
        python(&args);
        check_values(&written_by_numpy);
        let episode = read_npz_file(&written_by_numpy).unwrap();
        let source = std::fs::read(&written_by_numpy).unwrap();
        for compression in [Compression::Stored, Compression::Deflated] {
            // Written anew, and written reusing numpy's own entries where they are unchanged.
            for reusing in [false, true] {
                let ours = tmp
                    .path()
                    .join(format!("umr_{compression:?}_{reusing}_{numpy_name}"));
                if reusing {
                    write_npz_file_reusing(&ours, &episode, compression, &source).unwrap();
                } else {
                    write_npz_file(&ours, &episode, compression).unwrap();
                }
                let answer = python(&[
                    "compare".as_ref(),
                    written_by_numpy.as_os_str(),
                    ours.as_os_str(),
                ]);
                assert!(answer.starts_with("OK 11 members"), "{answer}");
                check_values(&ours);
            }
        }
    }
}
