//! `umr drive` closing the loop through the robot link: a robot (a raw rosbridge client behind
//! `umr robot --no-sim`) reports its pose and its view (the bundled sample's first frame on
//! `/umr/points`); the bundled policy predicts from that view, and the robot receives, chunk by
//! chunk, the first K actions of the Ego chunk re-anchored at its pose: the same actions a
//! direct prediction on the same observation gives; the episode's `progress` the robot reports
//! is in the report, and `bench/success_by_placement.py` reads that report. A view in another frame than the robot's
//! pose is refused by name.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

use serde_json::{Value, json};
use umr_app::AppError;
use umr_app::commands::drive::{self, DriveOptions};
use umr_app::robot_server::{RobotServer, ServerConfig};
use umr_core::episode::npz::read_npz_file;
use umr_core::geometry::Pose;
use umr_core::policy::batch::{Observation, pose_of};
use umr_core::policy::checkpoint::load;
use umr_core::policy::infer::Inference;
use umr_core::robot::messages::{Header, PoseStamped, Stamp};
use umr_core::robot::point_cloud::PointCloud;
use umr_core::robot::safety::SafetyLimits;
use umr_core::robot::topics;
use umr_tests::rosbridge_client::Raw;
use umr_tests::{sample_path, venv_python, workspace_dir};

const INSTRUCTION: &str = "pick up the cube and place it on the table";

fn model_dir() -> PathBuf {
    workspace_dir().join("assets/policy")
}

/// The robot: reports `pose` and the sample's first frame (in `cloud_frame`) until `done`,
/// collecting the trajectories it is sent; a new episode's seed goes into its status. With
/// `estop`, every trajectory it gets is e-stopped (and the e-stop released at once).
fn robot(
    url: String,
    pose: Pose,
    cloud_frame: &str,
    done: Arc<AtomicBool>,
    estop: bool,
) -> JoinHandle<Vec<Value>> {
    let episode = read_npz_file(&sample_path()).unwrap();
    let cloud = PointCloud {
        header: Header {
            stamp: Stamp { seconds: 0.0 },
            frame_id: cloud_frame.to_owned(),
        },
        points: episode.frame_points(0).to_vec(),
        colors: episode.frame_colors(0).map(<[[u8; 3]]>::to_vec),
    }
    .to_json();
    let state = PoseStamped {
        header: Header {
            stamp: Stamp { seconds: 0.0 },
            frame_id: "world".into(),
        },
        pose,
    }
    .to_json();
    // A simulator's status: how far the episode got, which the report passes on; its `step`
    // counts the trajectories received, so the chunk log shows which status followed which chunk.
    let status = |seed: u64, step: usize| {
        json!({"data": json!({
            "seed": seed, "step": step, "succeeded": false,
            "objects_start_m": [[0.01, -0.02, 0.82]],
            "progress": {"closest_m": 0.05, "grasped": false, "lifted_m": 0.0, "closed_at_m": [0.006, 0.008, 0.02]},
        })
        .to_string()})
    };
    std::thread::spawn(move || {
        let mut raw = Raw::connect(&url);
        raw.send(&json!({"op": "subscribe", "topic": topics::EE_TRAJECTORY, "queue_length": 100}));
        raw.send(&json!({"op": "subscribe", "topic": topics::EPISODE_SEED}));
        let mut received = Vec::new();
        let (mut tick, mut seed) = (0_u32, 0);
        while !done.load(Ordering::Relaxed) {
            raw.publish(topics::EE_STATE, state.clone());
            if tick.is_multiple_of(10) {
                raw.publish(topics::POINTS, cloud.clone());
                raw.publish(topics::EPISODE_STATUS, status(seed, received.len()));
            }
            tick += 1;
            let Some(m) = raw.wait(Duration::from_millis(20), |m| {
                m["topic"] == topics::EE_TRAJECTORY || m["topic"] == topics::EPISODE_SEED
            }) else {
                raw.seen.clear();
                continue;
            };
            if m["topic"] == topics::EPISODE_SEED {
                seed = m["msg"]["data"].as_u64().unwrap();
                tick = 0;
            } else if m["msg"]["points"].as_array().is_some_and(|p| !p.is_empty()) {
                received.push(m["msg"].clone());
                if estop {
                    assert_eq!(
                        raw.call(topics::ESTOP, json!({}))["values"]["success"],
                        true
                    );
                    raw.call(topics::CLEAR_ESTOP, json!({}));
                }
            }
            raw.seen.clear();
        }
        received
    })
}

