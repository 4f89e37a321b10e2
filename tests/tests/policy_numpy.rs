//! The policy's forward pass against an independent NumPy implementation
//! (`bench/policy_numpy.py`, run with the test venv's Python, which reads the checkpoint with
//! the `safetensors` package): `umr infer --trace` writes the raw inputs of one velocity
//! evaluation (the FPS subsample, the token centres and kNN neighbours, `C_t`, both streams'
//! `x_τ`, τ) with candle's outputs, NumPy recomputes `PriorSeg` and both velocities from them,
//! and they must agree to 1e-4 relative — for the bundled checkpoint (ReLU) at several frames
//! and flow times, and for a seeded GELU network. A trace whose output was nudged by 0.1 % is
//! refused, so the comparison can fail. Needs the venv (`scripts/python-env.sh`): ignored by a
//! plain `cargo test`, run by `scripts/check.sh` with `--ignored`.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::float_cmp,
    clippy::doc_markdown
)]

use std::path::{Path, PathBuf};
use std::process::Command;

use umr_app::commands::infer::{InferOptions, run};
use umr_core::episode::npy::ArrayData;
use umr_core::episode::npz::{read_npz_arrays_file, write_npz_arrays_file};
use umr_core::episode::{Compression, read_npz_file};
use umr_core::policy::checkpoint::{CheckpointMeta, save};
use umr_core::policy::config::{Activation, PolicyConfig};
use umr_core::policy::coupling::Normalization;
use umr_core::policy::model::Policy;
use umr_core::policy::params::Params;

fn bundled_policy() -> PathBuf {
    umr_tests::workspace_dir().join("assets").join("policy")
}

/// Run the NumPy check; its exit status and its JSON report.
fn numpy(model: &Path, trace: &Path) -> (bool, serde_json::Value) {
    let output = Command::new(umr_tests::venv_python())
        .arg(
            umr_tests::workspace_dir()
                .join("bench")
                .join("policy_numpy.py"),
        )
        .arg(model)
        .arg(trace)
        .output()
        .expect("run the test venv's python");
    let stdout = String::from_utf8_lossy(&output.stdout);
    let report = serde_json::from_str(&stdout).unwrap_or_else(|e| {
        panic!(
            "policy_numpy.py printed no JSON ({e}): {stdout}{}",
            String::from_utf8_lossy(&output.stderr)
        )
    });
    (output.status.success(), report)
}

fn trace(model: &Path, frame: usize, step: usize, out: &Path) {
    run(&InferOptions {
        model: model.to_path_buf(),
        input: umr_tests::sample_path(),
        frame,
        seed: 5,
        repeat: 1,
        trace: Some((out.to_path_buf(), step)),
        json: true,
    })
    .unwrap();
}

/// A seeded, untrained GELU network of the default sizes with the sample's rough statistics.
fn gelu_checkpoint(dir: &Path) {
    let config = PolicyConfig {
        activation: Activation::Gelu,
        ..PolicyConfig::default()
    };
    let mut params = Params::new(11);
    Policy::new(&mut params, &config).unwrap();
    let stats = Normalization {
        mean: [0.0, 0.0, 0.9, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.5],
        std: [0.05, 0.05, 0.05, 0.01, 0.01, 0.01, 0.01, 0.01, 0.01, 0.5],
    };
    let meta = CheckpointMeta {
        policy: config,
        world: stats,
        ego: stats,
        training: serde_json::json!({ "note": "untrained, for the NumPy comparison" }),
    };
    save(dir, &params, &meta).unwrap();
}

#[test]
#[ignore = "needs the test venv (scripts/python-env.sh); scripts/check.sh runs it"]
fn numpy_recomputes_candles_forward_pass_to_1e_4_and_refuses_a_nudged_output() {
    let dir = tempfile::tempdir().unwrap();
    let gelu = dir.path().join("gelu");
    gelu_checkpoint(&gelu);
    let frames = read_npz_file(&umr_tests::sample_path()).unwrap().frames();
    let cases = [
        (bundled_policy(), 0, 0),
        (bundled_policy(), frames / 3, 3),
        (bundled_policy(), frames - 1, 9),
        (gelu.clone(), frames / 2, 5),
    ];
    for (k, (model, frame, step)) in cases.iter().enumerate() {
        let path = dir.path().join(format!("trace{k}.npz"));
        trace(model, *frame, *step, &path);
        let (passed, report) = numpy(model, &path);
        assert!(
            passed,
            "{} frame {frame} step {step}: {report}",
            model.display()
        );
        let expected = if model == &gelu { "gelu" } else { "relu" };
        assert_eq!(report["activation"], expected);
        for name in ["prior_seg_logits", "velocity_world", "velocity_ego"] {
            let error = report["relative_error"][name].as_f64().unwrap();
            assert!(error <= 1e-4, "{name}: {error}");
        }
    }

    // The same trace with one velocity entry 0.1 % off is refused.
    let path = dir.path().join("trace1.npz");
    let mut arrays = read_npz_arrays_file(&path).unwrap();
    let (_, velocity) = arrays
        .iter_mut()
        .find(|(name, _)| name == "velocity_ego")
        .unwrap();
    let ArrayData::F32(values) = &mut velocity.data else {
        panic!("velocity_ego is float32");
    };
    let largest = values
        .iter()
        .copied()
        .fold(0f32, |m, v| if v.abs() > m.abs() { v } else { m });
    let at = values.iter().position(|v| *v == largest).unwrap();
    values[at] *= 1.001;
    let nudged = dir.path().join("nudged.npz");
    write_npz_arrays_file(&nudged, &arrays, Compression::Stored).unwrap();
    let (passed, report) = numpy(&bundled_policy(), &nudged);
    assert!(!passed, "{report}");
    let error = report["relative_error"]["velocity_ego"].as_f64().unwrap();
    assert!(error > 5e-4, "{report}");
}
