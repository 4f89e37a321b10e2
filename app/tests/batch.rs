//! Dataset runs of the `umr` binary end to end (`umr segment|augment|convert DIR`, `umr
//! manifest merge`): outputs mirror the inputs' relative paths; the manifest has one line per
//! input with hashes that match the files; a bad input fails alone, listed, with a non-zero
//! exit; a rerun skips what is done and verified and redoes what is missing, corrupt or left
//! half-written; shards cover the dataset once and merge into the whole run's manifest.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use umr_app::batch::content_hash::sha256_of;
use umr_app::batch::manifest::read_manifest;
use umr_app::batch::{ManifestLine, Status};
use umr_core::episode::read_npz_file;

fn umr_in(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_umr"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("run umr")
}

fn small_episode() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/data/lift_s7.npz")
}

/// `data/` with three copies of a small episode in two folders, its truth file (not an input)
/// and one file that is not an episode.
fn dataset(root: &Path) {
    for (dir, name) in [
        ("a", "one_s7.npz"),
        ("a", "two_s7.npz"),
        ("b/c", "one_s7.npz"),
    ] {
        let dir = root.join("data").join(dir);
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::copy(small_episode(), dir.join(name)).unwrap();
    }
    std::fs::write(root.join("data/a/one_s7.truth.npz"), b"not an input").unwrap();
    std::fs::write(root.join("data/b/bad.npz"), b"not an episode").unwrap();
}

fn lines_by_input(manifest: &Path) -> BTreeMap<String, ManifestLine> {
    let read = read_manifest(manifest).unwrap();
    assert!(read.unreadable.is_empty());
    let mut by_input = BTreeMap::new();
    for line in read.lines {
        assert!(
            by_input.insert(line.relative.clone(), line).is_none(),
            "two lines for one input in {}",
            manifest.display()
        );
    }
    by_input
}

fn stderr(output: &Output) -> String {
    String::from_utf8_lossy(&output.stderr).into_owned()
}

#[test]
fn segment_over_a_directory_mirrors_paths_records_hashes_fails_alone_and_resumes() {
    let temp = tempfile::tempdir().unwrap();
    let root = temp.path();
    dataset(root);
    let run = umr_in(root, &["segment", "data", "--out", "out", "--jobs", "2"]);
    assert!(!run.status.success(), "a bad input must fail the run");
    let log = stderr(&run);
    assert!(log.contains("failed b/bad.npz"), "{log}");
    assert!(log.contains("3 done, 0 already done, 1 failed"), "{log}");
    let manifest = root.join("out/manifest.jsonl");
    let lines = lines_by_input(&manifest);
    let names: Vec<&str> = lines.keys().map(String::as_str).collect();
    assert_eq!(
        names,
        [
            "a/one_s7.npz",
            "a/two_s7.npz",
            "b/bad.npz",
            "b/c/one_s7.npz"
        ]
    );
    for (relative, line) in &lines {
        assert_eq!(line.command, "segment");
        assert_eq!(
            line.input_sha256,
            sha256_of(&root.join("data").join(relative)).unwrap()
        );
        if relative == "b/bad.npz" {
            assert_eq!(line.status, Status::Failed);
            assert!(line.error.as_deref().unwrap().contains("bad.npz"));
            continue;
        }
        assert_eq!(line.status, Status::Ok);
        let output = root.join("out").join(relative);
        assert_eq!(
            line.output,
            Path::new("out").join(relative).display().to_string()
        );
        assert_eq!(line.output_sha256, Some(sha256_of(&output).unwrap()));
        assert!(
            read_npz_file(&output)
                .unwrap()
                .layer("foreground")
                .is_some()
        );
    }

    // A rerun: the bad input fixed, one output corrupted, one removed, a half-written temporary
    // file beside a third.
    std::fs::remove_file(root.join("data/b/bad.npz")).unwrap();
    std::fs::copy(small_episode(), root.join("data/b/bad.npz")).unwrap();
    std::fs::write(root.join("out/a/one_s7.npz"), b"corrupt").unwrap();
    std::fs::remove_file(root.join("out/b/c/one_s7.npz")).unwrap();
    let stale = root.join("out/a/.one_s7.npz.tmp-1-0");
    std::fs::write(&stale, b"half").unwrap();
    let before = lines_by_input(&manifest);
    let rerun = umr_in(root, &["segment", "data", "--out", "out", "--jobs", "1"]);
    let log = stderr(&rerun);
    assert!(rerun.status.success(), "{log}");
    let summary = String::from_utf8_lossy(&rerun.stdout);
    assert!(
        summary.contains("3 done, 1 already done, 0 failed"),
        "{summary}"
    );
    assert!(log.contains("skipped a/two_s7.npz"), "{log}");
    // The verified output was not redone; the redone one's half-written file is gone.
    assert!(!stale.exists());
    let after = lines_by_input(&manifest);
    assert_eq!(after["a/two_s7.npz"], before["a/two_s7.npz"]);
    assert_eq!(after.len(), 4);
    for (relative, line) in &after {
        assert_eq!(line.status, Status::Ok, "{relative}");
        assert_eq!(
            line.output_sha256,
            Some(sha256_of(&root.join("out").join(relative)).unwrap())
        );
    }
    assert!(
        umr_in(root, &["segment", "data", "--out", "data/out"])
            .status
            .code()
            .is_some_and(|c| c != 0)
    );
}

