//! The robot link end to end: `umr robot`'s server on a free loopback port, driven by the app's
//! own client (`umr replay`), by a raw WebSocket client for the faults, and by roslibpy (in the
//! venv, `--ignored`). The soak is `robot_soak.rs`: a test binary of its own, so that its load
//! never delays these tests' heartbeats.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::float_cmp,
    clippy::needless_pass_by_value
)]

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

use serde_json::{Value, json};
use umr_app::commands::replay::{self, ReplayOptions};
use umr_app::robot_server::{RobotServer, ServerConfig};
use umr_core::geometry::Pose;
use umr_core::robot::messages::{EePoint, EeTrajectoryMsg, Header, PoseStamped, Stamp};
use umr_core::robot::topics;
use umr_tests::rosbridge_client::Raw;

fn server(config: ServerConfig) -> RobotServer {
    RobotServer::start(ServerConfig {
        listen: "127.0.0.1:0".parse().unwrap(),
        ..config
    })
    .unwrap()
}

fn sim_pose(server: &RobotServer) -> Pose {
    server.with_hub(|h| h.sim().unwrap().base_from_ee())
}

fn sample() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../assets/sample_lift.npz")
}

/// A trajectory from `start`: `points` steps of `step_m` along x, `dt_s` apart.
fn line(start: &Pose, points: usize, step_m: f64, dt_s: f64) -> Value {
    EeTrajectoryMsg {
        header: Header {
            stamp: Stamp { seconds: 0.0 },
            frame_id: "base".into(),
        },
        points: (0..=points)
            .map(|i| EePoint {
                time_s: dt_s * i as f64,
                pose: Pose::translation(step_m * i as f64, 0.0, 0.0) * start,
            })
            .collect(),
    }
    .to_json()
}

fn distance_m(a: &Pose, b: &Pose) -> f64 {
    (a.translation.vector - b.translation.vector).norm()
}