/// A server and [`robot`] at the sample's first pose, its view in `cloud_frame`.
fn robot_at_the_samples_start(
    cloud_frame: &str,
    estop: bool,
) -> (RobotServer, Arc<AtomicBool>, JoinHandle<Vec<Value>>) {
    let episode = read_npz_file(&sample_path()).unwrap();
    let server = server();
    let done = Arc::new(AtomicBool::new(false));
    let robot = robot(
        server.url(),
        episode.world_from_ee()[0],
        cloud_frame,
        Arc::clone(&done),
        estop,
    );
    (server, done, robot)
}

fn server() -> RobotServer {
    RobotServer::start(ServerConfig {
        listen: "127.0.0.1:0".parse().unwrap(),
        simulate: false,
        // A policy's chunk is not smoothed: let the gate pass it up to the robot's own limits.
        limits: SafetyLimits::CEILING,
        ..ServerConfig::default()
    })
    .unwrap()
}

fn options(url: String) -> DriveOptions {
    DriveOptions {
        model: model_dir(),
        url,
        token: None,
        episodes: None,
        seed: 3,
        execute: 8,
        max_chunks: 2,
        // The bundled policy's first action jumps a little: at a third of the speed the chunk
        // stays inside the default limits of the local verdict.
        time_scale: 3.0,
        instruction: Some(INSTRUCTION.into()),
        auto_confirm: true,
        timeout: Duration::from_secs(10),
        json: true,
    }
}

fn translation(msg: &Value) -> [f64; 3] {
    let t = &msg["transforms"][0]["translation"];
    [
        t["x"].as_f64().unwrap(),
        t["y"].as_f64().unwrap(),
        t["z"].as_f64().unwrap(),
    ]
}

/// `umr drive` against the robot at the sample's first pose: its report and what the robot got.
fn drive_the_robot() -> (Value, Vec<Value>) {
    let episode = read_npz_file(&sample_path()).unwrap();
    let pose = episode.world_from_ee()[0];
    let server = server();
    let done = Arc::new(AtomicBool::new(false));
    let robot = robot(server.url(), pose, "world", Arc::clone(&done), false);
    let stop = AtomicBool::new(false);
    let report: Value =
        serde_json::from_str(&drive::run(&options(server.url()), &stop).unwrap()).unwrap();
    done.store(true, Ordering::Relaxed);
    (report, robot.join().unwrap())
}

#[test]
#[ignore = "needs the test venv's Python: scripts/check.sh runs it"]
fn the_placement_table_reads_the_drive_report() {
    let (report, _) = drive_the_robot();
    let text = placement_table(&report);
    // The object started 2 cm from the table's centre; the episode failed, never grasped, came
    // within 5 cm, and first closed the gripper 1 cm beside the object's centre.
    assert!(
        text.contains("| 0-3 cm | 1 | 0 | 0 | 5.0 | 1, 1.0 cm |"),
        "{text}"
    );
}

/// `bench/success_by_placement.py` on a report written here, printed.
fn placement_table(report: &Value) -> String {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("drive.json");
    std::fs::write(&path, report.to_string()).unwrap();
    let out = std::process::Command::new(venv_python())
        .arg(workspace_dir().join("bench/success_by_placement.py"))
        .arg(&path)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(out.status.success(), "{text}");
    text
}