#[test]
fn shards_cover_the_dataset_once_and_merge_into_the_whole_runs_manifest() {
    let temp = tempfile::tempdir().unwrap();
    let root = temp.path();
    dataset(root);
    std::fs::remove_file(root.join("data/b/bad.npz")).unwrap();
    let count = 3;
    let mut seen = Vec::new();
    for index in 0..count {
        let shard = format!("{index}/{count}");
        let run = umr_in(
            root,
            &[
                "convert",
                "data",
                "out",
                "--shard",
                &shard,
                "--max-points",
                "64",
            ],
        );
        assert!(run.status.success(), "{}", stderr(&run));
        let manifest = root.join(format!("out/manifest.shard-{index}-of-{count}.jsonl"));
        for (relative, line) in lines_by_input(&manifest) {
            assert_eq!(line.shard.as_deref(), Some(shard.as_str()));
            assert_eq!(umr_app::batch::shard::shard_of(&relative, count), index);
            seen.push(relative);
        }
    }
    seen.sort();
    assert_eq!(seen, ["a/one_s7.npz", "a/two_s7.npz", "b/c/one_s7.npz"]);
    let merged = umr_in(
        root,
        &["manifest", "merge", "out", "--out", "out/manifest.jsonl"],
    );
    assert!(merged.status.success(), "{}", stderr(&merged));
    let merged = lines_by_input(&root.join("out/manifest.jsonl"));
    assert_eq!(merged.keys().cloned().collect::<Vec<_>>(), seen);
    let episode = read_npz_file(&root.join("out/b/c/one_s7.npz")).unwrap();
    assert_eq!(episode.points_per_frame(), 64);
    // The whole dataset again, unsharded, into the same directory: every input is done and
    // verified by the shards' manifests.
    let whole = umr_in(root, &["convert", "data", "out", "--max-points", "64"]);
    assert!(whole.status.success(), "{}", stderr(&whole));
    let text = String::from_utf8_lossy(&whole.stdout);
    assert!(text.contains("0 done, 3 already done, 0 failed"), "{text}");
}

#[test]
fn augment_over_a_directory_keeps_one_folder_and_des_json_per_source() {
    let temp = tempfile::tempdir().unwrap();
    let root = temp.path();
    dataset(root);
    std::fs::remove_file(root.join("data/b/bad.npz")).unwrap();
    let segmented = umr_in(root, &["segment", "data", "--out", "seg"]);
    assert!(segmented.status.success(), "{}", stderr(&segmented));
    let run = umr_in(
        root,
        &[
            "augment", "seg", "--out", "aug", "--count", "2", "--seed", "5",
        ],
    );
    assert!(run.status.success(), "{}", stderr(&run));
    for source in ["a/one_s7", "a/two_s7", "b/c/one_s7"] {
        let dir = root.join("aug").join(source);
        let stem = Path::new(source).file_name().unwrap().to_string_lossy();
        assert!(dir.join("des.json").is_file(), "{source}");
        for i in 0..2 {
            let episode = dir.join(format!("{stem}_des_{i}.npz"));
            assert!(read_npz_file(&episode).is_ok(), "{}", episode.display());
        }
    }
    let lines = lines_by_input(&root.join("aug/manifest.jsonl"));
    assert_eq!(lines.len(), 3);
    let line = &lines["a/one_s7.npz"];
    assert_eq!(line.command, "augment");
    assert_eq!(
        line.output_sha256,
        Some(sha256_of(&root.join("aug/a/one_s7")).unwrap())
    );
    // The same options again: all done. Another --count: every source again, with 3 outputs.
    let again = umr_in(
        root,
        &[
            "augment", "seg", "--out", "aug", "--count", "2", "--seed", "5",
        ],
    );
    let text = String::from_utf8_lossy(&again.stdout);
    assert!(text.contains("0 done, 3 already done"), "{text}");
    let more = umr_in(
        root,
        &[
            "augment", "seg", "--out", "aug", "--count", "3", "--seed", "5",
        ],
    );
    let text = String::from_utf8_lossy(&more.stdout);
    assert!(
        text.contains("3 done, 0 already done"),
        "{text}{}",
        stderr(&more)
    );
    assert!(root.join("aug/b/c/one_s7/one_s7_des_2.npz").is_file());
    // Back to 2: the folder holds 2 variants again, not the earlier run's third.
    let fewer = umr_in(
        root,
        &[
            "augment", "seg", "--out", "aug", "--count", "2", "--seed", "5",
        ],
    );
    assert!(fewer.status.success(), "{}", stderr(&fewer));
    assert!(!root.join("aug/b/c/one_s7/one_s7_des_2.npz").exists());
    assert!(root.join("aug/b/c/one_s7/one_s7_des_1.npz").is_file());
    let relined = lines_by_input(&root.join("aug/manifest.jsonl"));
    assert_eq!(relined["a/one_s7.npz"].options_sha256, line.options_sha256);
}
