//! The `umr` binary end to end: JSON output of `info` and `flow`, exit codes and one-line
//! errors on bad input, `convert` (round trip, atomic, never over its input) and `render`
//! (the PNG shows the end-effector marker and the cube where they project).

// Test code: a panic is a test failure, exact float comparisons are deliberate, and one
// table-like test lists every bad input.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::float_cmp,
    clippy::too_many_lines,
    clippy::cast_possible_wrap,
    clippy::cast_sign_loss
)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use serde_json::Value;

fn umr(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_umr"))
        .args(args)
        .output()
        .expect("run umr")
}

fn sample() -> PathBuf {
    umr_app::sample::sample_path().unwrap()
}

fn json_of(output: &Output) -> Value {
    assert!(
        output.status.success(),
        "umr failed: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    serde_json::from_slice(&output.stdout).expect("stdout is JSON")
}

fn assert_one_line_error(output: &Output, needle: &str) {
    assert!(!output.status.success(), "expected failure");
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(
        stderr.trim_end().lines().count(),
        1,
        "not one line: {stderr}"
    );
    assert!(
        stderr.contains(needle),
        "`{stderr}` does not mention `{needle}`"
    );
}

/// A temporary directory of the test's own, removed when it is dropped.
fn temp_dir(name: &str) -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix(&format!("umr_cli_{name}_"))
        .tempdir()
        .unwrap()
}

#[test]
fn info_json_describes_the_bundled_sample() {
    let sample = sample();
    let info = json_of(&umr(&["info", sample.to_str().unwrap(), "--json"]));
    assert_eq!(info["frames"], 222);
    assert_eq!(info["points_per_frame"], 4096);
    assert!((info["duration_s"].as_f64().unwrap() - 11.05).abs() < 1e-9);
    assert_eq!(
        info["gripper_events"],
        serde_json::json!([{"frame": 70, "kind": "close"}, {"frame": 185, "kind": "open"}])
    );
    let path = info["ee_path_length_m"].as_f64().unwrap();
    assert!(path > 0.5 && path < 2.0, "{path}");
    for axis in 0..3 {
        assert!(
            info["bbox_min"][axis].as_f64().unwrap() < info["bbox_max"][axis].as_f64().unwrap()
        );
    }
    assert_eq!(info["layers"], serde_json::json!(["labels"]));
    // Without a file, `umr info` summarises the same sample.
    let plain = umr(&["info"]);
    assert!(plain.status.success());
    assert!(String::from_utf8_lossy(&plain.stdout).contains("points per frame  4096"));
}

#[test]
fn flow_json_has_every_key_and_consistent_values() {
    let sample = sample();
    let h = 8usize;
    let report = json_of(&umr(&[
        "flow",
        sample.to_str().unwrap(),
        "--frame",
        "215",
        "--horizon",
        "8",
        "--json",
    ]));
    assert_eq!(report["frame"], 215);
    assert_eq!(report["horizon"], 8);
    let c = &report["world_from_ee"];
    assert_eq!(c.as_array().unwrap().len(), 4);
    assert_eq!(c[3], serde_json::json!([0.0, 0.0, 0.0, 1.0]));
    for key in ["ego_trajectory", "world_flow"] {
        let list = report[key].as_array().unwrap();
        assert_eq!(list.len(), h, "{key}");
        assert!(
            list.iter()
                .all(|m| m.as_array().unwrap().len() == 4 && m[0].as_array().unwrap().len() == 4)
        );
    }
    for key in ["ego_actions", "world_actions"] {
        let list = report[key].as_array().unwrap();
        assert_eq!(list.len(), h, "{key}");
        assert!(list.iter().all(|a| a.as_array().unwrap().len() == 10));
    }
    // Frames past 221 repeat the last pose: the last actions are equal.
    assert_eq!(report["world_actions"][6], report["world_actions"][7]);
    // The world action translation is W T_{E,t+k}, i.e. flow · C applied to the origin.
    let flow0 = &report["world_flow"][0];
    let ct: Vec<f64> = (0..3).map(|r| c[r][3].as_f64().unwrap()).collect();
    for r in 0..3 {
        let moved: f64 = (0..3)
            .map(|j| flow0[r][j].as_f64().unwrap() * ct[j])
            .sum::<f64>()
            + flow0[r][3].as_f64().unwrap();
        assert!((moved - report["world_actions"][0][r].as_f64().unwrap()).abs() < 1e-9);
    }
    let residual = &report["conjugation_residual"];
    assert!(residual["translation_m"].as_f64().unwrap() < 1e-9);
    assert!(residual["rotation_rad"].as_f64().unwrap() < 1e-9);
}

