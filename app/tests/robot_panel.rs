//! The Robot panel driven headlessly through `egui_kittest` against `umr robot`'s server with
//! its simulated robot: connect, preview the demonstration re-anchored at the robot, Execute,
//! Confirm, watch it run; Esc is the e-stop; a dropped server shows at once.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::time::{Duration, Instant};

use egui_kittest::Harness;
use egui_kittest::kittest::Queryable as _;
use umr_app::robot_server::{RobotServer, ServerConfig};
use umr_app::viewer::{ViewerApp, ViewerState};
use umr_core::geometry::se3;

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