#[test]
#[ignore = "needs the test venv's Python: scripts/check.sh runs it"]
fn the_placement_table_says_how_far_the_reach_follows_the_object() {
    // Three closings: the hand at x 1, 5.5, 1 cm for cubes at x 0, 9, 0 cm (it went half as far
    // as the cube), and at y 2 cm whatever the cube's y (0, 0, 9 cm). A fourth never closed.
    let episode = |start: [f64; 2], closed_at: Value, grasped: bool| {
        json!({"succeeded": grasped, "objects_start_m": [[start[0], start[1], 0.82]],
               "progress": {"closest_m": 0.03, "grasped": grasped, "closed_at_m": closed_at}})
    };
    let report = json!({"model": "m", "episodes": [
        episode([0.0, 0.0], json!([0.01, 0.02, 0.0]), false),
        episode([0.09, 0.0], json!([-0.035, 0.02, 0.0]), false),
        episode([0.0, 0.09], json!([0.01, -0.07, 0.0]), true),
        episode([0.08, 0.0], json!(null), false),
    ]});
    let text = placement_table(&report);
    assert!(
        text.contains("over the 3 episodes that closed it: slope 0.50 in x, 0.00 in y"),
        "{text}"
    );
    // The closings without a grasp: 2.2 cm beside the cube near the centre, 4.0 cm beside the
    // one 9 cm out; the grasped one and the one that never closed are not counted.
    assert!(
        text.contains("| 0-3 cm | 1 | 0 | 0 | 3.0 | 1, 2.2 cm |"),
        "{text}"
    );
    assert!(
        text.contains("| 6-10 cm | 3 | 1 | 1 | 3.0 | 1, 4.0 cm |"),
        "{text}"
    );
    assert!(
        !text.contains("above the target"),
        "Lift has no target: {text}"
    );
}

#[test]
#[ignore = "needs the test venv's Python: scripts/check.sh runs it"]
fn the_placement_table_says_when_the_grasp_came_and_whether_it_held() {
    // Chunk logs: two successes first holding the cube after chunks 2 and 4; three failed
    // grasps first holding it after chunks 3, 7 and 8, two of them holding it at their end
    // (1.5 and 0.5 cm up), one dropped (0 cm); one failure never grasped.
    let chunk = |grasped: bool, held_now: bool, rise_m: f64| {
        json!({"gripper": "0", "hand_travel_m": 0.01,
               "progress": {"grasped": grasped, "held_now": held_now, "rise_m": rise_m}})
    };
    let episode = |succeeded: bool, first_held: usize, chunks: usize, end: (bool, f64)| {
        let log: Vec<Value> = (1..=chunks)
            .map(|c| {
                if c == chunks {
                    chunk(c >= first_held, end.0, end.1)
                } else {
                    chunk(c >= first_held, c >= first_held, 0.0)
                }
            })
            .collect();
        json!({"succeeded": succeeded, "objects_start_m": [[0.0, 0.0, 0.82]],
               "progress": {"closest_m": 0.01, "grasped": first_held <= chunks},
               "chunk_log": log})
    };
    let report = json!({"model": "m", "episodes": [
        episode(true, 2, 3, (true, 0.03)),
        episode(true, 4, 5, (true, 0.03)),
        episode(false, 3, 8, (true, 0.015)),
        episode(false, 7, 8, (false, 0.0)),
        episode(false, 8, 8, (true, 0.005)),
        episode(false, 9, 8, (false, 0.0)),
    ]});
    let text = placement_table(&report);
    assert!(
        text.contains(
            "First held (from the chunk logs): after chunk 4 (median) in the 2 successes; \
             after chunk 7 in the 3 that grasped and failed, of which 2 still held the object \
             at their end, the object then 0.5 cm above its start (median)."
        ),
        "{text}"
    );
    // A report without chunk logs (from before the drive kept them) has no such line.
    let old =
        json!({"model": "m", "episodes": [{"succeeded": true, "progress": {"grasped": true}}]});
    assert!(!placement_table(&old).contains("First held"));
}

