//! The Ray path (`integrations/ray`) under a lost worker: a local Ray cluster of two one-CPU
//! workers runs `umr segment` over a dataset of six episodes as two shards, and the
//! fault-injection hook kills the worker of the first task that finishes an input (once, on
//! that event, not on a timer). Ray retries the task; the retry skips the input the killed
//! attempt finished and does the rest. The dataset completes with one valid output and one
//! manifest line per input, nothing half-written. Needs the Ray venv (`--ignored`;
//! `integrations/ray/setup.sh`, `$UMR_RAY_PYTHON`).

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use serde_json::Value;
use umr_app::batch::Status;
use umr_app::batch::content_hash::{is_temporary, sha256_of};
use umr_app::batch::manifest::read_manifest;
use umr_app::batch::shard::shard_of;
use umr_core::episode::read_npz_file;

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn ray_python() -> PathBuf {
    std::env::var_os("UMR_RAY_PYTHON").map_or_else(
        || workspace().join("integrations/ray/.venv/bin/python"),
        PathBuf::from,
    )
}

fn files_under(dir: &Path, found: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            files_under(&path, found);
        } else {
            found.push(path);
        }
    }
}

#[test]
#[ignore = "needs the Ray venv (integrations/ray/setup.sh)"]
fn a_worker_killed_mid_run_is_retried_and_the_dataset_completes_once() {
    let temp = tempfile::tempdir().unwrap();
    let data = temp.path().join("data");
    let mut inputs = BTreeSet::new();
    for dir in ["a", "b"] {
        std::fs::create_dir_all(data.join(dir)).unwrap();
        for n in 1..=3 {
            let relative = format!("{dir}/ep{n}.npz");
            std::fs::copy(
                workspace().join("tests/data/lift_s7.npz"),
                data.join(&relative),
            )
            .unwrap();
            inputs.insert(relative);
        }
    }
    // Whichever shard's task finishes an input first is killed: both must have work left then.
    for shard in 0..2 {
        let size = inputs.iter().filter(|r| shard_of(r, 2) == shard).count();
        assert!(size >= 2, "shard {shard} has {size} input(s)");
    }
    let (out, marker, report) = (
        temp.path().join("out"),
        temp.path().join("killed.json"),
        temp.path().join("report.json"),
    );
    let mut driver = Command::new(ray_python())
        .args(["-m", "umr_ray.local", "segment"])
        .arg(&data)
        .arg("--out")
        .arg(&out)
        .args([
            "--umr",
            env!("CARGO_BIN_EXE_umr"),
            "--workers",
            "2",
            "--shards",
            "2",
        ])
        .arg("--fault-kill-once")
        .arg(&marker)
        .arg("--report")
        .arg(&report)
        .current_dir(temp.path())
        .spawn()
        .expect("run the Ray driver");
    // A cluster that never finishes fails the test in minutes, not at CI's limit.
    let deadline = Instant::now() + Duration::from_mins(5);
    let status = loop {
        if let Some(status) = driver.try_wait().unwrap() {
            break status;
        }
        if Instant::now() > deadline {
            let _ = driver.kill();
            let _ = driver.wait();
            panic!("the Ray run did not finish in 5 minutes");
        }
        std::thread::sleep(Duration::from_millis(200));
    };
    assert!(status.success());
    let report: Value = serde_json::from_slice(&std::fs::read(&report).unwrap()).unwrap();
    assert_eq!(report["ok"], true, "{report:#}");
    assert_eq!(report["merge"]["inputs"], 6, "{report:#}");
    assert_eq!(report["merge"]["ok"], 6, "{report:#}");

    // The kill happened, after one input of that shard, and the retry skipped it and did
    // the rest of the shard.
    let killed: Value = serde_json::from_slice(&std::fs::read(&marker).unwrap()).unwrap();
    let after = killed["after"].as_str().unwrap();
    let finished = inputs
        .iter()
        .find(|r| after.contains(&format!(" ok {r} ")))
        .unwrap_or_else(|| panic!("no input in {after:?}"));
    let shard = report["shards"]
        .as_array()
        .unwrap()
        .iter()
        .find(|s| s["shard"] == killed["shard"])
        .unwrap();
    let log: Vec<&str> = shard["log"]
        .as_array()
        .unwrap()
        .iter()
        .map(|l| l.as_str().unwrap())
        .collect();
    assert!(
        log.iter()
            .any(|l| l.contains(&format!("skipped {finished} "))),
        "{log:#?}"
    );
    assert!(log.iter().any(|l| l.contains("] ok ")), "{log:#?}");

    assert_complete_once(&out, &inputs);
}

/// One line per input, each output there with its hash, nothing half-written or extra.
fn assert_complete_once(out: &Path, inputs: &BTreeSet<String>) {
    let lines = read_manifest(&out.join("manifest.jsonl")).unwrap();
    assert!(lines.unreadable.is_empty());
    let relatives: BTreeSet<String> = lines.lines.iter().map(|l| l.relative.clone()).collect();
    assert_eq!(&relatives, inputs);
    assert_eq!(lines.lines.len(), inputs.len());
    for line in &lines.lines {
        assert_eq!(line.status, Status::Ok);
        let output = out.join(&line.relative);
        assert_eq!(line.output_sha256, Some(sha256_of(&output).unwrap()));
        assert!(
            read_npz_file(&output)
                .unwrap()
                .layer("foreground")
                .is_some()
        );
    }
    let mut files = Vec::new();
    files_under(out, &mut files);
    let names: BTreeSet<String> = files
        .iter()
        .map(|f| f.strip_prefix(out).unwrap().display().to_string())
        .collect();
    assert!(
        files
            .iter()
            .all(|f| !is_temporary(&f.file_name().unwrap().to_string_lossy())),
        "{names:?}"
    );
    let mut expected = inputs.clone();
    expected.extend(
        [
            "manifest.jsonl",
            "manifest.shard-0-of-2.jsonl",
            "manifest.shard-1-of-2.jsonl",
        ]
        .map(String::from),
    );
    assert_eq!(names, expected);
}
