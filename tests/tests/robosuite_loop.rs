//! The chain on a real simulator (issue 16's smoke): robosuite (`integrations/robosuite`) is
//! the robot behind `umr robot --no-sim --use-sim-time`, cameras off. A demonstration the
//! project's recorder made (`tests/data/lift_s7.npz`, seed 7) is replayed through the gate by
//! the app's client from the same start state and lifts the cube; the same motion on the
//! episode with seed 10, whose cube lies elsewhere, does not, and the episodes' `progress` tells
//! the two apart (closed on the cube, held and lifted; closed beside it, never within 2 cm, never
//! held). DES variants of it are checked there by `umr augment --validate`: a variant replayed
//! with its cube moved as DES moved it succeeds, the same motion with the cube left where it was
//! does not, and a source that does not match the simulator's scene stops the run. The recorder's
//! Lift with `--finish hold` ends holding the cube up, and Stack refuses it. Needs the robosuite venv (`--ignored`;
//! `integrations/robosuite/setup.sh`, `$UMR_ROBOSUITE_PYTHON`).

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::AtomicBool;
use std::sync::mpsc;
use std::time::{Duration, Instant};

use serde_json::{Value, json};
use umr_app::commands::augment::{self, AugmentOptions};
use umr_app::commands::replay::{self, ReplayOptions};
use umr_app::commands::sim_check::{SimCheck, ValidateOptions};
use umr_app::robot_server::{RobotServer, ServerConfig};
use umr_core::des::DesConfig;
use umr_core::episode::{Compression, read_npz_file};
use umr_core::robot::episode_start::ObjectMove;
use umr_core::robot::topics;
use umr_tests::rosbridge_client::Raw;
use umr_tests::{robosuite_python, test_data_path, workspace_dir};

/// The robosuite robot process, killed when dropped.
struct Robot {
    child: Child,
    lines: mpsc::Receiver<String>,
}

impl Drop for Robot {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn start_robot(url: &str, seed: u32) -> Robot {
    let mut child = Command::new(robosuite_python())
        .args([
            "-m",
            "umr_robosuite",
            "robot",
            "--url",
            url,
            "--task",
            "lift",
        ])
        .args(["--seed", &seed.to_string(), "--max-steps", "100000"])
        .current_dir(workspace_dir())
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("start the robosuite robot");
    let stdout = child.stdout.take().unwrap();
    let (send, lines) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            let _ = send.send(line);
        }
    });
    Robot { child, lines }
}

/// The latest `/umr/episode_status` for `seed`: the newest of those that arrive within 300 ms
/// of the first (the subscription keeps only the last five, so no old backlog is read).
fn latest_status(observer: &mut Raw, seed: u64) -> Value {
    let deadline = Instant::now() + Duration::from_secs(10);
    let mut latest: Option<(Instant, Value)> = None;
    while Instant::now() < deadline {
        if let Some(msg) = observer.wait(Duration::from_millis(100), |m| {
            m["topic"] == topics::EPISODE_STATUS
        }) {
            let status: Value = serde_json::from_str(msg["msg"]["data"].as_str().unwrap()).unwrap();
            if status["seed"] == seed {
                let first = latest.as_ref().map_or_else(Instant::now, |(t, _)| *t);
                latest = Some((first, status));
            }
        }
        observer.seen.clear();
        if latest
            .as_ref()
            .is_some_and(|(t, _)| t.elapsed() > Duration::from_millis(300))
        {
            break;
        }
    }
    latest.expect("an episode status for the seed").1
}

fn replay_options(url: String) -> ReplayOptions {
    ReplayOptions {
        file: test_data_path("lift_s7.npz"),
        url,
        from: 0,
        steps: None,
        time_scale: 1.0,
        confirm: true,
        token: None,
        timeout: Duration::from_secs(20),
        json: true,
    }
}

