//! `umr export-rrd` against Rerun itself: the recording is read back by the `rerun` CLI that
//! the test venv's `rerun-sdk` ships (`rerun rrd verify`, `rerun rrd print -v` for the entities
//! and their row counts, `-vvv` for the logged values), and every entity, row count and a pose
//! match the episode; `umr view --rerun URL` streams the same to a running Rerun (the CLI as a
//! server saving what it receives). The CLI needs the venv (`scripts/python-env.sh`), so that test is ignored
//! by a plain `cargo test`; `scripts/check.sh` runs it with `--ignored`. The export's errors
//! need nothing and always run.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::collections::BTreeMap;
use std::os::unix::process::CommandExt as _;
use std::path::{Path, PathBuf};
use std::process::Command;

use umr_app::cli::log_options;
use umr_app::commands::export_rrd::{ExportRrdOptions, run};
use umr_core::episode::foreground::flow_points;
use umr_core::episode::{Episode, read_npz_file};
use umr_core::geometry::attachment_residual::attachment_residuals;

fn rerun_cli() -> PathBuf {
    let python = umr_tests::venv_python();
    let cli = python.with_file_name("rerun");
    assert!(
        cli.is_file(),
        "{} not found (rerun-sdk in the test venv)",
        cli.display()
    );
    cli
}

