//! The Robot panel driven headlessly through `egui_kittest` against `umr robot`'s server with
//! its simulated robot: connect, preview the demonstration re-anchored at the robot, Execute,
//! Confirm, watch it run; Esc is the e-stop; a dropped server shows at once. The policy on the
//! robot's view: a camera publishes `/umr/points`, the bundled policy's chunk is previewed,
//! confirmed, executed, and the next one is predicted from a newer view and put to Confirm.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use egui_kittest::Harness;
use egui_kittest::kittest::Queryable as _;
use serde_json::json;
use umr_app::robot_link::policy_chunk::{ChunkRequest, PolicyChunk, next_chunk};
use umr_app::robot_server::hub::SIM_FRAME;
use umr_app::robot_server::{RobotServer, ServerConfig};
use umr_app::viewer::{ViewerApp, ViewerState};
use umr_core::episode::npz::read_npz_file;
use umr_core::geometry::{Pose, se3};
use umr_core::policy::checkpoint::load;
use umr_core::robot::messages::{Header, Stamp};
use umr_core::robot::point_cloud::PointCloud;
use umr_core::robot::topics;

fn harness() -> Harness<'static, ViewerApp> {
    let mut state = ViewerState::default();
    assert!(state.open_path(&umr_app::sample::sample_path().unwrap()));
    Harness::builder()
        .with_size([1200.0, 1400.0])
        .build_ui_state(
            |ui, app: &mut ViewerApp| app.show(ui, None),
            ViewerApp::new(state),
        )
}

/// Step the UI until `done` holds (at most 20 s).
fn step_until(
    harness: &mut Harness<'static, ViewerApp>,
    what: &str,
    done: impl Fn(&ViewerApp) -> bool,
) {
    let start = Instant::now();
    while !done(harness.state()) {
        assert!(
            start.elapsed() < Duration::from_secs(20),
            "timed out waiting for {what}: {:?}",
            harness.state().robot_status()
        );
        harness.step();
        std::thread::sleep(Duration::from_millis(5));
    }
    harness.step();
}

#[test]
fn preview_then_confirm_then_execute_then_e_stop_then_a_dropped_link() {
    // This test is about the panel's flow; the heartbeat's timing is tested on the server
    // (tests/tests/robot_link.rs). A loaded CI machine can leave 100 ms between two UI steps.
    let server = RobotServer::start(ServerConfig {
        listen: "127.0.0.1:0".parse().unwrap(),
        heartbeat_timeout: Duration::from_secs(1),
        ..ServerConfig::default()
    })
    .unwrap();
    let start = server.with_hub(|h| h.sim().unwrap().base_from_ee());
    let mut harness = harness();
    harness.get_by_label("Robot").click();
    harness.run();
    harness
        .state_mut()
        .robot_panel_mut()
        .0
        .set_url(&server.url());
    harness.get_by_label("Connect").click();
    step_until(&mut harness, "the robot's state", |app| {
        let s = app.robot_status();
        s.position_m.is_some() && s.armed.is_some() && s.estopped.is_some()
    });
    harness.get_by_label_contains("armed no, e-stop no");
    // The live hand is drawn before any preview, on the demonstration's hand at this frame.
    harness.step();
    let connected = harness.state().state().robot_overlay().cloned().unwrap();
    assert!(connected.path.is_empty());
    let c = harness.state().state().episode().unwrap().world_from_ee()[0];
    assert!(se3::translation_distance_m(&connected.live.unwrap(), &c) < 1e-9);

    harness.get_by_label("Preview").click();
    // The click is handled in this frame; the overlay follows at the next.
    harness.step();
    harness.step();
    let status = harness.state().robot_status();
    assert_eq!(
        (status.preview_points, status.verdict.as_deref()),
        (Some(33), Some("ok")),
        "{status:?}"
    );
    harness.get_by_label_contains("safety check: ok");
    // Drawn through the anchor, the re-anchored path lies on the demonstration's own.
    let overlay = harness.state().state().robot_overlay().cloned().unwrap();
    let demo = harness
        .state()
        .state()
        .episode()
        .unwrap()
        .world_from_ee()
        .to_vec();
    for (k, pose) in overlay.path.iter().enumerate() {
        assert!(
            se3::translation_distance_m(pose, &demo[k]) < 1e-9,
            "ghost {k} off the demonstration"
        );
    }

    harness.get_by_label("Execute...").click();
    harness.step();
    harness.get_by_label_contains("Send 33 points over 3.20 s");
    std::thread::sleep(Duration::from_millis(100));
    assert_eq!(
        server.with_hub(|h| h.sim().unwrap().base_from_ee()),
        start,
        "nothing is sent before Confirm"
    );
    harness.get_by_label("Confirm").click();
    step_until(&mut harness, "the motion's end", |app| {
        app.robot_status().executed == 1
    });
    let end = server.with_hub(|h| h.sim().unwrap().base_from_ee());
    assert!(
        se3::translation_distance_m(&end, &start) > 0.01,
        "the robot moved"
    );
    let live = harness
        .state()
        .state()
        .robot_overlay()
        .unwrap()
        .live
        .unwrap();
    assert!(
        se3::translation_distance_m(&live, overlay.path.last().unwrap()) < 2e-3,
        "it followed the previewed path"
    );

    teleop_up_then_nudge(&mut harness, &server);

    // Esc latches the e-stop.
    harness.key_press(egui::Key::Escape);
    step_until(&mut harness, "the e-stop", |app| {
        app.robot_status().estopped == Some(true)
    });
    assert!(server.with_hub(|h| h.gate().estopped()));

    drop(server);
    step_until(&mut harness, "the drop", |app| {
        app.robot_status()
            .link
            .is_some_and(|l| l.starts_with("closed"))
    });
    harness.get_by_label_contains("disconnected");
}

