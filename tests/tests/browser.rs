//! The browser build in a real headless Chromium: the site that `web/build.sh` made is served
//! on 127.0.0.1 and driven through chromedriver. The page loads the bundled sample, the canvas
//! shows the cloud, the step key advances the frame, a corrupted file shows the error panel and
//! the open episode stays, the segmentation teacher runs in the page's Web Worker (Cancel stops
//! it; the page keeps responding meanwhile; its time is printed next to the native
//! single-thread teacher's), the bundled policy checkpoint is fetched only when asked for and
//! predicts a chunk in the page as natively (its latency printed beside the native one), and a
//! Rust panic is reported on the page.
//!
//! Needs the site built with the test hooks (`web/build.sh --test-hooks`; `$UMR_WEB_DIST`, else
//! `<workspace>/dist`) and `chromium` and `chromedriver` on `PATH` (or `$UMR_CHROMIUM`,
//! `$UMR_CHROMEDRIVER`), so it is ignored by a plain `cargo test`; `scripts/check.sh` builds
//! the site and runs it with `--ignored`.

// A test: a failed step is a failed test, so panicking with a message is the intent; pixel
// rectangles are non-negative CSS pixels; the one scenario reads best as one function.
#![allow(clippy::expect_used, clippy::cast_sign_loss, clippy::too_many_lines)]

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use serde_json::Value;
use umr_tests::static_server::StaticServer;
use umr_tests::webdriver::WebDriver;

const CHROMIUM_FLAGS: &[&str] = &[
    "--headless=new",
    "--no-sandbox",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--no-first-run",
    "--window-size=1280,800",
];

/// `WebDriver`'s code for the Right arrow key.
const ARROW_RIGHT: &str = "\u{E014}";

fn site_dir() -> PathBuf {
    let dir = std::env::var_os("UMR_WEB_DIST").map_or_else(
        || {
            Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("..")
                .join("dist")
        },
        PathBuf::from,
    );
    for file in [
        "index.html",
        "umr_web.js",
        "umr_worker.js",
        "umr_web_bg.wasm",
        "sample_lift.npz",
    ] {
        assert!(
            dir.join(file).is_file(),
            "{} is missing: build the site first with web/build.sh (or set UMR_WEB_DIST)",
            dir.join(file).display()
        );
    }
    dir
}

/// A program: `$variable` when set, else the first of `names` found on `PATH`.
fn program(variable: &str, names: &[&str]) -> PathBuf {
    if let Some(path) = std::env::var_os(variable) {
        return PathBuf::from(path);
    }
    let path = std::env::var_os("PATH").unwrap_or_default();
    std::env::split_paths(&path)
        .flat_map(|dir| names.iter().map(move |name| dir.join(name)))
        .find(|p| p.is_file())
        .unwrap_or_else(|| {
            panic!(
                "none of {names:?} is on PATH (set {variable}, or apt-get install chromium \
                 chromium-driver)"
            )
        })
}

fn state(driver: &WebDriver) -> Value {
    match driver.execute("return window.umr ? window.umr.state() : null;", &[]) {
        Ok(value) => value,
        Err(error) => {
            eprintln!("page state: {error}");
            Value::Null
        }
    }
}