#[test]
fn bad_input_exits_non_zero_with_one_line() {
    let sample = sample();
    let s = sample.to_str().unwrap();
    assert_one_line_error(
        &umr(&["flow", s, "--frame", "222", "--json"]),
        "frame 222 is out of range",
    );
    assert_one_line_error(
        &umr(&["flow", s, "--frame", "3", "--horizon", "0"]),
        "horizon",
    );
    assert_one_line_error(&umr(&["info", "/nonexistent/x.npz"]), "/nonexistent/x.npz");
    let tmp = temp_dir("bad");
    let dir = tmp.path();
    let junk = dir.join("junk.npz");
    std::fs::write(&junk, b"not a zip at all").unwrap();
    assert_one_line_error(
        &umr(&["info", junk.to_str().unwrap(), "--json"]),
        "junk.npz",
    );
}

fn read(path: &Path) -> umr_core::episode::Episode {
    umr_core::episode::read_npz_file(path).unwrap()
}

#[test]
fn convert_round_trips_and_protects_its_input() {
    let tmp = temp_dir("convert");
    let dir = tmp.path();
    let sample = sample();
    let stored = dir.join("stored.npz");
    let back = dir.join("back.npz");
    let out = umr(&[
        "convert",
        sample.to_str().unwrap(),
        stored.to_str().unwrap(),
        "--compression",
        "stored",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        umr(&["convert", stored.to_str().unwrap(), back.to_str().unwrap()])
            .status
            .success()
    );
    assert!(std::fs::metadata(&stored).unwrap().len() > std::fs::metadata(&back).unwrap().len());
    assert_eq!(read(&back), read(&sample));
    // Never over the input, and not over an existing file without --force.
    let before = std::fs::read(&stored).unwrap();
    assert_one_line_error(
        &umr(&[
            "convert",
            stored.to_str().unwrap(),
            stored.to_str().unwrap(),
            "--force",
        ]),
        "refusing to overwrite",
    );
    assert_eq!(std::fs::read(&stored).unwrap(), before);
    assert_one_line_error(
        &umr(&["convert", sample.to_str().unwrap(), back.to_str().unwrap()]),
        "--force",
    );
    // Subsampling keeps the same seeded subset in every frame, with layers reduced alike.
    let small = dir.join("small.npz");
    assert!(
        umr(&[
            "convert",
            sample.to_str().unwrap(),
            small.to_str().unwrap(),
            "--max-points",
            "100",
            "--seed",
            "3"
        ])
        .status
        .success()
    );
    let small_episode = read(&small);
    assert_eq!(small_episode.points_per_frame(), 100);
    let labels = small_episode.layer("labels").unwrap();
    assert_eq!(labels.array.shape, vec![222, 100]);
}

#[test]
fn convert_hand_flags_are_checked() {
    let tmp = temp_dir("convert_hand");
    let sample = sample();
    let out = tmp.path().join("out.npz");
    let run = |extra: &[&str]| {
        let mut args = vec!["convert", sample.to_str().unwrap(), out.to_str().unwrap()];
        args.extend_from_slice(extra);
        umr(&args)
    };
    let unknown = run(&["--hand-order", "mediapipe"]);
    assert!(!unknown.status.success());
    assert!(String::from_utf8_lossy(&unknown.stderr).contains("openpose"));
    assert_one_line_error(&run(&["--hand-open-width-m", "0"]), "--hand-open-width-m");
    assert_one_line_error(&run(&["--hand-hysteresis", "0.7"]), "--hand-hysteresis");
    // The sample is a robot episode: a joint order is refused, not ignored.
    assert_one_line_error(&run(&["--hand-order", "mano"]), "own end-effector poses");
    assert!(!out.exists());
}

#[test]
fn export_rrd_and_view_rerun_flags_are_checked() {
    let tmp = temp_dir("export_rrd");
    let sample = sample();
    let out = tmp.path().join("x.rrd");
    let (sample_arg, out_arg) = (sample.to_str().unwrap(), out.to_str().unwrap());
    assert_one_line_error(
        &umr(&["export-rrd", sample_arg, "--out", out_arg, "--horizon", "0"]),
        "--horizon",
    );
    assert_one_line_error(
        &umr(&[
            "export-rrd",
            sample_arg,
            "--out",
            out_arg,
            "--predict-every",
            "0",
        ]),
        "--predict-every",
    );
    assert!(!out.exists());
    // A checkpoint is streamed only with --rerun: clap refuses it alone.
    let alone = umr(&["view", sample_arg, "--model", "assets/policy"]);
    assert!(!alone.status.success());
    assert!(String::from_utf8_lossy(&alone.stderr).contains("--rerun"));
    // Nothing listens there: a clear error, no window, no hang.
    let refused = umr(&["view", sample_arg, "--rerun", "not a url"]);
    assert!(!refused.status.success());
    assert!(String::from_utf8_lossy(&refused.stderr).contains("rerun"));
    // A valid URL where nothing listens: an error at once, not a hang.
    assert_one_line_error(
        &umr(&[
            "view",
            sample_arg,
            "--rerun",
            "rerun+http://127.0.0.1:9/proxy",
        ]),
        "nothing listens there",
    );
    let written = umr(&["export-rrd", sample_arg, "--out", out_arg]);
    assert!(
        written.status.success(),
        "{}",
        String::from_utf8_lossy(&written.stderr)
    );
    assert!(String::from_utf8_lossy(&written.stdout).contains("222 frames"));
    assert!(std::fs::metadata(&out).unwrap().len() > 1_000_000);
}

fn decode_png(path: &Path) -> (u32, u32, Vec<u8>) {
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut rgba = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut rgba).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgba);
    (info.width, info.height, rgba)
}