fn rerun(args: &[&str], file: &Path) -> String {
    let output = Command::new(rerun_cli())
        .args(args)
        .arg(file)
        .env("RERUN_ANALYTICS", "0")
        .output()
        .expect("run rerun");
    assert!(
        output.status.success(),
        "rerun {args:?}: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    String::from_utf8_lossy(&output.stdout).into_owned()
}

fn options(input: PathBuf, output: PathBuf) -> ExportRrdOptions {
    ExportRrdOptions {
        input,
        output,
        variants: Vec::new(),
        model: None,
        predict_every: 74,
        seed: 0,
        log: log_options(32),
        force: false,
    }
}

/// `rerun ARGS FILE`'s standard output, or `None` when it fails (a file still being written).
fn try_rerun(args: &[&str], file: &Path) -> Option<String> {
    let output = Command::new(rerun_cli())
        .args(args)
        .arg(file)
        .env("RERUN_ANALYTICS", "0")
        .output()
        .ok()?;
    output
        .status
        .success()
        .then(|| String::from_utf8_lossy(&output.stdout).into_owned())
}

/// Rows per (entity path, archetype) from `rerun rrd print -v`'s chunk lines, e.g.
/// `Chunk(chunk_…) with 61 rows (1.9 MiB) - /world/cloud - data columns: [/world/cloud@Points3D:colors …]`.
fn rows_by_entity(summary: &str) -> BTreeMap<(String, String), usize> {
    let mut rows = BTreeMap::new();
    for line in summary.lines().filter(|l| l.starts_with("Chunk(")) {
        let count: usize = line
            .split(" with ")
            .nth(1)
            .and_then(|rest| rest.split(' ').next())
            .and_then(|n| n.parse().ok())
            .unwrap_or_else(|| panic!("no row count in {line}"));
        let path = line.split(" - ").nth(1).unwrap().trim().to_owned();
        let archetype = line
            .split('@')
            .nth(1)
            .and_then(|rest| rest.split(':').next())
            .unwrap_or("")
            .to_owned();
        *rows.entry((path, archetype)).or_insert(0) += count;
    }
    rows
}

/// The rows logged to `path` with `archetype`; 0 when none.
fn rows_of(rows: &BTreeMap<(String, String), usize>, path: &str, archetype: &str) -> usize {
    rows.get(&(path.to_owned(), archetype.to_owned()))
        .copied()
        .unwrap_or(0)
}

/// The cells of each data row of the `-vvv` table of `entity`'s chunk holding `column`.
fn table_rows(dump: &str, entity: &str, column: &str) -> (Vec<String>, Vec<Vec<String>>) {
    let cells = |line: &str| -> Vec<String> {
        line.trim_matches(|c: char| c == '│' || c.is_whitespace())
            .split('┆')
            .map(|c| c.trim().to_owned())
            .collect()
    };
    let marker = format!("entity_path: {entity} ");
    let mut header = Vec::new();
    let mut kept = Vec::new();
    let mut rows = Vec::new();
    let mut inside = false;
    for line in dump.lines() {
        if line.contains("METADATA:") {
            inside = false;
        }
        if line.contains(&marker) {
            inside = true;
            header.clear();
        }
        if !inside {
            continue;
        }
        let c = cells(line);
        if c.first().is_some_and(|x| x == "RowId") {
            header = c;
        } else if c.first().is_some_and(|x| x.starts_with("row_"))
            && header.iter().any(|h| h == column)
        {
            kept.clone_from(&header);
            rows.push(c);
        }
    }
    (kept, rows)
}

fn numbers(cell: &str) -> Vec<f64> {
    cell.split(|c: char| !(c.is_ascii_digit() || c == '.' || c == '-' || c == 'e'))
        .filter(|s| !s.is_empty())
        .map(|s| s.parse().unwrap())
        .collect()
}

fn foreground_frames(episode: &Episode) -> usize {
    (0..episode.frames())
        .filter(|&t| !flow_points(episode, t, 0.1).is_empty())
        .count()
}

#[test]
#[ignore = "needs the test venv's rerun CLI (scripts/python-env.sh); scripts/check.sh runs it"]
fn an_exported_recording_reads_back_in_rerun_with_the_episodes_entities_rows_and_poses() {
    let dir = tempfile::tempdir().unwrap();
    let sample = umr_tests::sample_path();
    let variant = umr_tests::test_data_path("lift_s0_e01.npz");
    let out = dir.path().join("sample.rrd");
    let report = run(&ExportRrdOptions {
        variants: vec![variant.clone()],
        model: Some(umr_tests::workspace_dir().join("assets").join("policy")),
        ..options(sample.clone(), out.clone())
    })
    .unwrap();
    assert!(report.contains("3 policy predictions"), "{report}");
    let episode = read_npz_file(&sample).unwrap();
    let variant_episode = read_npz_file(&variant).unwrap();
    let frames = episode.frames();
    rerun(&["rrd", "verify"], &out);
    let rows = rows_by_entity(&rerun(&["rrd", "print", "-v"], &out));
    let row = |path: &str, archetype: &str| rows_of(&rows, path, archetype);
    assert_eq!(row("/world/cloud", "Points3D"), frames, "{rows:?}");
    assert_eq!(row("/world/ee", "Transform3D"), frames);
    assert_eq!(row("/world/ee", "TransformAxes3D"), 1);
    assert_eq!(row("/world/ee_path", "LineStrips3D"), 1);
    assert_eq!(row("/world/chunk/ego_trajectory", "LineStrips3D"), frames);
    assert_eq!(row("/world/chunk/ego_axes", "Arrows3D"), frames);
    let with_foreground = foreground_frames(&episode);
    assert!(with_foreground > 0);
    assert_eq!(row("/world/foreground", "Points3D"), frames);
    assert_eq!(
        row("/world/chunk/world_flow", "LineStrips3D"),
        with_foreground
    );
    assert_eq!(row("/scalars/gripper", "Scalars"), frames);
    assert_eq!(row("/scalars/conjugation_residual_mm", "Scalars"), frames);
    let attachment = attachment_residuals(&episode, 32, &|t| flow_points(&episode, t, 0.1));
    assert_eq!(
        row("/scalars/attachment_residual_mm", "Scalars"),
        attachment.iter().flatten().count()
    );
    assert_eq!(
        row("/variants/lift_s0_e01/world/cloud", "Points3D"),
        variant_episode.frames()
    );
    assert_eq!(
        row("/variants/lift_s0_e01/world/ee", "Transform3D"),
        variant_episode.frames()
    );
    // A variant is its cloud and pose, without overlays.
    assert_eq!(
        row(
            "/variants/lift_s0_e01/world/chunk/ego_trajectory",
            "LineStrips3D"
        ),
        0
    );
    assert_eq!(row("/policy/ego_prediction", "LineStrips3D"), 3);
    assert_eq!(row("/policy/world_prediction", "LineStrips3D"), 3);
    // The end-effector pose Rerun holds at frame 100 is the episode's.
    let dump = rerun(&["rrd", "print", "-vvv"], &out);
    let (header, table) = table_rows(&dump, "/world/ee", "Transform3D:translation");
    assert_eq!(table.len(), frames, "{header:?}");
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    let (frame_col, t_col, q_col) = (
        col("frame"),
        col("Transform3D:translation"),
        col("Transform3D:quaternion"),
    );
    let at_100 = table
        .iter()
        .find(|r| r[frame_col] == "100")
        .expect("frame 100 logged");
    let pose = episode.world_from_ee()[100];
    let translation = numbers(&at_100[t_col]);
    for (got, want) in translation.iter().zip(pose.translation.vector.iter()) {
        assert!((got - want).abs() < 1e-6, "{translation:?} vs {pose:?}");
    }
    let q = numbers(&at_100[q_col]);
    let w = pose.rotation.coords;
    let dot: f64 = q.iter().zip(w.iter()).map(|(a, b)| a * b).sum();
    assert!(dot.abs() > 1.0 - 1e-6, "{q:?} vs {w:?}");
}

#[test]
#[ignore = "needs the test venv's rerun CLI (scripts/python-env.sh); scripts/check.sh runs it"]
fn view_rerun_streams_the_episode_and_live_predictions_to_a_running_rerun() {
    let dir = tempfile::tempdir().unwrap();
    let saved = dir.path().join("live.rrd");
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    // A Rerun server with no window that writes what it receives to a file, in a process
    // group of its own: the venv's `rerun` is a Python wrapper around the real executable,
    // and both must stop.
    let mut server = Command::new(rerun_cli())
        .args(["--port", &port.to_string(), "--save"])
        .arg(&saved)
        .env("RERUN_ANALYTICS", "0")
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .process_group(0)
        .spawn()
        .unwrap();
    let group = format!("-{}", server.id());
    let deadline = std::time::Instant::now() + std::time::Duration::from_mins(1);
    while std::net::TcpStream::connect(("127.0.0.1", port)).is_err() {
        assert!(std::time::Instant::now() < deadline, "rerun did not listen");
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    let sample = umr_tests::sample_path();
    let report =
        umr_app::commands::rerun_stream::stream(&umr_app::commands::rerun_stream::StreamOptions {
            input: sample.clone(),
            target: umr_app::commands::rerun_stream::RerunTarget::Connect(format!(
                "rerun+http://127.0.0.1:{port}/proxy"
            )),
            model: Some(umr_tests::workspace_dir().join("assets").join("policy")),
            predict_every: 74,
            log: log_options(32),
        })
        .unwrap();
    assert!(report.contains("3 policy predictions"), "{report}");
    // The client has sent everything; the server writes it to the file on its own time.
    // Wait (bounded) until the file holds the last prediction before stopping the server,
    // so that the test does not race the server's writer.
    let frames = read_npz_file(&sample).unwrap().frames();
    let deadline = std::time::Instant::now() + std::time::Duration::from_mins(1);
    while std::time::Instant::now() < deadline {
        let written = try_rerun(&["rrd", "print", "-v"], &saved).is_some_and(|summary| {
            let rows = rows_by_entity(&summary);
            rows_of(&rows, "/policy/ego_prediction", "LineStrips3D") == 3
                && rows_of(&rows, "/world/cloud", "Points3D") == frames
        });
        if written {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(200));
    }
    // Stop the server (it writes what it receives as it comes, and ignores SIGINT without a
    // terminal); a server that outlives 30 s is killed and the test fails.
    let signal = |name: &str| {
        Command::new("kill")
            .args([name, "--", &group])
            .status()
            .unwrap()
    };
    assert!(signal("-TERM").success());
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(30);
    while server.try_wait().unwrap().is_none() {
        if std::time::Instant::now() > deadline {
            signal("-KILL");
            panic!("the rerun server did not stop on SIGTERM");
        }
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    let rows = rows_by_entity(&rerun(&["rrd", "print", "-v"], &saved));
    let row = |path: &str, archetype: &str| rows_of(&rows, path, archetype);
    assert_eq!(row("/world/cloud", "Points3D"), frames, "{rows:?}");
    assert_eq!(row("/world/ee", "Transform3D"), frames);
    assert_eq!(row("/policy/ego_prediction", "LineStrips3D"), 3);
}

#[test]
fn export_errors_name_the_file_and_never_write_over_an_input() {
    let dir = tempfile::tempdir().unwrap();
    let sample = umr_tests::sample_path();
    let out = dir.path().join("x.rrd");
    std::fs::write(&out, b"keep").unwrap();
    let message = run(&options(sample.clone(), out.clone()))
        .unwrap_err()
        .to_string();
    assert!(message.contains("--force"), "{message}");
    assert_eq!(std::fs::read(&out).unwrap(), b"keep");
    let message = run(&ExportRrdOptions {
        force: true,
        ..options(sample.clone(), sample.clone())
    })
    .unwrap_err()
    .to_string();
    assert!(message.contains("refusing to overwrite"), "{message}");
    let bad = dir.path().join("bad.npz");
    std::fs::write(&bad, b"not a zip").unwrap();
    let message = run(&ExportRrdOptions {
        variants: vec![bad],
        force: true,
        ..options(sample.clone(), out.clone())
    })
    .unwrap_err()
    .to_string();
    assert!(message.contains("bad.npz"), "{message}");
    assert_eq!(std::fs::read(&out).unwrap(), b"keep");
    let message = run(&ExportRrdOptions {
        model: Some(dir.path().join("no_model")),
        force: true,
        ..options(sample, out.clone())
    })
    .unwrap_err()
    .to_string();
    assert!(message.contains("no_model"), "{message}");
    assert_eq!(std::fs::read(&out).unwrap(), b"keep");
}