/// Poll the page state until `done` holds; fail with the last state and the console.
fn wait_for(
    driver: &WebDriver,
    what: &str,
    timeout: Duration,
    done: impl Fn(&Value) -> bool,
) -> Value {
    let started = Instant::now();
    loop {
        let now = state(driver);
        if done(&now) {
            return now;
        }
        let start_error = driver
            .execute("return document.body.dataset.umrError || null;", &[])
            .unwrap_or(Value::Null);
        if started.elapsed() > timeout || start_error.is_string() {
            let page = driver
                .execute(
                    "return [document.body.innerText, !!window.umr, window.umr && \
                     window.umr.handle.state_json(), window.umr && window.umr.handle.has_panicked(), \
                     document.getElementById('umr-panic').textContent, location.href];",
                    &[],
                )
                .unwrap_or_default();
            screenshot(driver, "failure");
            panic!(
                "gave up after {:?} waiting for {what}\nlast state: {now}\npage text: \
                 {page}\nconsole:\n{}",
                started.elapsed(),
                driver.console()
            );
        }
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// Share of pixels inside the 3D view that differ clearly from its most common (background)
/// colour, and how many distinct coarse colours it has.
fn view_content(png_bytes: &[u8], rect: [f64; 4]) -> (f64, usize) {
    let decoder = png::Decoder::new(std::io::Cursor::new(png_bytes));
    let mut reader = decoder.read_info().expect("screenshot PNG header");
    let mut buffer = vec![0; reader.output_buffer_size().expect("screenshot size")];
    let info = reader.next_frame(&mut buffer).expect("screenshot pixels");
    let channels = info.color_type.samples();
    let (width, height) = (info.width as usize, info.height as usize);
    let pixel = |x: usize, y: usize| {
        let i = (y * width + x) * channels;
        [buffer[i], buffer[i + 1], buffer[i + 2]]
    };
    // Stay a few pixels inside the view so that panel borders do not count.
    let clamp = |v: f64, hi: usize| (v.max(0.0) as usize).min(hi);
    let (x0, y0) = (clamp(rect[0] + 4.0, width), clamp(rect[1] + 4.0, height));
    let (x1, y1) = (
        clamp(rect[0] + rect[2] - 4.0, width),
        clamp(rect[1] + rect[3] - 4.0, height),
    );
    assert!(x1 > x0 + 50 && y1 > y0 + 50, "3D view too small: {rect:?}");
    let mut counts = std::collections::HashMap::new();
    for y in y0..y1 {
        for x in x0..x1 {
            let [r, g, b] = pixel(x, y);
            *counts.entry([r >> 4, g >> 4, b >> 4]).or_insert(0usize) += 1;
        }
    }
    let total = ((x1 - x0) * (y1 - y0)) as f64;
    let (&background, _) = counts.iter().max_by_key(|(_, n)| **n).expect("pixels");
    let differing: usize = counts
        .iter()
        .filter(|(c, _)| {
            c.iter()
                .zip(background.iter())
                .map(|(a, b)| a.abs_diff(*b))
                .sum::<u8>()
                >= 3
        })
        .map(|(_, n)| n)
        .sum();
    (differing as f64 / total, counts.len())
}

/// A screenshot, also written to `$UMR_BROWSER_SHOTS/<name>.png` when that is set.
fn screenshot(driver: &WebDriver, name: &str) -> Vec<u8> {
    let png = driver.screenshot_png().expect("screenshot");
    if let Some(dir) = std::env::var_os("UMR_BROWSER_SHOTS") {
        let _ = std::fs::write(Path::new(&dir).join(format!("{name}.png")), &png);
    }
    png
}

fn view_rect(now: &Value) -> [f64; 4] {
    let r = now["view_rect_css_px"]
        .as_array()
        .unwrap_or_else(|| panic!("no 3D view rectangle in {now}"));
    std::array::from_fn(|i| r[i].as_f64().unwrap_or(0.0))
}

/// What one timed segmentation in the page found.
struct SegmentationRun {
    /// `worker` or `page`.
    runner: String,
    seconds: f64,
    /// From pressing the step key to the page reporting the next frame drawn (the test polls
    /// every 100 ms).
    step_ms: f64,
    median_gap_ms: f64,
    longest_gap_ms: f64,
}

/// Segment the open episode from the start, press the step key once it runs (the page must
/// answer it before the segmentation ends: it moves to frame `expect_frame`), and wait for the
/// foreground layers. Meanwhile a 20 ms timer on the page's thread records how long it waited
/// between its ticks (what the thread was busy for).
fn timed_segmentation(driver: &WebDriver, expect_frame: u64) -> SegmentationRun {
    driver
        .execute(
            "window.umrGaps = { last: performance.now(), gaps: [] }; \
             window.umrGaps.timer = setInterval(() => { const g = window.umrGaps; \
               const now = performance.now(); g.gaps.push(now - g.last); g.last = now; }, 20); \
             window.umr.handle.compute_foreground();",
            &[],
        )
        .expect("compute the foreground");
    let started = Instant::now();
    let running = wait_for(
        driver,
        "the segmentation to start",
        Duration::from_mins(1),
        |s| {
            s["segmentation_progress"]
                .as_array()
                .is_some_and(|p| p[0].as_u64().unwrap_or(0) > 0)
        },
    );
    let pressed = Instant::now();
    driver.press_key(ARROW_RIGHT).expect("Right");
    let stepped = wait_for(
        driver,
        "the step during the segmentation",
        Duration::from_secs(30),
        |s| s["frame"] == expect_frame && s["rendered_frame"] == expect_frame,
    );
    let step_ms = pressed.elapsed().as_secs_f64() * 1e3;
    assert!(
        stepped["segmentation_progress"].is_array(),
        "the segmentation ended before the step could show that the page responds: {stepped}"
    );
    let segmented = wait_for(
        driver,
        "the foreground layers",
        Duration::from_mins(5),
        |s| {
            s["segmentation_progress"].is_null()
                && s["layers"]
                    .as_array()
                    .is_some_and(|l| l.iter().any(|n| n == "foreground"))
        },
    );
    let seconds = started.elapsed().as_secs_f64();
    assert_eq!(segmented["frames"], 222, "{segmented}");
    assert!(
        segmented["error"]
            .as_str()
            .is_none_or(|e| !e.contains("segment")),
        "{segmented}"
    );
    let gaps = driver
        .execute(
            "const g = window.umrGaps; clearInterval(g.timer); \
             const s = g.gaps.slice().sort((a, b) => a - b); \
             return [s.length ? s[s.length >> 1] : 0, s.length ? s[s.length - 1] : 0];",
            &[],
        )
        .expect("frame gaps");
    SegmentationRun {
        runner: running["segmentation_runner"]
            .as_str()
            .unwrap_or_default()
            .to_string(),
        seconds,
        step_ms,
        median_gap_ms: gaps[0].as_f64().unwrap_or(f64::NAN),
        longest_gap_ms: gaps[1].as_f64().unwrap_or(f64::NAN),
    }
}

/// The bundled policy's prediction natively on one thread at `frame` of the episode at `path`
/// with `seed`: its World–Ego consistency (mm) and its latency (ms, median of five).
fn native_single_thread_prediction(path: &Path, frame: usize, seed: u64) -> (f64, f64) {
    use umr_core::policy::batch::Observation;
    use umr_core::policy::infer::Inference;
    let episode = umr_core::episode::read_npz_file(path).expect("sample");
    let (policy, _, meta) =
        umr_core::policy::checkpoint::load(&umr_tests::workspace_dir().join("assets/policy"))
            .expect("the bundled checkpoint");
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("one-thread pool");
    let mut runs: Vec<(f64, f64)> = (0..5)
        .map(|_| {
            pool.install(|| {
                let started = Instant::now();
                let observation = Observation::from_episode(&episode, frame, policy.config(), seed);
                let prediction = Inference::new(&policy, meta.stats(), observation, seed)
                    .and_then(Inference::finish)
                    .expect("native prediction");
                (
                    started.elapsed().as_secs_f64() * 1e3,
                    prediction.consistency.translation_m * 1e3,
                )
            })
        })
        .collect();
    runs.sort_by(|a, b| a.0.total_cmp(&b.0));
    (runs[0].1, runs[2].0)
}

/// Seconds the teacher takes natively on one thread for the episode at `path` (what the page's
/// single worker is measured against).
fn native_single_thread_teacher_s(path: &Path) -> f64 {
    let episode = std::sync::Arc::new(umr_core::episode::read_npz_file(path).expect("sample"));
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("one-thread pool");
    let config = umr_core::segmentation::TeacherConfig::default();
    let started = Instant::now();
    pool.install(|| umr_core::segmentation::segment(episode, &config, &mut |_, _| true))
        .expect("native segmentation");
    started.elapsed().as_secs_f64()
}

#[test]
#[ignore = "needs the site built by web/build.sh --test-hooks and chromium + chromedriver on \
            PATH; scripts/check.sh runs it"]
fn browser_viewer_loads_the_sample_steps_frames_and_survives_bad_files() {
    let site = site_dir();
    let server = StaticServer::start(&site).expect("static server");
    let chromium = program("UMR_CHROMIUM", &["chromium", "chromium-browser"]);
    let chromedriver = program("UMR_CHROMEDRIVER", &["chromedriver"]);
    let driver = WebDriver::start(&chromedriver, &chromium, CHROMIUM_FLAGS).expect("chromedriver");
    driver
        .navigate(&server.url("index.html"))
        .expect("navigate");

    // The sample loads and its first frame is drawn.
    let loaded = wait_for(
        &driver,
        "the sample's first drawn frame",
        Duration::from_mins(3),
        |s| s["episode"] == "sample_lift.npz" && s["rendered_frame"] == 0,
    );
    assert_eq!(loaded["frames"], 222, "{loaded}");
    assert_eq!(loaded["points_per_frame"], 4096, "{loaded}");
    assert!(loaded["error"].is_null(), "{loaded}");
    println!(
        "browser: backend {}, first frame drawn {:.0} ms after navigation",
        loaded["backend"],
        loaded["first_frame_ms"].as_f64().unwrap_or(f64::NAN)
    );

    // The canvas is not blank: the cloud covers part of the 3D view in many colours.
    let rect = view_rect(&loaded);
    let (covered, colours) = view_content(&screenshot(&driver, "sample"), rect);
    println!(
        "browser: cloud covers {:.1} % of the 3D view, {colours} coarse colours",
        covered * 100.0
    );
    assert!(
        covered > 0.01 && colours > 20,
        "blank 3D view: {covered} covered, {colours} colours"
    );

    // The step key advances the frame (the canvas takes keys once it has focus).
    driver
        .click_at(rect[0] + rect[2] / 2.0, rect[1] + rect[3] / 2.0)
        .expect("focus the canvas");
    driver.press_key(ARROW_RIGHT).expect("Right");
    let stepped = wait_for(
        &driver,
        "frame 1 after Right",
        Duration::from_secs(30),
        |s| s["frame"] == 1 && s["rendered_frame"] == 1,
    );
    assert_eq!(stepped["episode"], "sample_lift.npz");

    // A corrupted file (damaged deflate data) through the file input: the error panel names it
    // and the sample stays open and drawn.
    let sample = std::fs::read(site.join("sample_lift.npz")).expect("sample");
    let mut corrupted = sample.clone();
    let middle = corrupted.len() / 2;
    for byte in &mut corrupted[middle..middle + 64] {
        *byte ^= 0x5a;
    }
    let dir = tempfile::Builder::new()
        .prefix("umr-browser-files-")
        .tempdir()
        .expect("temp dir");
    let bad = dir.path().join("corrupted_episode.npz");
    std::fs::write(&bad, &corrupted).expect("write the corrupted file");
    let input = driver.find("#umr-file-input").expect("file input");
    driver
        .set_file(&input, &bad)
        .expect("pick the corrupted file");
    let failed = wait_for(
        &driver,
        "the error for the corrupted file",
        Duration::from_mins(1),
        |s| {
            s["error"]
                .as_str()
                .is_some_and(|e| e.contains("corrupted_episode.npz"))
        },
    );
    assert_eq!(failed["episode"], "sample_lift.npz", "{failed}");
    assert_eq!(failed["frames"], 222, "{failed}");
    assert_eq!(failed["frame"], 1, "{failed}");
    let (covered, _) = view_content(&screenshot(&driver, "error"), view_rect(&failed));
    assert!(
        covered > 0.01,
        "the view went blank after the error: {covered}"
    );

    // The segmentation teacher runs in the page's Web Worker. Cancel stops it and leaves the
    // episode as it was.
    let running = |s: &Value| {
        s["segmentation_progress"]
            .as_array()
            .is_some_and(|p| p[0].as_u64().unwrap_or(0) > 0)
    };
    driver
        .execute("window.umr.handle.compute_foreground();", &[])
        .expect("compute the foreground");
    let first = wait_for(
        &driver,
        "the segmentation's first progress",
        Duration::from_mins(1),
        running,
    );
    assert_eq!(first["segmentation_runner"], "worker", "{first}");
    driver
        .execute("window.umr.handle.cancel_foreground();", &[])
        .expect("cancel");
    let cancelled = wait_for(
        &driver,
        "the cancelled segmentation to stop",
        Duration::from_secs(30),
        |s| s["segmentation_progress"].is_null(),
    );
    assert_eq!(
        cancelled["layers"],
        serde_json::json!(["labels"]),
        "{cancelled}"
    );

    // Run to the end in the worker, timed against the same teacher natively on one thread.
    // Meanwhile the page keeps drawing: the step key moves to frame 2 while the worker runs.
    let native_s = native_single_thread_teacher_s(&site.join("sample_lift.npz"));
    let worker = timed_segmentation(&driver, 2);
    assert_eq!(worker.runner, "worker");
    // Where no worker can start (here: its script is missing), the teacher runs in the page in
    // batches of frames between UI frames, and still finishes; the old way, measured side by
    // side.
    driver
        .execute(
            "window.umr.handle.debug_worker_script('./no_such_worker.js');",
            &[],
        )
        .expect("point the worker at a missing script");
    let page = timed_segmentation(&driver, 3);
    assert_eq!(page.runner, "page");
    driver
        .execute(
            "window.umr.handle.debug_worker_script('./umr_worker.js');",
            &[],
        )
        .expect("restore the worker script");
    for run in [&worker, &page] {
        println!(
            "browser: segmentation of the sample in the {}: {:.1} s, {:.1}x the native \
             single-thread teacher ({native_s:.2} s); the step key answered in {:.0} ms; \
             a 20 ms timer on the page's thread ticked every {:.0} ms (median), the longest \
             wait {:.0} ms",
            run.runner,
            run.seconds,
            run.seconds / native_s,
            run.step_ms,
            run.median_gap_ms,
            run.longest_gap_ms
        );
    }

    // The Policy panel's checkpoint is not fetched with the page: only when asked for (opening
    // the panel). Then a prediction at the current frame matches the native one.
    let before = state(&driver);
    assert_eq!(before["policy_loaded"], false, "{before}");
    driver
        .execute("window.umr.handle.load_policy();", &[])
        .expect("load the policy");
    let loaded = wait_for(
        &driver,
        "the bundled policy checkpoint",
        Duration::from_mins(1),
        |s| s["policy_loaded"] == true || !s["policy_error"].is_null(),
    );
    assert!(loaded["policy_error"].is_null(), "{loaded}");
    let frame = loaded["frame"].as_u64().expect("frame");
    let mut page_ms = Vec::new();
    for seed in [3, 4, 3] {
        driver
            .execute(&format!("window.umr.handle.predict_policy({seed});"), &[])
            .expect("predict");
        let predicted = wait_for(
            &driver,
            "the policy's prediction",
            Duration::from_mins(1),
            |s| {
                s["policy_step"] == 10
                    && s["policy_frame"] == frame
                    && s["policy_latency_ms"].as_f64() != page_ms.last().copied()
            },
        );
        page_ms.push(predicted["policy_latency_ms"].as_f64().expect("latency"));
        if seed == 3 {
            let (native_mm, _) =
                native_single_thread_prediction(&site.join("sample_lift.npz"), frame as usize, 3);
            let page_mm = predicted["policy_consistency_mm"]
                .as_f64()
                .expect("consistency");
            assert!(
                (page_mm - native_mm).abs() < 0.01 + 1e-3 * native_mm,
                "page {page_mm} mm, native {native_mm} mm"
            );
        }
    }
    let (_, native_ms) =
        native_single_thread_prediction(&site.join("sample_lift.npz"), frame as usize, 3);
    println!(
        "browser: one policy chunk (10 Euler steps) at frame {frame} took {page_ms:.0?} ms in \
         the page, {native_ms:.0} ms natively on one thread (median of five)"
    );

    // Predicting while playing spreads each prediction over frames (the encoders, then one
    // Euler step per frame): predictions are made, and frames go by meanwhile.
    let error_before = state(&driver)["error"].clone();
    driver
        .execute("window.umr.handle.play_with_policy(true);", &[])
        .expect("play with the policy");
    let played = wait_for(
        &driver,
        "two predictions while playing",
        Duration::from_mins(1),
        |s| s["policy_played"][0].as_u64().unwrap_or(0) >= 2,
    );
    driver
        .execute("window.umr.handle.play_with_policy(false);", &[])
        .expect("stop playing");
    assert_eq!(
        played["error"], error_before,
        "no new error while playing: {played}"
    );
    assert!(played["frame"].as_u64() > Some(frame), "{played}");
    println!(
        "browser: predicting while playing, the longest frame spent {:.0} ms predicting \
         ({} predictions, {} frames skipped)",
        played["policy_longest_frame_ms"]
            .as_f64()
            .unwrap_or(f64::NAN),
        played["policy_played"][0],
        played["policy_played"][1]
    );

    // The Robot panel: the page connects to a local `umr robot` (its simulated robot), previews
    // the demonstration from the current frame re-anchored at the robot, asks for Confirm, and
    // only then executes.
    let robot = umr_app::robot_server::RobotServer::start(umr_app::robot_server::ServerConfig {
        listen: "127.0.0.1:0".parse().expect("address"),
        ..umr_app::robot_server::ServerConfig::default()
    })
    .expect("start umr robot");
    let robot_pose = || {
        robot
            .with_hub(|h| {
                h.sim()
                    .map(umr_core::robot::sim_robot::SimRobot::base_from_ee)
            })
            .expect("simulated robot")
    };
    let start_pose = robot_pose();
    driver
        .execute(
            &format!("window.umr.handle.robot_connect('{}');", robot.url()),
            &[],
        )
        .expect("connect");
    let connected = wait_for(&driver, "the robot link", Duration::from_secs(30), |s| {
        s["robot"]["position_m"].is_array() && s["robot"]["armed"] == false
    });
    assert_eq!(connected["robot"]["link"], "connected", "{connected}");
    driver
        .execute("window.umr.handle.robot_preview();", &[])
        .expect("preview");
    let previewed = wait_for(&driver, "the preview", Duration::from_secs(10), |s| {
        !s["robot"]["verdict"].is_null()
    });
    assert_eq!(previewed["robot"]["verdict"], "ok", "{previewed}");
    assert!(
        previewed["robot"]["preview_points"].as_u64() > Some(10),
        "{previewed}"
    );
    driver
        .execute("window.umr.handle.robot_execute();", &[])
        .expect("execute");
    wait_for(
        &driver,
        "the Confirm question",
        Duration::from_secs(10),
        |s| s["robot"]["confirming"] == true,
    );
    std::thread::sleep(Duration::from_millis(200));
    assert_eq!(robot_pose(), start_pose, "nothing moves before Confirm");
    let sent = Instant::now();
    let frames_before = state(&driver)["ui_frames"].as_u64().unwrap_or(0);
    driver
        .execute("window.umr.handle.robot_confirm();", &[])
        .expect("confirm");
    let done = wait_for(
        &driver,
        "the executed motion",
        Duration::from_mins(1),
        |s| s["robot"]["executed"] == 1 || !s["robot"]["message"].is_null(),
    );
    let frames = done["ui_frames"].as_u64().unwrap_or(0) - frames_before;
    println!(
        "browser: {frames} UI frames in {:.2} s while executing",
        sent.elapsed().as_secs_f64()
    );
    assert!(done["robot"]["message"].is_null(), "{done}");
    let moved_m = (robot_pose().translation.vector - start_pose.translation.vector).norm();
    assert!(moved_m > 0.005, "the robot moved {moved_m} m");
    println!(
        "browser: the page previewed, confirmed and executed {} points on umr robot in {:.2} s; \
         the robot moved {:.1} cm; round trip {:.1} ms",
        previewed["robot"]["preview_points"],
        sent.elapsed().as_secs_f64(),
        moved_m * 100.0,
        done["robot"]["round_trip_ms"].as_f64().unwrap_or(f64::NAN)
    );
    drop(robot);

    // A Rust panic is reported on the page instead of a frozen canvas.
    driver
        .execute("window.umr.handle.debug_panic();", &[])
        .expect("request a panic");
    let started = Instant::now();
    loop {
        let shown = driver
            .execute(
                "const e = document.getElementById('umr-panic'); \
                 return e && !e.hidden ? e.textContent : null;",
                &[],
            )
            .unwrap_or(Value::Null);
        if let Some(text) = shown.as_str() {
            assert!(text.contains("panic requested by the page"), "{text}");
            break;
        }
        assert!(
            started.elapsed() < Duration::from_secs(30),
            "no panic message on the page\nconsole:\n{}",
            driver.console()
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    let panicked = driver
        .execute("return window.umr.handle.has_panicked();", &[])
        .expect("has_panicked");
    assert_eq!(panicked, Value::Bool(true));
    let _ = std::fs::remove_dir_all(&dir);
}