#[test]
#[ignore = "needs the test venv's Python: scripts/check.sh runs it"]
fn a_pick_and_place_cut_after_its_lift_keeps_the_frames_up_to_the_rise() {
    let source = read_npz_file(&sample_path()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let run = |out: &std::path::Path| {
        std::process::Command::new(venv_python())
            .arg(workspace_dir().join("bench/trim_after_lift.py"))
            .arg(sample_path())
            .arg(out)
            .args(["--rise-m", "0.05"])
            .output()
            .unwrap()
    };
    let out = run(dir.path());
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let cut = read_npz_file(&dir.path().join("sample_lift.npz")).unwrap();
    let n = cut.world_from_ee().len();
    assert!(n > 1 && n < source.world_from_ee().len(), "{n} frames");
    // The same frames, up to the first one 5 cm above where the gripper first closed.
    let closed = source.gripper().iter().position(|&g| g >= 0.5).unwrap();
    let z = |t: usize| source.world_from_ee()[t].translation.z;
    assert!(closed < n - 1, "closes at {closed}, cut after {}", n - 1);
    assert!(z(n - 1) >= z(closed) + 0.05, "the last frame has risen");
    assert!(
        (closed..n - 1).all(|t| z(t) < z(closed) + 0.05),
        "and is the first that has"
    );
    for t in [0, closed, n - 1] {
        assert_eq!(
            cut.world_from_ee()[t],
            source.world_from_ee()[t],
            "frame {t}"
        );
        assert_eq!(cut.frame_points(t), source.frame_points(t), "frame {t}");
    }
    assert_eq!(cut.gripper(), &source.gripper()[..n]);
    // Never into the episode's own directory.
    let refused = run(sample_path().parent().unwrap());
    assert_eq!(refused.status.code(), Some(2));
}

#[test]
#[ignore = "needs the test venv's Python: scripts/check.sh runs it"]
fn the_placement_table_says_how_close_to_the_target_the_object_was_carried() {
    // Stack-on-target: carried above B's top at 0.4, 6 and 3 cm from its centre at the least
    // (median 3 cm); one grasped but never lifted that high; one never grasped.
    let episode = |over_target_m: Value, grasped: bool| {
        json!({"succeeded": false, "objects_start_m": [[0.02, 0.0, 0.82], [-0.05, 0.03, 0.82]],
               "progress": {"closest_m": 0.001, "grasped": grasped, "over_target_m": over_target_m}})
    };
    let report = json!({"model": "m", "episodes": [
        episode(json!(0.004), true),
        episode(json!(0.06), true),
        episode(json!(0.03), true),
        episode(json!(null), true),
        episode(json!(null), false),
    ]});
    let text = placement_table(&report);
    assert!(
        text.contains(
            "Carried above the target's top: 3 of 5 episodes; the least horizontal distance of \
             its centre from the target's, median 3.0 cm."
        ),
        "{text}"
    );
}

#[test]
#[ignore = "needs the test venv's Python: scripts/check.sh runs it"]
fn the_placement_table_says_whether_the_carry_goes_to_the_target() {
    // Three releases with the target at x 0, 8, 0 cm and y 0, 0, 8 cm: the object let go at x
    // 1, 9, 1 cm (1 cm past the target in x, wherever it was: slope 1) and at y -2 cm whatever
    // the target's y (slope 0). The carried object started at x 5, 5, 9 cm (against which the
    // release's x falls: slope -1) and y 0, 4, 8 cm (release y the same: slope 0). A fourth
    // episode grasped but never let go; a fifth never grasped.
    let episode = |carried: [f64; 2], target: [f64; 2], released_at: Value, grasped: bool| {
        json!({"succeeded": false,
               "objects_start_m": [[carried[0], carried[1], 0.82], [target[0], target[1], 0.82]],
               "progress": {"closest_m": 0.001, "grasped": grasped, "released_at_m": released_at}})
    };
    let report = json!({"model": "m", "episodes": [
        episode([0.05, 0.0], [0.0, 0.0], json!([0.01, -0.02, 0.05]), true),
        episode([0.05, 0.04], [0.08, 0.0], json!([0.01, -0.02, 0.05]), true),
        episode([0.09, 0.08], [0.0, 0.08], json!([0.01, -0.10, 0.05]), true),
        episode([0.05, 0.05], [0.0, 0.0], json!(null), true),
        episode([0.05, 0.05], [0.0, 0.0], json!(null), false),
    ]});
    let text = placement_table(&report);
    assert!(
        text.contains(
            "Let go after a grasp (the last time): 3 episodes; the object's centre a median \
             2.2 cm from the target's, on average +1.0 cm in x and -4.7 cm in y; the release \
             point against where the target started: slope 1.00 in x, 0.00 in y over 3 \
             episodes (1: the carry goes to the target; 0: it ignores the target); against \
             where the carried object started: -1.00 in x, 0.00 in y"
        ),
        "{text}"
    );
}

#[test]
fn the_policy_drives_the_robot_from_its_view_chunk_by_chunk() {
    let episode = read_npz_file(&sample_path()).unwrap();
    let pose = episode.world_from_ee()[0];
    let (report, received) = drive_the_robot();
    assert_eq!(report["episodes"][0]["chunks"], 2, "{report}");
    assert_eq!(report["episodes"][0]["succeeded"], false, "{report}");
    assert_eq!(
        report["episodes"][0]["progress"],
        json!({"closest_m": 0.05, "grasped": false, "lifted_m": 0.0, "closed_at_m": [0.006, 0.008, 0.02]}),
        "the simulator's progress is passed on: {report}"
    );
    assert_eq!(
        report["episodes"][0]["objects_start_m"],
        json!([[0.01, -0.02, 0.82]]),
        "and where it placed the objects: {report}"
    );
    assert_eq!(report["latency_ms"]["chunks"], 2, "{report}");
    assert!(report["latency_ms"]["p50"].as_f64().unwrap() > 0.0);
    assert_eq!(received.len(), 2, "two chunks reached the robot");

    // The chunk log: per chunk, its 8 gripper commands, the hand's travel to its last action,
    // and the status that followed it (the first chunk's when the next view came, the second's
    // at the episode's end).
    let log = report["episodes"][0]["chunk_log"].as_array().unwrap();
    assert_eq!(log.len(), 2, "{report}");
    for (i, (entry, sent)) in log.iter().zip(&received).enumerate() {
        let gripper = entry["gripper"].as_str().unwrap();
        assert!(
            gripper.len() == 8 && gripper.chars().all(|c| c == '0' || c == '1'),
            "{entry}"
        );
        let points = sent["points"].as_array().unwrap();
        let (from, to) = (translation(&points[0]), translation(&points[8]));
        let travel_m = from
            .iter()
            .zip(&to)
            .map(|(a, b)| (a - b).powi(2))
            .sum::<f64>()
            .sqrt();
        let logged_m = entry["hand_travel_m"].as_f64().unwrap();
        assert!(
            (logged_m - travel_m).abs() < 1e-9,
            "{logged_m} against {travel_m}"
        );
        assert_eq!(entry["step"], i + 1, "the status after chunk {i}: {entry}");
        assert_eq!(entry["progress"]["closest_m"], 0.05, "{entry}");
    }

    // What the robot got is the policy's prediction on its own view, re-anchored at its pose.
    let (policy, _, meta) = load(&model_dir()).unwrap();
    let observation = Observation::from_cloud(
        episode.frame_points(0),
        episode.frame_colors(0),
        pose,
        0.0,
        INSTRUCTION,
        policy.config(),
        3,
    );
    let prediction = Inference::new(&policy, meta.stats(), observation, 3)
        .and_then(Inference::finish)
        .unwrap();
    let first = received[0]["points"].as_array().unwrap();
    assert_eq!(first.len(), 9, "the robot's pose then 8 actions");
    let start = translation(&first[0]);
    for (a, b) in start.iter().zip(pose.translation.vector.iter()) {
        assert!((a - b).abs() < 1e-9, "starts at the robot: {start:?}");
    }
    for (k, point) in first.iter().enumerate().skip(1) {
        let expected = pose * pose_of(&prediction.ego[k - 1]);
        let got = translation(point);
        for (a, b) in got.iter().zip(expected.translation.vector.iter()) {
            assert!(
                (a - b).abs() < 1e-6,
                "action {k}: {got:?} against {expected:?}"
            );
        }
        let t = point["time_from_start"]["nanosec"].as_f64().unwrap() * 1e-9
            + point["time_from_start"]["sec"].as_f64().unwrap();
        assert!(
            (t - 0.15 * k as f64).abs() < 1e-6,
            "20 Hz slowed 3 times: {t}"
        );
    }
}

#[test]
fn an_episode_the_link_stops_is_recorded_and_the_drive_never_rearms() {
    let (server, done, robot) = robot_at_the_samples_start("world", true);
    let stop = AtomicBool::new(false);
    // Two seeded episodes: the first one's motion is e-stopped; the e-stop disarms the gate and
    // the drive does not arm it again, so the second one's first chunk is refused.
    let two = DriveOptions {
        episodes: Some(2),
        ..options(server.url())
    };
    let report: Value = serde_json::from_str(&drive::run(&two, &stop).unwrap()).unwrap();
    let episodes = report["episodes"].as_array().unwrap();
    assert_eq!(episodes.len(), 2, "{report}");
    assert_eq!(episodes[0]["seed"], 3, "{report}");
    assert_eq!(episodes[0]["chunks"], 1, "{report}");
    let first = episodes[0]["stopped"].as_str().unwrap();
    // The e-stop stops the motion, or refuses the chunk's gripper half that comes just after
    // (latched, or already released and so disarmed).
    assert!(
        first.contains("e-stop") || first.contains("disarmed"),
        "{report}"
    );
    assert_eq!(
        episodes[0]["progress"]["closest_m"], 0.05,
        "its progress is kept: {report}"
    );
    let second = episodes[1]["stopped"].as_str().unwrap();
    assert!(second.contains("disarmed"), "{report}");
    assert_eq!(report["succeeded"], 0);

    // With three in a row the run gives up, naming the last reason: armed at its start, its
    // first chunk is e-stopped, the next two are refused.
    let four = DriveOptions {
        episodes: Some(4),
        ..options(server.url())
    };
    let error = drive::run(&four, &stop).unwrap_err();
    done.store(true, Ordering::Relaxed);
    let reason = error.to_string();
    assert!(
        reason.contains("3 episodes in a row were stopped by the link")
            && reason.contains("disarmed"),
        "{reason}"
    );
    // Giving up does not lose the episodes that finished: their report comes with the reason.
    let AppError::DriveEnded { report, .. } = error else {
        panic!("not the report of an early end: {error:?}");
    };
    let report: Value = serde_json::from_str(&report).unwrap();
    let episodes = report["episodes"].as_array().unwrap();
    assert_eq!(episodes.len(), 3, "{report}");
    assert!(
        episodes.iter().all(|e| e["stopped"].is_string()),
        "{report}"
    );
    assert_eq!(report["episodes"][0]["seed"], 3, "{report}");
    assert_eq!(
        report["ended_early"].as_str(),
        Some(reason.as_str()),
        "{report}"
    );
    assert_eq!(
        robot.join().unwrap().len(),
        2,
        "only each run's first chunk reached the robot"
    );
}

#[test]
fn a_view_in_another_frame_than_the_robots_pose_is_refused_by_name() {
    let (server, done, robot) = robot_at_the_samples_start("camera", false);
    let stop = AtomicBool::new(false);
    let error = drive::run(&options(server.url()), &stop)
        .unwrap_err()
        .to_string();
    done.store(true, Ordering::Relaxed);
    assert!(robot.join().unwrap().is_empty(), "nothing was sent");
    assert!(
        error.contains("\"camera\"") && error.contains("\"world\""),
        "{error}"
    );
}