/// Teleop: a target 5 cm up (the default offset), then I moves it 1 cm along x, sent at once.
fn teleop_up_then_nudge(harness: &mut Harness<'static, ViewerApp>, server: &RobotServer) {
    // The trajectory's last millimetre may still be under way on the server's clock.
    let start = Instant::now();
    while server.with_hub(|h| h.sim().unwrap().moving()) {
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "the robot did not settle"
        );
        harness.step();
        std::thread::sleep(Duration::from_millis(5));
    }
    harness.get_by_label("Teleop").click();
    harness.step();
    harness.get_by_label("Preview").click();
    harness.step();
    harness.get_by_label("Execute...").click();
    harness.step();
    harness.get_by_label("Confirm").click();
    let here = || server.with_hub(|h| h.sim().unwrap().base_from_ee().translation.vector);
    let before = here();
    let up = before + nalgebra::Vector3::new(0.0, 0.0, 0.05);
    // The offset is from the hand's pose as the panel last heard it, which may trail the server's
    // by a message: within a millimetre of 5 cm up.
    let start = Instant::now();
    while (here() - up).norm() > 1e-3 || server.with_hub(|h| h.sim().unwrap().moving()) {
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "teleop did not reach {up:?}: {:?}",
            here()
        );
        harness.step();
        std::thread::sleep(Duration::from_millis(5));
    }
    let reached = here();
    harness.key_press(egui::Key::I);
    let over = reached + nalgebra::Vector3::new(0.01, 0.0, 0.0);
    let start = Instant::now();
    while (here() - over).norm() > 1e-6 {
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "the nudge did not arrive: {:?}",
            here()
        );
        harness.step();
        std::thread::sleep(Duration::from_millis(5));
    }
    harness.get_by_label("Stop").click();
    harness.step();
}

/// A robot's camera beside the simulated robot: the sample's first frame, moved so that its
/// hand lies on the robot's, published on `/umr/points` in the robot's frame every 100 ms.
fn camera(url: &str, base_from_ee: Pose, done: Arc<AtomicBool>) -> std::thread::JoinHandle<()> {
    let episode = read_npz_file(&umr_app::sample::sample_path().unwrap()).unwrap();
    let base_from_world = base_from_ee * episode.world_from_ee()[0].inverse();
    let points: Vec<[f32; 3]> = episode
        .frame_points(0)
        .iter()
        .map(|p| {
            let q = base_from_world * nalgebra::Point3::new(p[0], p[1], p[2]).cast::<f64>();
            [q.x as f32, q.y as f32, q.z as f32]
        })
        .collect();
    let cloud = PointCloud {
        header: Header {
            stamp: Stamp { seconds: 0.0 },
            frame_id: SIM_FRAME.to_owned(),
        },
        points,
        colors: episode.frame_colors(0).map(<[[u8; 3]]>::to_vec),
    }
    .to_json();
    let (mut socket, _) = tungstenite::connect(url).unwrap();
    let send = |socket: &mut tungstenite::WebSocket<_>, op: serde_json::Value| {
        socket
            .send(tungstenite::Message::text(op.to_string()))
            .unwrap();
    };
    send(
        &mut socket,
        json!({"op": "advertise", "topic": topics::POINTS, "type": topics::POINT_CLOUD2}),
    );
    std::thread::spawn(move || {
        while !done.load(Ordering::Relaxed) {
            send(
                &mut socket,
                json!({"op": "publish", "topic": topics::POINTS, "msg": cloud}),
            );
            std::thread::sleep(Duration::from_millis(100));
        }
    })
}