#[test]
fn render_draws_the_end_effector_marker_and_the_cube_where_they_project() {
    use nalgebra::Point3;
    use umr_app::render::camera::project_to_pixel;
    use umr_app::render::offscreen::{
        CameraChoice, RenderRequest, ViewFrame, request_clip_from_world,
    };
    use umr_app::render::scene::{ColorMode, EE_MARKER_COLOR, OverlayOptions};

    let tmp = temp_dir("render");
    let dir = tmp.path();
    let sample = sample();
    let out = dir.join("frame.png");
    let frame = 30;
    let status = umr(&[
        "render",
        sample.to_str().unwrap(),
        "--frame",
        "30",
        "--size",
        "320x320",
        "--camera",
        "recording",
        "--point-size",
        "6",
        "--ghosts",
        "none",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(
        status.status.success(),
        "{}",
        String::from_utf8_lossy(&status.stderr)
    );
    let (width, height, rgba) = decode_png(&out);
    assert_eq!((width, height), (320, 320));
    let pixel = |c: f64, r: f64| {
        let i = ((r.round() as usize) * width as usize + c.round() as usize) * 4;
        [rgba[i], rgba[i + 1], rgba[i + 2]]
    };
    // Not blank: many distinct colours.
    let distinct: std::collections::HashSet<&[u8]> = rgba.chunks_exact(4).collect();
    assert!(distinct.len() > 200, "only {} colours", distinct.len());
    // The marker sits at the projected end-effector position.
    let episode = umr_core::episode::read_npz_file(&sample).unwrap();
    let request = RenderRequest {
        frame,
        horizon: 32,
        view: ViewFrame::World,
        camera: Some(CameraChoice::Recording),
        width,
        height,
        point_size_px: 6.0,
        color_mode: ColorMode::Rgb,
        layer: umr_app::render::scene::LayerColoring::default(),
        overlay: OverlayOptions {
            ghost_ks: Vec::new(),
            ..OverlayOptions::default()
        },
    };
    let clip_from_world = request_clip_from_world(&episode, &request);
    let ee = episode.world_from_ee()[frame] * Point3::origin();
    let (c, r) = project_to_pixel(&clip_from_world, &ee, width, height).unwrap();
    assert_eq!(
        pixel(c, r),
        [EE_MARKER_COLOR[0], EE_MARKER_COLOR[1], EE_MARKER_COLOR[2]],
        "at ({c:.1}, {r:.1})"
    );
    // The cube (label 1) is drawn in its recorded colours where it projects.
    let labels = episode.layer("labels").unwrap();
    let n = episode.points_per_frame();
    let cube: Vec<usize> = (0..n)
        .filter(|&i| labels.array.data.get_f64(frame * n + i) == Some(1.0))
        .collect();
    let colors = episode.frame_colors(frame).unwrap();
    let mean =
        |ch: usize| cube.iter().map(|&i| f64::from(colors[i][ch])).sum::<f64>() / cube.len() as f64;
    let cube_rgb = [mean(0), mean(1), mean(2)];
    let points = episode.frame_points(frame);
    let mut hits = 0;
    for &i in &cube {
        let p = Point3::new(
            f64::from(points[i][0]),
            f64::from(points[i][1]),
            f64::from(points[i][2]),
        );
        let (c, r) = project_to_pixel(&clip_from_world, &p, width, height).unwrap();
        let got = pixel(c, r);
        let distance: f64 = (0..3)
            .map(|ch| (f64::from(got[ch]) - cube_rgb[ch]).abs())
            .sum();
        if distance < 90.0 {
            hits += 1;
        }
    }
    assert!(
        hits * 2 > cube.len(),
        "only {hits} of {} cube points show cube colours {cube_rgb:?}",
        cube.len()
    );
}

#[test]
fn render_rejects_bad_requests_with_one_line() {
    let sample = sample();
    let s = sample.to_str().unwrap();
    let tmp = temp_dir("render_bad");
    let never = tmp.path().join("never.png");
    let never = never.to_str().unwrap();
    assert_one_line_error(
        &umr(&["render", s, "--frame", "999", "--out", never]),
        "frame 999 is out of range",
    );
    assert_one_line_error(
        &umr(&[
            "render", s, "--frame", "1", "--size", "0x10", "--out", never,
        ]),
        "--size",
    );
    assert!(!Path::new(never).exists());
}

#[test]
fn ego_view_keeps_the_end_effector_in_place_while_the_world_moves() {
    let tmp = temp_dir("ego");
    let dir = tmp.path();
    let sample = sample();
    let mut images = Vec::new();
    for frame in ["40", "120"] {
        let out = dir.join(format!("ego_{frame}.png"));
        let status = umr(&[
            "render",
            sample.to_str().unwrap(),
            "--frame",
            frame,
            "--view",
            "ego",
            "--size",
            "200x150",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(
            status.status.success(),
            "{}",
            String::from_utf8_lossy(&status.stderr)
        );
        images.push(decode_png(&out));
    }
    // The ego camera is fixed in E_t, so the end-effector projects to the same pixel in both.
    let episode = umr_core::episode::read_npz_file(&sample).unwrap();
    let clip = umr_app::render::camera::ego_clip_from_world(&episode.world_from_ee()[40], 200, 150);
    let ee = episode.world_from_ee()[40] * nalgebra::Point3::origin();
    let (c, r) = umr_app::render::camera::project_to_pixel(&clip, &ee, 200, 150).unwrap();
    for (width, _, rgba) in &images {
        let i = ((r.round() as usize) * *width as usize + c.round() as usize) * 4;
        assert_eq!(
            &rgba[i..i + 3],
            &umr_app::render::scene::EE_MARKER_COLOR[..3]
        );
    }
    // ... while the rest of the picture changes.
    let differing = images[0]
        .2
        .chunks_exact(4)
        .zip(images[1].2.chunks_exact(4))
        .filter(|(a, b)| a != b)
        .count();
    assert!(differing > 1000, "only {differing} pixels differ");
}

#[test]
fn segment_writes_the_layers_scores_and_protects_its_input() {
    let tmp = temp_dir("segment");
    let dir = tmp.path();
    let subset = dir.join("subset.npz");
    // A smaller copy keeps the test quick: 1024 points per frame, labels kept.
    let output = umr(&[
        "convert",
        sample().to_str().unwrap(),
        subset.to_str().unwrap(),
        "--max-points",
        "1024",
        "--force",
    ]);
    assert!(output.status.success(), "{output:?}");
    let out = dir.join("segmented.npz");
    let s = subset.to_str().unwrap();
    let output = umr(&[
        "segment",
        s,
        "--out",
        out.to_str().unwrap(),
        "--eval",
        s,
        "--json",
        "--force",
    ]);
    assert!(output.status.success(), "{output:?}");
    let json = json_of(&output);
    let pooled = &json["scores"]["phases"][0];
    assert_eq!(pooled["phase"], "pooled");
    assert!(pooled["object_recall"].as_f64().unwrap() > 0.5, "{json}");
    assert!(pooled["background_fpr"].as_f64().unwrap() < 0.05, "{json}");
    let posed = json["comotion_queries"].as_u64().unwrap();
    let answers = &json["comotion_answers"];
    let answered: u64 = ["exact", "bounded", "not_needed"]
        .iter()
        .map(|k| answers[k].as_u64().unwrap())
        .sum();
    assert!(posed > 0 && answered == posed, "{json}");
    assert!(answers["exact"].as_u64().unwrap() < posed, "{json}");
    // --every-question asks each one exactly and writes the same layers.
    let every = dir.join("every.npz");
    let output = umr(&[
        "segment",
        s,
        "--out",
        every.to_str().unwrap(),
        "--json",
        "--every-question",
    ]);
    assert!(output.status.success(), "{output:?}");
    let every_json = json_of(&output);
    assert_eq!(every_json["comotion_answers"]["bounded"], 0, "{every_json}");
    let segmented = read(&out);
    let every = read(&every);
    for layer in ["foreground", "comotion_g"] {
        assert_eq!(segmented.layer(layer), every.layer(layer), "{layer}");
    }
    for layer in [
        "foreground",
        "cue_mov",
        "cue_app",
        "cue_con",
        "cue_sweep",
        "comotion_g",
    ] {
        let layer = segmented
            .layer(layer)
            .unwrap_or_else(|| panic!("no {layer}"));
        assert_eq!(layer.array.shape, vec![222, 1024]);
    }
    // Source layers, poses and points carry over unchanged.
    let source = read(&subset);
    assert_eq!(segmented.points(), source.points());
    assert!(segmented.layer("labels").is_some());
    // Never over the input, and not over an existing output without --force.
    let before = std::fs::read(&subset).unwrap();
    let output = umr(&["segment", s, "--out", s]);
    assert!(!output.status.success());
    assert_eq!(std::fs::read(&subset).unwrap(), before);
    assert_one_line_error(
        &umr(&["segment", s, "--out", out.to_str().unwrap()]),
        "exists",
    );
    // Ground truth of the wrong shape is named.
    assert_one_line_error(
        &umr(&["segment", s, "--eval", sample().to_str().unwrap()]),
        "shape",
    );
}

#[test]
fn augment_writes_episodes_and_des_json_and_protects_its_input() {
    let tmp = temp_dir("augment");
    let dir = tmp.path();
    let subset = dir.join("subset.npz");
    // A copy of the sample (4096 points, with labels), so the source is the test's own.
    std::fs::copy(sample(), &subset).unwrap();
    let s = subset.to_str().unwrap();
    let out = dir.join("des");
    let o = out.to_str().unwrap();
    let before = std::fs::read(&subset).unwrap();
    let output = umr(&["augment", s, "--count", "3", "--seed", "7", "--out", o]);
    assert!(output.status.success(), "{output:?}");
    let json: Value =
        serde_json::from_slice(&std::fs::read(out.join("des.json")).unwrap()).unwrap();
    assert_eq!(json["source"], s);
    let episodes = json["episodes"].as_array().unwrap();
    assert_eq!(episodes.len(), 3);
    let source = read(&subset);
    for (i, entry) in episodes.iter().enumerate() {
        assert_eq!(entry["file"], format!("subset_des_{i}.npz"));
        assert_eq!(entry["seed"], 7 + i as u64);
        let objects = entry["objects"].as_array().unwrap();
        assert!(!objects.is_empty(), "{entry}");
        // The lift scene's one object is the carried cube, and sampling perturbs it.
        assert_eq!(objects[0]["role"], "carried", "{entry}");
        assert_eq!(objects[0]["perturbed"], true, "{entry}");
        let m = &objects[0]["perturbation"];
        assert_eq!(m.as_array().unwrap().len(), 4);
        assert_eq!(m[3], serde_json::json!([0.0, 0.0, 0.0, 1.0]));
        let kinds: Vec<&str> = entry["stages"]
            .as_array()
            .unwrap()
            .iter()
            .map(|s| s["kind"].as_str().unwrap())
            .collect();
        assert!(
            kinds.contains(&"grasp") && kinds.contains(&"place"),
            "{kinds:?}"
        );
        assert!(entry["rejections"].is_object());
        let edited = read(&out.join(format!("subset_des_{i}.npz")));
        assert_eq!(edited.frames(), source.frames());
        assert_eq!(edited.gripper(), source.gripper());
        assert_ne!(edited.points(), source.points());
    }
    assert_eq!(std::fs::read(&subset).unwrap(), before);
    // The same seed writes the same files; existing outputs need --force.
    let first = std::fs::read(out.join("subset_des_1.npz")).unwrap();
    assert_one_line_error(
        &umr(&["augment", s, "--count", "3", "--seed", "7", "--out", o]),
        "exists",
    );
    let output = umr(&[
        "augment", s, "--count", "3", "--seed", "7", "--out", o, "--force",
    ]);
    assert!(output.status.success(), "{output:?}");
    assert_eq!(std::fs::read(out.join("subset_des_1.npz")).unwrap(), first);
    assert_one_line_error(
        &umr(&["augment", s, "--out", o, "--yaw-rad=-1", "--force"]),
        "--yaw-rad",
    );
}

#[test]
fn augment_interrupted_by_ctrl_c_leaves_only_complete_files() {
    let tmp = temp_dir("augment_interrupt");
    let dir = tmp.path();
    let source = dir.join("source.npz");
    std::fs::copy(sample(), &source).unwrap();
    let out = dir.join("des");
    let mut child = Command::new(env!("CARGO_BIN_EXE_umr"))
        .args([
            "augment",
            source.to_str().unwrap(),
            "--count",
            "200",
            "--out",
        ])
        .arg(&out)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    // Wait for the first episode, then interrupt.
    let started = std::time::Instant::now();
    while !out.join("source_des_0.npz").exists() {
        assert!(started.elapsed().as_secs() < 120, "no episode written");
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    let status = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    let exit = child.wait().unwrap();
    let json: Value =
        serde_json::from_slice(&std::fs::read(out.join("des.json")).unwrap()).unwrap();
    let listed: Vec<String> = json["episodes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e["file"].as_str().unwrap().to_string())
        .collect();
    let mut on_disk: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|name| name != "des.json")
        .collect();
    on_disk.sort();
    let mut expected = listed.clone();
    expected.sort();
    // No temporary file left, every file complete and listed, and it stopped early.
    assert_eq!(on_disk, expected, "exit {exit:?}");
    assert!(listed.len() < 200, "not interrupted");
    for name in &listed {
        read(&out.join(name));
    }
}

#[test]
fn augment_runs_the_teacher_when_the_file_has_no_foreground_or_labels() {
    let tmp = temp_dir("augment_teacher");
    let dir = tmp.path();
    // The sample without its labels layer, at 2048 points per frame to keep the teacher quick.
    let sample = read(&sample());
    let indices: Vec<usize> = (0..sample.points_per_frame()).step_by(2).collect();
    let mut parts = sample.select_points(&indices).unwrap().into_parts();
    parts.layers.clear();
    let bare = umr_core::episode::Episode::new(parts).unwrap();
    let source = dir.join("bare.npz");
    umr_core::episode::write_npz_file(&source, &bare, umr_core::episode::Compression::Stored)
        .unwrap();
    let out = dir.join("des");
    let output = umr(&[
        "augment",
        source.to_str().unwrap(),
        "--count",
        "2",
        "--out",
        out.to_str().unwrap(),
        "--compression",
        "stored",
    ]);
    assert!(output.status.success(), "{output:?}");
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(stdout.contains("ran the segmentation teacher"), "{stdout}");
    assert!(stdout.contains("1 object(s)"), "{stdout}");
    let edited = read(&out.join("bare_des_0.npz"));
    assert!(edited.layer("foreground").is_some());
    assert_ne!(edited.points(), bare.points());
    // The source is left as it was: no layer added to it.
    assert!(read(&source).layer("foreground").is_none());
}

#[test]
fn convert_reduces_the_ground_truth_with_the_same_points() {
    let tmp = temp_dir("convert_truth");
    let sample = sample();
    let truth = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/data/sample_lift.truth.npz");
    let out = tmp.path().join("small.npz");
    let output = umr(&[
        "convert",
        sample.to_str().unwrap(),
        out.to_str().unwrap(),
        "--max-points",
        "500",
        "--seed",
        "2",
        "--truth",
        truth.to_str().unwrap(),
    ]);
    assert!(output.status.success(), "{output:?}");
    let small = read(&out);
    let reduced_truth = umr_core::episode::truth::Truth::read_file(
        &tmp.path().join("small.truth.npz"),
        small.frames(),
        small.points_per_frame(),
    )
    .unwrap();
    // The sample carries its truth labels as a layer: the episode's subset and the truth's
    // subset, reduced on separate paths, are the same points.
    assert_eq!(small.labels().unwrap(), reduced_truth.labels);
    let full_truth =
        umr_core::episode::truth::Truth::read_file(&truth, small.frames(), 4096).unwrap();
    assert_eq!(reduced_truth.obj_pose, full_truth.obj_pose);
    // A truth that does not fit the episode is an error naming it, and nothing is written.
    let other = tmp.path().join("other.npz");
    assert_one_line_error(
        &umr(&[
            "convert",
            out.to_str().unwrap(),
            other.to_str().unwrap(),
            "--truth",
            truth.to_str().unwrap(),
        ]),
        "sample_lift.truth.npz",
    );
    assert!(!other.exists());
}

#[test]
fn infer_rejects_bad_requests_and_a_trace_over_its_input_with_one_line() {
    let sample = sample();
    let s = sample.to_str().unwrap();
    let policy = sample.parent().unwrap().join("policy");
    let p = policy.to_str().unwrap();
    assert_one_line_error(
        &umr(&["infer", p, s, "--frame", "3", "--repeat", "0"]),
        "--repeat must be at least 1",
    );
    assert_one_line_error(
        &umr(&[
            "infer",
            p,
            s,
            "--frame",
            "3",
            "--trace",
            "never-written.npz",
            "--trace-step",
            "10",
        ]),
        "--trace-step must be below the 10 Euler steps",
    );
    assert_one_line_error(
        &umr(&["infer", p, s, "--frame", "3", "--trace", s]),
        "sample_lift.npz",
    );
    assert_one_line_error(&umr(&["infer", p, s, "--frame", "222"]), "--frame 222");
    // A trace is written and holds the raw inputs and candle's outputs.
    let tmp = temp_dir("trace");
    let trace = tmp.path().join("trace.npz");
    let output = umr(&[
        "infer",
        p,
        s,
        "--frame",
        "30",
        "--trace",
        trace.to_str().unwrap(),
        "--json",
    ]);
    assert!(output.status.success(), "{output:?}");
    let names: Vec<String> = umr_core::episode::npz::read_npz_arrays_file(&trace)
        .unwrap()
        .into_iter()
        .map(|(name, _)| name)
        .collect();
    for name in [
        "points_world",
        "fine_neighbours",
        "x_ego",
        "tau",
        "velocity_ego",
        "prior_seg_logits",
    ] {
        assert!(names.iter().any(|n| n == name), "{name} in {names:?}");
    }
}

#[test]
fn robot_replay_drive_and_validate_refuse_bad_settings_and_unreachable_robots_with_one_line() {
    assert_one_line_error(
        &umr(&["robot", "--listen", "0.0.0.0:0"]),
        "refusing to start without --token",
    );
    assert_one_line_error(
        &umr(&["robot", "--listen", "127.0.0.1:0", "--max-speed-m-s", "3"]),
        "--max-speed-m-s must be in (0, 1.7] m/s (Franka Panda), not 3",
    );
    assert_one_line_error(
        &umr(&[
            "robot",
            "--listen",
            "127.0.0.1:0",
            "--workspace-m",
            "0,0,0,1,1",
        ]),
        "--workspace-m \"0,0,0,1,1\": give six finite numbers",
    );
    let sample = sample();
    let sample = sample.to_str().unwrap();
    assert_one_line_error(
        &umr(&[
            "replay",
            sample,
            "--to",
            "ws://127.0.0.1:1",
            "--timeout-s",
            "3",
        ]),
        "ws://127.0.0.1:1",
    );
    assert_one_line_error(
        &umr(&[
            "replay",
            "/nonexistent/demo.npz",
            "--to",
            "ws://127.0.0.1:1",
        ]),
        "/nonexistent/demo.npz",
    );
    assert_one_line_error(
        &umr(&["replay", sample, "--time-scale", "0"]),
        "--time-scale must be in 0.1..=100, not 0",
    );
    let model = concat!(env!("CARGO_MANIFEST_DIR"), "/../assets/policy");
    assert_one_line_error(
        &umr(&[
            "drive",
            model,
            "--robot",
            "ws://127.0.0.1:1",
            "--execute",
            "40",
        ]),
        "--execute must be in 1..=32 (the chunk's length), not 40",
    );
    assert_one_line_error(
        &umr(&["drive", "/nonexistent/model", "--robot", "ws://127.0.0.1:1"]),
        "/nonexistent/model",
    );
    assert_one_line_error(
        &umr(&[
            "drive",
            model,
            "--robot",
            "ws://127.0.0.1:1",
            "--timeout-s",
            "2",
        ]),
        "ws://127.0.0.1:1",
    );
    assert_one_line_error(
        &umr(&["robot", "--use-sim-time", "--listen", "127.0.0.1:0"]),
        "--use-sim-time needs --no-sim",
    );
    let out = temp_dir("validate");
    let out = out.path().to_str().unwrap();
    // The sample's name carries no recorder's seed.
    assert_one_line_error(
        &umr(&[
            "augment",
            sample,
            "--out",
            out,
            "--validate",
            "ws://127.0.0.1:1",
        ]),
        "--validate needs --source-seed",
    );
    // Nothing listens there: the run stops before any variant is written.
    assert_one_line_error(
        &umr(&[
            "augment",
            sample,
            "--out",
            out,
            "--validate",
            "ws://127.0.0.1:1",
            "--source-seed",
            "3",
            "--timeout-s",
            "2",
        ]),
        "ws://127.0.0.1:1",
    );
    assert!(!Path::new(out).join("des.json").exists());
    let no_validate = umr(&["augment", sample, "--out", out, "--source-seed", "3"]);
    assert!(!no_validate.status.success());
    assert!(
        String::from_utf8_lossy(&no_validate.stderr).contains("--validate"),
        "--source-seed needs --validate"
    );
}

#[test]
fn robot_serves_until_ctrl_c_and_reports_what_it_did() {
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = listener.local_addr().unwrap().port();
    drop(listener);
    let address = format!("127.0.0.1:{port}");
    let child = Command::new(env!("CARGO_BIN_EXE_umr"))
        .args(["robot", "--listen", &address])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let url = format!("ws://{address}");
    let started = std::time::Instant::now();
    let preview = loop {
        let out = umr(&[
            "replay",
            sample().to_str().unwrap(),
            "--to",
            &url,
            "--json",
            "--time-scale",
            "2",
        ]);
        if out.status.success() {
            break json_of(&out);
        }
        assert!(
            started.elapsed() < std::time::Duration::from_secs(20),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        std::thread::sleep(std::time::Duration::from_millis(100));
    };
    assert_eq!(
        (preview["verdict"].as_str(), preview["executed"].as_bool()),
        (Some("ok"), Some(false))
    );
    let status = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("umr robot: stopped;") && stdout.contains("0 commands admitted"),
        "{stdout}"
    );
    assert!(String::from_utf8_lossy(&out.stderr).contains(&format!("listening on {url}")));
}