/// `umr robot --no-sim --use-sim-time` with the robosuite robot (Lift, seed 7) behind it, once
/// the robot publishes its clock and pose.
fn server_with_robot() -> (RobotServer, Robot) {
    let server = RobotServer::start(ServerConfig {
        listen: "127.0.0.1:0".parse().unwrap(),
        simulate: false,
        use_sim_time: true,
        ..ServerConfig::default()
    })
    .unwrap();
    let robot = start_robot(&server.url(), 7);
    let ready = robot
        .lines
        .recv_timeout(Duration::from_mins(2))
        .expect("the robot reports ready");
    assert!(ready.contains("ready"), "{ready}");
    let deadline = Instant::now() + Duration::from_secs(30);
    while server.with_hub(|h| h.sim_time_s().is_none() || h.gate().robot_pose().is_none()) {
        assert!(
            Instant::now() < deadline,
            "no /clock and pose from the robot"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    (server, robot)
}

/// Each test runs a robosuite simulator and a robot link whose heartbeat watchdog stops motion
/// 108 ms after the last beat; both at once on a 2-core machine can starve a beat (CI saw it
/// once). One simulator at a time.
static ONE_SIMULATOR: std::sync::Mutex<()> = std::sync::Mutex::new(());

#[test]
#[ignore = "needs the robosuite venv: integrations/robosuite/setup.sh"]
fn a_recorded_demonstration_replayed_through_the_gate_lifts_the_cube_in_robosuite() {
    let _one = ONE_SIMULATOR
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    let (server, robot) = server_with_robot();
    let url = server.url();
    let mut observer = Raw::connect(&url);
    observer.send(&json!({"op": "subscribe", "topic": topics::EPISODE_STATUS, "queue_length": 5}));

    let stop = AtomicBool::new(false);
    let started_s = server
        .with_hub(umr_app::robot_server::Hub::sim_time_s)
        .unwrap();
    let report: Value =
        serde_json::from_str(&replay::run(&replay_options(url.clone()), &stop).unwrap()).unwrap();
    assert_eq!(report["executed"], true, "{report}");
    let status = latest_status(&mut observer, 7);
    assert_eq!(status["succeeded"], true, "seed 7 replayed: {status}");
    // The episode's progress says how: the fingers held the cube and it rose.
    let progress = &status["progress"];
    assert_eq!(progress["grasped"], true, "seed 7 replayed: {status}");
    assert!(
        progress["closest_m"].as_f64().unwrap() < 0.02
            && progress["lifted_m"].as_f64().unwrap() > 0.02,
        "seed 7 replayed: {status}"
    );
    // At the motion's end the cube is back on the table, let go: the latest step's rise and
    // hold, where `lifted_m` keeps the most.
    assert!(
        progress["held_now"] == false && progress["rise_m"].as_f64().unwrap().abs() < 0.01,
        "seed 7 replayed, at its end: {status}"
    );
    // And it closed on the cube: the grip site within 1 cm of its centre, horizontally.
    assert!(
        closed_beside_m(progress) < 0.01,
        "seed 7 replayed: {status}"
    );
    let simulated_s = server
        .with_hub(umr_app::robot_server::Hub::sim_time_s)
        .unwrap()
        - started_s;
    let duration_s = report["duration_s"].as_f64().unwrap();
    assert!(
        simulated_s >= duration_s,
        "the motion ran on simulated time: {simulated_s} s for a {duration_s} s motion"
    );

    // A new episode whose cube lies elsewhere: the same motion misses it.
    observer
        .send(&json!({"op": "advertise", "topic": topics::EPISODE_SEED, "type": topics::UINT32}));
    observer.send(&json!({"op": "publish", "topic": topics::EPISODE_SEED, "msg": {"data": 10}}));
    let deadline = Instant::now() + Duration::from_secs(30);
    let moved = loop {
        let status = latest_status(&mut observer, 10);
        if status["step"].as_u64().unwrap_or(0) > 0 {
            break status;
        }
        assert!(Instant::now() < deadline, "no episode 10");
    };
    let offset_m = moved["object_start_m"]
        .as_array()
        .unwrap()
        .iter()
        .zip(status["object_start_m"].as_array().unwrap())
        .map(|(a, b)| (a.as_f64().unwrap() - b.as_f64().unwrap()).powi(2))
        .sum::<f64>()
        .sqrt();
    assert!(offset_m > 0.025, "seed 10 moves the cube by {offset_m} m");
    let report: Value =
        serde_json::from_str(&replay::run(&replay_options(url), &stop).unwrap()).unwrap();
    assert_eq!(report["executed"], true, "{report}");
    let status = latest_status(&mut observer, 10);
    assert_eq!(
        status["succeeded"], false,
        "seed 10 with seed 7's motion: {status}"
    );
    // The hand went for where seed 7's cube lay and never held this one.
    let progress = &status["progress"];
    assert_eq!(progress["grasped"], false, "seed 10: {status}");
    assert!(
        progress["closest_m"].as_f64().unwrap() > 0.02
            && progress["lifted_m"].as_f64().unwrap() < 0.02,
        "seed 10: {status}"
    );
    // It closed where seed 7's cube had been, beside this one.
    assert!(closed_beside_m(progress) > 0.015, "seed 10: {status}");
    drop(robot);
}

/// The horizontal distance of the grip site from the object's centre when the gripper first
/// closed (`progress.closed_at_m`).
fn closed_beside_m(progress: &Value) -> f64 {
    let offset_m = progress["closed_at_m"]
        .as_array()
        .unwrap_or_else(|| panic!("no closing in {progress}"));
    offset_m[0]
        .as_f64()
        .unwrap()
        .hypot(offset_m[1].as_f64().unwrap())
}

fn validate_options(url: String, source_seed: u32) -> ValidateOptions {
    ValidateOptions {
        url,
        token: None,
        source_seed,
        time_scale: 1.0,
        timeout: Duration::from_secs(20),
    }
}

#[test]
#[ignore = "needs the robosuite venv: integrations/robosuite/setup.sh"]
fn des_variants_are_checked_in_robosuite_with_their_objects_moved() {
    let _one = ONE_SIMULATOR
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    let (server, robot) = server_with_robot();
    let url = server.url();
    let out = tempfile::tempdir().unwrap();
    let options = AugmentOptions {
        input: test_data_path("lift_s7.npz"),
        count: 1,
        // Draw 1 moves the cube 8 cm and turns it 0.47 rad.
        seed: 1,
        config: DesConfig::default(),
        out: out.path().to_path_buf(),
        compression: Compression::Stored,
        force: false,
        validate: Some(validate_options(url.clone(), 7)),
    };
    let stop = AtomicBool::new(false);
    let report = augment::run(&options, &mut |_, _| {}, &stop).unwrap();
    assert!(
        report.contains("the source, replayed unedited in the simulator, succeeded"),
        "{report}"
    );
    assert!(
        report.contains("validation: 1 of 1 variant(s) succeeded"),
        "{report}"
    );
    let record: Value =
        serde_json::from_slice(&std::fs::read(out.path().join("des.json")).unwrap()).unwrap();
    assert_eq!(
        record["episodes"][0]["file"], "lift_s7_des_0.npz",
        "{record}"
    );
    let moved_m = record["episodes"][0]["objects"][0]["perturbation"][0][3]
        .as_f64()
        .unwrap()
        .hypot(
            record["episodes"][0]["objects"][0]["perturbation"][1][3]
                .as_f64()
                .unwrap(),
        );
    assert!(moved_m > 0.05, "the variant moves the cube {moved_m} m");

    // The kept variant's motion with the cube left at the source's place misses it: the
    // success above needed the move.
    let variant = read_npz_file(&out.path().join("lift_s7_des_0.npz")).unwrap();
    let mut sim = SimCheck::connect(validate_options(url.clone(), 7), &stop).unwrap();
    let unmoved = sim.replay(&variant, Vec::new()).unwrap();
    assert!(!unmoved.succeeded, "{:?}", unmoved.status);
    // A move that names no object of the scene is an error, not a dropped variant.
    let nowhere = ObjectMove::new([0.4, 0.4, 0.83], &umr_core::geometry::Pose::identity());
    let error = sim.replay(&variant, vec![nowhere]).unwrap_err().to_string();
    assert!(error.contains("no object within"), "{error}");
    sim.finish();

    // The source does not succeed on another seed's scene: the run stops before any variant.
    let elsewhere = tempfile::tempdir().unwrap();
    let options = AugmentOptions {
        out: elsewhere.path().to_path_buf(),
        validate: Some(validate_options(url, 10)),
        ..options
    };
    let error = augment::run(&options, &mut |_, _| {}, &stop)
        .unwrap_err()
        .to_string();
    assert!(error.contains("--source-seed"), "{error}");
    assert!(!elsewhere.path().join("lift_s7_des_0.npz").exists());
    drop(robot);
}

#[test]
#[ignore = "needs the robosuite venv: integrations/robosuite/setup.sh"]
fn a_lift_recorded_to_hold_ends_with_the_cube_held_up_and_no_other_task_takes_that_finish() {
    let _one = ONE_SIMULATOR
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    let out = tempfile::tempdir().unwrap();
    let record = |task: &str| {
        Command::new(robosuite_python())
            .args(["-m", "umr_robosuite", "record", "--task", task])
            .args([
                "--seed", "7", "--points", "256", "--finish", "hold", "--out",
            ])
            .arg(out.path())
            .current_dir(workspace_dir())
            .output()
            .unwrap()
    };
    let run = record("lift");
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(
        run.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let report: Value = serde_json::from_str(stdout.lines().last().unwrap()).unwrap();
    assert_eq!(report["finish"], "hold", "{report}");
    assert_eq!(report["succeeded"], true, "{report}");

    // Closed once and never opened again, the hand last 15 cm above where it closed; the same
    // seed's pick-and-place (the bundled recording) sets the cube down, opens, and is longer.
    let held = read_npz_file(&out.path().join("lift_s7.npz")).unwrap();
    let closed = held.gripper().iter().position(|&g| g >= 0.5).unwrap();
    assert!(held.gripper()[closed..].iter().all(|&g| g >= 0.5));
    let z = |t: usize| held.world_from_ee()[t].translation.z;
    let last = held.world_from_ee().len() - 1;
    assert!(z(last) > z(closed) + 0.14, "{} -> {}", z(closed), z(last));
    let placed = read_npz_file(&test_data_path("lift_s7.npz")).unwrap();
    assert!(placed.gripper().last().is_some_and(|&g| g < 0.5));
    assert!(last < placed.world_from_ee().len() - 1);

    // Stack succeeds only once the cube is placed: refused before anything is simulated.
    let refused = record("stack");
    assert_eq!(refused.status.code(), Some(2));
    let error = String::from_utf8_lossy(&refused.stderr);
    assert!(error.contains("'hold' applies to lift only"), "{error}");
    assert!(!out.path().join("stack_s7.npz").exists());
}