/// The bundled policy's chunk on the robot's latest view as the panel makes it (28 actions,
/// six times slower, seed 0, gripper open, the open demonstration's instruction).
fn direct_prediction(harness: &mut Harness<'static, ViewerApp>) -> PolicyChunk {
    let (policy, _, meta) =
        load(&std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/policy")).unwrap();
    let robot_state = harness
        .state_mut()
        .robot_panel_mut()
        .0
        .robot_state()
        .unwrap();
    let instruction = harness
        .state()
        .state()
        .episode()
        .unwrap()
        .instruction()
        .unwrap_or_default()
        .to_owned();
    next_chunk(
        &robot_state,
        &policy,
        meta.stats(),
        &ChunkRequest {
            instruction: &instruction,
            gripper_command: 0.0,
            execute: 28,
            time_scale: 6.0,
            seed: 0,
        },
    )
    .unwrap()
}

#[test]
fn the_policy_on_the_robots_view_is_previewed_confirmed_and_followed_by_the_next_chunk() {
    let server = RobotServer::start(ServerConfig {
        listen: "127.0.0.1:0".parse().unwrap(),
        heartbeat_timeout: Duration::from_secs(1),
        ..ServerConfig::default()
    })
    .unwrap();
    let home = server.with_hub(|h| h.sim().unwrap().base_from_ee());
    let done = Arc::new(AtomicBool::new(false));
    let camera = camera(&server.url(), home, Arc::clone(&done));
    let mut harness = harness();
    harness.get_by_label("Policy").click();
    harness.run();
    assert!(harness.state().policy_status().loaded);
    harness.get_by_label("Robot").click();
    harness.run();
    {
        let panel = harness.state_mut().robot_panel_mut().0;
        panel.set_url(&server.url());
        // The policy's chunk is not smoothed: slowed down, it stays inside the default limits.
        panel.set_time_scale(6.0);
    }
    harness.get_by_label("Connect").click();
    step_until(&mut harness, "the robot's pose", |app| {
        app.robot_status().position_m.is_some()
    });
    harness.get_by_label("Policy on the robot's view").click();
    step_until(&mut harness, "the robot's view", |app| {
        app.robot_status().view_points.is_some()
    });
    harness.get_by_label_contains("view: ");

    harness.get_by_label("Preview").click();
    harness.step();
    harness.step();
    let status = harness.state().robot_status();
    assert_eq!(
        (status.preview_points, status.verdict.as_deref()),
        (Some(29), Some("ok")),
        "{status:?}"
    );
    // The preview is the policy's first 28 actions on this view, re-anchored at the robot:
    // the same as a prediction made here on the same observation.
    let expected = direct_prediction(&mut harness);
    let overlay = harness.state().state().robot_overlay().cloned().unwrap();
    assert_eq!(overlay.path.len(), expected.trajectory.points.len());
    for (drawn, planned) in overlay.path.iter().zip(&expected.trajectory.points) {
        assert!(se3::translation_distance_m(drawn, &planned.base_from_ee) < 1e-9);
    }
    // The robot's view is drawn with it.
    assert_eq!(overlay.view.len(), status.view_points.unwrap());

    harness.get_by_label("Execute...").click();
    harness.step();
    std::thread::sleep(Duration::from_millis(100));
    assert_eq!(
        server.with_hub(|h| h.sim().unwrap().base_from_ee()),
        home,
        "nothing is sent before Confirm"
    );
    harness.get_by_label("Confirm").click();
    step_until(&mut harness, "the chunk's end", |app| {
        app.robot_status().live_chunks == 1
    });
    let moved = server.with_hub(|h| h.sim().unwrap().base_from_ee());
    assert!(
        se3::translation_distance_m(&moved, &home) > 1e-3,
        "the robot moved"
    );
    // The next chunk comes from a view taken after this one, and waits for Confirm.
    step_until(&mut harness, "the next chunk's Confirm", |app| {
        app.robot_status().confirming
    });
    let next = harness.state().state().robot_overlay().cloned().unwrap();
    assert!(
        se3::translation_distance_m(&next.path[0], &moved) < 1e-6,
        "the next chunk starts where the robot is"
    );
    harness.get_by_label("Cancel").click();
    harness.step();
    assert!(!harness.state().robot_status().confirming);
    done.store(true, Ordering::Relaxed);
    camera.join().unwrap();
}