#[test]
fn the_app_client_previews_then_executes_the_sample_re_anchored_at_the_robot() {
    let server = server(ServerConfig::default());
    let start = sim_pose(&server);
    let options = ReplayOptions {
        file: sample(),
        url: server.url(),
        from: 0,
        steps: Some(10),
        time_scale: 4.0,
        confirm: false,
        token: None,
        timeout: Duration::from_secs(5),
        json: true,
    };
    let stop = AtomicBool::new(false);
    let preview: Value = serde_json::from_str(&replay::run(&options, &stop).unwrap()).unwrap();
    assert_eq!(preview["executed"], false);
    assert_eq!(preview["verdict"], "ok");
    assert_eq!(preview["points"], 11);
    assert_eq!(sim_pose(&server), start, "a preview moves nothing");

    let done: Value = serde_json::from_str(
        &replay::run(
            &ReplayOptions {
                confirm: true,
                ..options.clone()
            },
            &stop,
        )
        .unwrap(),
    )
    .unwrap();
    assert_eq!(done["executed"], true);
    assert!(done["end_error_m"].as_f64().unwrap() < 1e-3, "{done}");
    let end = sim_pose(&server);
    let planned: Vec<f64> = done["end_position_m"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert!(
        (end.translation.vector - nalgebra::Vector3::new(planned[0], planned[1], planned[2]))
            .norm()
            < 1e-3
    );
    assert!(distance_m(&end, &start) > 0.01, "the robot moved");
    assert!(
        !server.with_hub(|h| h.gate().armed()),
        "replay disarms at the end"
    );

    // Too fast at the demonstration's own speed: refused locally, nothing sent.
    let err = replay::run(
        &ReplayOptions {
            confirm: true,
            time_scale: 1.0,
            steps: None,
            ..options
        },
        &stop,
    )
    .unwrap_err();
    assert!(err.to_string().contains("exceeds the limit"), "{err}");
    assert_eq!(sim_pose(&server), end);
}

#[test]
fn a_replay_stopped_by_the_link_ends_with_the_servers_reason() {
    let server = server(ServerConfig::default());
    let url = server.url();
    let options = ReplayOptions {
        file: sample(),
        url: url.clone(),
        from: 0,
        steps: None,
        // Long enough (minutes) that the e-stop comes while it moves.
        time_scale: 20.0,
        confirm: true,
        token: None,
        timeout: Duration::from_secs(5),
        json: true,
    };
    let replaying = std::thread::spawn(move || {
        let stop = AtomicBool::new(false);
        replay::run(&options, &stop).map_err(|e| e.to_string())
    });
    let start = sim_pose(&server);
    let deadline = Instant::now() + Duration::from_secs(20);
    while distance_m(&sim_pose(&server), &start) < 1e-4 {
        assert!(
            Instant::now() < deadline,
            "the replay never moved the robot"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let mut c = Raw::connect(&url);
    assert_eq!(c.call(topics::ESTOP, json!({}))["values"]["success"], true);
    let err = replaying.join().unwrap().unwrap_err();
    assert!(err.contains("motion stopped: e-stop"), "{err}");
}

/// A scripted rosbridge server for one client: it reports `pose` on `/umr/ee_state`, grants
/// `/umr/arm`, and answers the gripper part of a trajectory with what a server says when an
/// e-stop lands between the two parts: the motion's stop, then the refusal, in one burst.
fn server_estopping_between_the_parts(pose: Pose) -> (String, std::thread::JoinHandle<()>) {
    use tungstenite::Message;
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let url = format!("ws://{}", listener.local_addr().unwrap());
    let state = json!({"op": "publish", "topic": topics::EE_STATE, "msg": PoseStamped {
        header: Header { stamp: Stamp { seconds: 0.0 }, frame_id: "base".into() },
        pose,
    }
    .to_json()})
    .to_string();
    let thread = std::thread::spawn(move || {
        let (stream, _) = listener.accept().unwrap();
        stream
            .set_read_timeout(Some(Duration::from_millis(10)))
            .unwrap();
        let mut ws = tungstenite::accept(stream).unwrap();
        let deadline = Instant::now() + Duration::from_secs(20);
        while Instant::now() < deadline {
            if ws.send(Message::text(state.clone())).is_err() {
                return;
            }
            let op: Value = match ws.read() {
                Ok(Message::Text(t)) => serde_json::from_str(t.as_str()).unwrap(),
                Ok(_) => continue,
                Err(tungstenite::Error::Io(e))
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                    ) =>
                {
                    continue;
                }
                Err(_) => return,
            };
            let replies = match (
                op["op"].as_str(),
                op["topic"].as_str(),
                op["service"].as_str(),
            ) {
                (Some("call_service"), _, Some(service)) => vec![json!({
                    "op": "service_response", "id": op["id"], "service": service,
                    "values": {"success": true, "message": ""}, "result": true,
                })],
                (Some("publish"), Some(topics::GRIPPER_TRAJECTORY), _) => vec![
                    json!({"op": "status", "level": "warning", "msg": "motion stopped: e-stop"}),
                    json!({"op": "status", "level": "error", "msg":
                        "refused /umr/gripper_trajectory: the e-stop is latched: nothing moves until /umr/clear_estop and /umr/arm"}),
                ],
                _ => Vec::new(),
            };
            for r in replies {
                ws.write(Message::text(r.to_string())).unwrap();
            }
            ws.flush().unwrap();
        }
    });
    (url, thread)
}

#[test]
fn a_stop_and_a_refusal_in_one_burst_end_the_replay_with_the_stop() {
    // Deterministic form of the race above: the e-stop lands after the end-effector part was
    // admitted and before the gripper part, so the stop and the refusal arrive together.
    let episode = umr_core::episode::npz::read_npz_file(&sample()).unwrap();
    let (url, robot) = server_estopping_between_the_parts(episode.world_from_ee()[0]);
    let options = ReplayOptions {
        file: sample(),
        url,
        from: 0,
        steps: Some(10),
        time_scale: 4.0,
        confirm: true,
        token: None,
        timeout: Duration::from_secs(5),
        json: true,
    };
    let err = replay::run(&options, &AtomicBool::new(false)).unwrap_err();
    assert!(
        err.to_string()
            .contains("the robot link: motion stopped: e-stop"),
        "{err}"
    );
    drop(robot);
}

#[test]
fn refused_commands_name_the_field_or_limit_and_move_nothing() {
    let server = server(ServerConfig::default());
    let start = sim_pose(&server);
    let mut c = Raw::connect(&server.url());
    c.beat();
    c.publish(topics::EE_TRAJECTORY, line(&start, 10, 0.001, 0.1));
    assert!(
        c.status_containing("disarmed").is_some(),
        "disarmed at start"
    );
    assert_eq!(
        c.call(topics::ARM, json!({"data": true}))["values"]["success"],
        true
    );

    let cases: [(String, &str); 6] = [
        (r#"{"op": "publish", "topic": "/umr/ee_trajectory", "msg": {"#.into(), "malformed JSON"),
        (
            json!({"op": "publish", "topic": topics::EE_TRAJECTORY, "msg": line(&start, 10, 0.001, 0.1)})
                .to_string()
                .replacen("\"x\":0.45,", "\"x\":NaN,", 1),
            "msg.points[0].transforms[0].translation.x: is NaN",
        ),
        (
            json!({"op": "publish", "topic": topics::EE_TRAJECTORY, "msg": line(&(Pose::translation(0.02, 0.0, 0.0) * start), 10, 0.001, 0.1)})
                .to_string(),
            "point 0 is 0.0200 m",
        ),
        (
            json!({"op": "publish", "topic": topics::EE_TRAJECTORY, "msg": line(&start, 10, 0.05, 0.1)}).to_string(),
            "point 1 (t = 0.100 s): speed 0.5000 m/s exceeds the limit 0.25 m/s",
        ),
        (r#"{"op": "fragment", "id": "f1", "data": "{", "num": 0, "total": 2}"#.into(), "fragments are not supported"),
        (r#"{"op": "subscribe", "topic": "/umr/ee_state", "compression": "cbor"}"#.into(), "only \"none\" is supported"),
    ];
    for (text, expected) in cases {
        c.beat();
        c.send_text(&text);
        let got = c.status_containing(expected);
        assert!(
            got.is_some(),
            "no status containing {expected:?} for {text}; saw {:?}",
            c.seen.iter().rev().take(3).collect::<Vec<_>>()
        );
    }
    std::thread::sleep(Duration::from_millis(100));
    assert_eq!(sim_pose(&server), start, "nothing refused moved the robot");
    assert!(c.alive(), "bad messages do not cost the connection");
    assert!(server.stats().refused >= 4);
}

#[test]
fn e_stop_halts_motion_and_latches_until_cleared() {
    let server = server(ServerConfig::default());
    let start = sim_pose(&server);
    let mut c = Raw::connect(&server.url());
    c.call(topics::ARM, json!({"data": true}));
    c.beat();
    c.publish(topics::EE_TRAJECTORY, line(&start, 40, 0.002, 0.05));
    for _ in 0..6 {
        std::thread::sleep(Duration::from_millis(40));
        c.beat();
    }
    let answer = c.call(topics::ESTOP, json!({}));
    assert_eq!(answer["values"]["success"], true);
    let halted = sim_pose(&server);
    assert!(distance_m(&halted, &start) > 0.005, "it was moving");
    for _ in 0..5 {
        std::thread::sleep(Duration::from_millis(40));
        c.beat();
    }
    assert_eq!(sim_pose(&server), halted, "no motion after the e-stop");
    assert_eq!(
        c.call(topics::ARM, json!({"data": true}))["values"]["success"],
        false,
        "latched"
    );
    c.call(topics::CLEAR_ESTOP, json!({}));
    assert!(
        !server.with_hub(|h| h.gate().armed()),
        "clearing leaves the robot disarmed"
    );
    assert_eq!(
        c.call(topics::ARM, json!({"data": true}))["values"]["success"],
        true
    );
}

#[test]
fn a_stopped_heartbeat_or_a_cut_connection_makes_the_robot_hold() {
    let server = server(ServerConfig::default());
    for cut_connection in [false, true] {
        let mut c = Raw::connect(&server.url());
        c.call(topics::ARM, json!({"data": true}));
        let start = sim_pose(&server);
        c.beat();
        c.publish(topics::EE_TRAJECTORY, line(&start, 40, 0.002, 0.05));
        for _ in 0..5 {
            std::thread::sleep(Duration::from_millis(40));
            c.beat();
        }
        let stops_before = server.stats().stops;
        let last_beat = Instant::now();
        if cut_connection {
            drop(c);
        }
        let mut held_after = None;
        while last_beat.elapsed() < Duration::from_secs(1) {
            if server.stats().stops > stops_before {
                held_after = Some(last_beat.elapsed());
                break;
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        let held_after = held_after.expect("the motion was stopped");
        let held = sim_pose(&server);
        assert!(distance_m(&held, &start) > 0.003, "it was moving");
        std::thread::sleep(Duration::from_millis(200));
        assert_eq!(sim_pose(&server), held, "the robot holds");
        println!(
            "cut connection {cut_connection}: stopped {} ms after the last heartbeat",
            held_after.as_millis()
        );
    }
}

#[test]
fn a_wrong_or_missing_token_is_refused_and_disconnected() {
    let server = server(ServerConfig {
        token: Some("s3cret".into()),
        ..ServerConfig::default()
    });
    let mut none = Raw::connect(&server.url());
    none.send(&json!({"op": "subscribe", "topic": topics::EE_STATE}));
    assert!(none.status_containing("authenticate first").is_some());
    assert!(
        none.wait(Duration::from_millis(500), |v| v["op"] == "publish")
            .is_none(),
        "nothing is sent to it"
    );

    let mut wrong = Raw::connect(&server.url());
    wrong.send(&json!({"op": "auth", "mac": "guess"}));
    assert!(wrong.status_containing("wrong token").is_some());
    assert!(!wrong.alive(), "closed after a wrong token");

    let mut right = Raw::connect(&server.url());
    right.send(&json!({"op": "auth", "mac": "s3cret"}));
    right.send(&json!({"op": "subscribe", "topic": topics::EE_STATE}));
    assert!(
        right
            .wait(Duration::from_secs(2), |v| v["topic"] == topics::EE_STATE)
            .is_some()
    );
}

#[test]
fn a_slow_consumer_costs_its_queue_length_and_keeps_the_newest() {
    let server = server(ServerConfig {
        simulate: false,
        ..ServerConfig::default()
    });
    let mut slow = Raw::connect(&server.url());
    slow.send(&json!({"op": "subscribe", "topic": "/bulk", "type": "std_msgs/msg/String", "queue_length": 5}));
    std::thread::sleep(Duration::from_millis(100));
    let mut fast = Raw::connect(&server.url());
    fast.send(&json!({"op": "advertise", "topic": "/bulk", "type": "std_msgs/msg/String"}));
    let payload = "x".repeat(64 * 1024);
    let total = 600;
    for i in 0..total {
        fast.send(
            &json!({"op": "publish", "topic": "/bulk", "msg": {"data": format!("{i} {payload}")}}),
        );
    }
    assert!(fast.alive());
    let dropped = server.stats().dropped;
    assert!(
        dropped > 0,
        "a consumer that does not read loses messages, not the server's memory"
    );
    let mut received = Vec::new();
    while let Some(v) = slow.wait(Duration::from_millis(500), |v| v["topic"] == "/bulk") {
        let data = v["msg"]["data"].as_str().unwrap();
        received.push(data.split(' ').next().unwrap().parse::<u64>().unwrap());
    }
    assert_eq!(received.last(), Some(&(total - 1)), "the newest is kept");
    assert!(received.windows(2).all(|w| w[0] < w[1]), "in order");
    assert_eq!(
        received.len() as u64 + dropped,
        total,
        "every message was either delivered or counted as dropped"
    );
}

#[test]
#[ignore = "needs the venv (roslibpy): scripts/check.sh runs it"]
fn roslibpy_conforms() {
    let python = std::env::var("UMR_PYTHON").unwrap_or_else(|_| "python3".into());
    let server = server(ServerConfig::default());
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("python/roslibpy_conformance.py");
    let out = std::process::Command::new(python)
        .arg(&script)
        .args(["--port", &server.local_addr().port().to_string()])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: Value = serde_json::from_str(stdout.trim()).unwrap();
    assert_eq!(report["service_sum"], 42);
    assert_eq!(report["ee_frame_id"], "base");
    assert!(
        (report["moved_y_m"].as_f64().unwrap() - 0.05).abs() < 1e-3,
        "{report}"
    );
    println!("{report}");
}
