//! The viewer UI driven headlessly through `egui_kittest` (AccessKit): open the bundled sample,
//! step frames with the keyboard and the buttons, toggle the frame switch, and show a bad file's
//! error while keeping the open episode.

// Exact float comparisons are deliberate: unmoved points are bit-identical copies.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::float_cmp,
    clippy::cast_sign_loss,
    clippy::cast_possible_truncation
)]

use egui_kittest::Harness;
use egui_kittest::kittest::Queryable as _;
use umr_app::render::offscreen::ViewFrame;
use umr_app::viewer::{ViewerApp, ViewerState};
use umr_core::geometry::se3;
use umr_core::policy::flow_matching::EULER_STEPS;

fn harness() -> Harness<'static, ViewerApp> {
    harness_of(&umr_app::sample::sample_path().unwrap(), 800.0)
}

/// The viewer on the episode at `path`, in a window 1200 px wide and `height_px` high.
fn harness_of(path: &std::path::Path, height_px: f32) -> Harness<'static, ViewerApp> {
    let mut state = ViewerState::default();
    assert!(state.open_path(path));
    Harness::builder()
        .with_size([1200.0, height_px])
        .build_ui_state(
            |ui, app: &mut ViewerApp| app.show(ui, None),
            ViewerApp::new(state),
        )
}

/// Clicks "Compute foreground" and steps the UI until the native job has finished.
fn run_foreground_job(harness: &mut Harness<'static, ViewerApp>) {
    harness.get_by_label("Compute foreground").click();
    let started = std::time::Instant::now();
    loop {
        harness.step();
        if harness.state().segmentation_progress().is_none() {
            break;
        }
        assert!(
            started.elapsed() < std::time::Duration::from_mins(5),
            "segmentation did not finish"
        );
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    harness.run();
}

#[test]
fn stepping_frames_with_keys_and_buttons() {
    let mut harness = harness();
    harness.run();
    assert_eq!(harness.state().state().frame(), 0);
    harness.key_press(egui::Key::ArrowRight);
    harness.run();
    harness.key_press(egui::Key::ArrowRight);
    harness.run();
    assert_eq!(harness.state().state().frame(), 2);
    harness.get_by_label(">").click();
    harness.run();
    assert_eq!(harness.state().state().frame(), 3);
    harness.key_press(egui::Key::ArrowLeft);
    harness.run();
    assert_eq!(harness.state().state().frame(), 2);
    // The chunk follows the frame, and its residual is shown.
    assert_eq!(harness.state().state().chunk().unwrap().frame, 2);
    harness.get_by_label_contains("conjugation residual");
    // Stepping back past frame 0 stays at 0.
    for _ in 0..5 {
        harness.key_press(egui::Key::ArrowLeft);
        harness.run();
    }
    assert_eq!(harness.state().state().frame(), 0);
}

#[test]
fn frame_switch_and_playback() {
    let mut harness = harness();
    harness.run();
    harness.get_by_label("Ego frame E_t (else world W)").click();
    harness.run();
    assert_eq!(harness.state().state().view(), ViewFrame::Ego);
    harness.get_by_label("Ego frame E_t (else world W)").click();
    harness.run();
    assert_eq!(harness.state().state().view(), ViewFrame::World);
    harness.get_by_label("Play").click();
    harness.run_steps(1);
    assert!(harness.state().state().playing());
    // Playback follows the recorded timestamps: 0.5 s at 20 Hz is 10 frames.
    harness.state_mut().state_mut().tick(0.5);
    assert_eq!(harness.state().state().frame(), 10);
    harness.key_press(egui::Key::Space);
    harness.run_steps(1);
    assert!(!harness.state().state().playing());
}

#[test]
fn files_from_the_inbox_open_in_the_next_frame_and_bad_ones_keep_the_episode() {
    // What the browser page does: hand bytes over between frames.
    let mut harness = harness();
    harness.run();
    let inbox = harness.state().inbox();
    let sample = std::fs::read(umr_app::sample::sample_path().unwrap()).unwrap();
    let mut damaged = sample.clone();
    let middle = damaged.len() / 2;
    for byte in &mut damaged[middle..middle + 64] {
        *byte ^= 0x5a;
    }
    harness.state_mut().state_mut().set_frame(7);
    inbox.push("damaged.npz", Ok(damaged));
    harness.run();
    let state = harness.state().state();
    assert!(state.error().unwrap().starts_with("damaged.npz: "));
    assert_eq!((state.frames(), state.frame()), (222, 7));
    harness.get_by_label_contains("damaged.npz");
    inbox.push(
        "unreadable.npz",
        Err(umr_app::viewer::inbox::ReadError(
            "permission denied".into(),
        )),
    );
    harness.run();
    assert_eq!(
        harness.state().state().error(),
        Some("unreadable.npz: cannot read the file: permission denied")
    );
    // A good file opens at frame 0 and clears the error.
    inbox.push("again.npz", Ok(sample));
    harness.run();
    let state = harness.state().state();
    assert_eq!((state.source(), state.frame()), ("again.npz", 0));
    assert!(state.error().is_none());
    // Without a GPU the 3D view draws nothing, and says so.
    assert!(harness.state().last_render().is_none());
    assert!(
        harness
            .state()
            .view_rect()
            .is_some_and(|r| r.width() > 100.0)
    );
}

#[test]
fn a_bad_file_shows_an_error_and_keeps_the_episode() {
    let mut harness = harness();
    harness.run();
    harness.state_mut().state_mut().set_frame(5);
    assert!(
        !harness
            .state_mut()
            .state_mut()
            .open_path(std::path::Path::new("/nonexistent/broken.npz"))
    );
    harness.run();
    harness.get_by_label_contains("/nonexistent/broken.npz");
    assert_eq!(harness.state().state().frames(), 222);
    assert_eq!(harness.state().state().frame(), 5);
    harness.get_by_label("Dismiss").click();
    harness.run();
    assert!(harness.state().state().error().is_none());
    // The horizon slider's value reaches the chunk.
    harness.state_mut().state_mut().set_horizon(8);
    assert_eq!(
        harness
            .state()
            .state()
            .chunk()
            .unwrap()
            .ego_trajectory
            .len(),
        8
    );
}

#[test]
fn hovering_picks_the_point_under_the_pointer() {
    use umr_app::render::camera::project_to_pixel;
    use umr_app::viewer::picking::pick_point;
    use umr_app::viewer::view3d::view_clip_from_world;
    let mut state = ViewerState::default();
    assert!(state.open_path(&umr_app::sample::sample_path().unwrap()));
    state.set_frame(50);
    let size = [800, 600];
    let clip = view_clip_from_world(&state, size);
    let episode = state.episode().cloned().unwrap();
    let target = episode.frame_points(50)[123];
    let world = nalgebra::Point3::new(
        f64::from(target[0]),
        f64::from(target[1]),
        f64::from(target[2]),
    );
    let (c, r) = project_to_pixel(&clip, &world, size[0], size[1]).unwrap();
    let (i, p) = pick_point(&state, size, [c, r], 8.0).unwrap();
    // The picked point projects onto the same pixel (it is 123 or one drawn at the same place).
    let picked = nalgebra::Point3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]));
    let (pc, pr) = project_to_pixel(&clip, &picked, size[0], size[1]).unwrap();
    assert!(
        (pc - c).hypot(pr - r) < 1e-6 || i == 123,
        "picked {i} at ({pc}, {pr}) for ({c}, {r})"
    );
    // Far from every point there is nothing to pick.
    assert!(pick_point(&state, size, [-500.0, -500.0], 8.0).is_none());
}

#[test]
fn world_flow_ghosts_land_on_the_recorded_future_of_a_held_object() {
    use umr_app::render::scene::{FLOW_COLOR, FUTURE_COLOR, OverlayOptions, overlay};
    let mut state = ViewerState::default();
    assert!(state.open_path(&umr_app::sample::sample_path().unwrap()));
    // The frame inside a grasp where the end-effector travels furthest over k = 16.
    let episode = state.episode().cloned().unwrap();
    let (g, poses) = (episode.gripper(), episode.world_from_ee());
    let frame = (0..episode.frames() - 16)
        .filter(|&t| g[t] >= 0.5 && g[t + 16] >= 0.5)
        .max_by(|&a, &b| {
            let d =
                |t: usize| (poses[t + 16].translation.vector - poses[t].translation.vector).norm();
            d(a).total_cmp(&d(b))
        })
        .unwrap();
    state.set_frame(frame);
    let chunk = state.chunk().cloned().unwrap();
    let options = OverlayOptions {
        ghost_ks: vec![16],
        foreground_radius_m: 0.1,
        grid: false,
    };
    let overlay = overlay(&episode, &chunk, &options);
    let centroid = |color: [u8; 4]| {
        let pts: Vec<_> = overlay.ghosts.iter().filter(|g| g.color == color).collect();
        assert!(!pts.is_empty());
        let n = pts.len() as f64;
        let s = pts.iter().fold([0.0; 3], |a, g| {
            [
                a[0] + f64::from(g.position[0]),
                a[1] + f64::from(g.position[1]),
                a[2] + f64::from(g.position[2]),
            ]
        });
        nalgebra::Vector3::new(s[0] / n, s[1] / n, s[2] / n)
    };
    let ghost = centroid(FLOW_COLOR);
    let future = centroid(FUTURE_COLOR);
    let start: nalgebra::Vector3<f64> = {
        let pts = episode.frame_points(frame);
        let fg = umr_core::episode::foreground::flow_points(&episode, frame, 0.1);
        fg.iter().fold(nalgebra::Vector3::zeros(), |a, &i| {
            a + nalgebra::Vector3::new(
                f64::from(pts[i][0]),
                f64::from(pts[i][1]),
                f64::from(pts[i][2]),
            )
        }) / fg.len() as f64
    };
    // The object moved, and World Flow predicts where to: closer to the future than to the start.
    let moved = (future - start).norm();
    assert!(moved > 0.01, "the held object barely moved ({moved} m)");
    assert!(
        (ghost - future).norm() < 0.5 * moved,
        "ghost {ghost:?} vs future {future:?} (moved {moved} m)"
    );
}

#[test]
fn layer_colouring_offers_the_labels_layer_and_a_threshold() {
    let mut harness = harness();
    harness.run();
    harness.get_by_label("Layer").click();
    harness.run();
    assert_eq!(
        harness.state().state().color_mode(),
        umr_app::render::scene::ColorMode::Layer
    );
    assert!(
        harness
            .query_all_by_label_contains("score threshold")
            .next()
            .is_some()
    );
    harness.get_by_label("layer");
    let state = harness.state().state();
    let episode = state.episode().unwrap();
    let layer = umr_app::render::scene::coloring_layer(episode, state.layer_coloring()).unwrap();
    assert_eq!(layer.name, "labels");
}

#[test]
fn hovering_a_triad_picks_the_ego_trajectory_pose() {
    use umr_app::render::camera::project_to_pixel;
    use umr_app::viewer::picking::pick_triad;
    use umr_app::viewer::view3d::view_clip_from_world;
    let mut state = ViewerState::default();
    assert!(state.open_path(&umr_app::sample::sample_path().unwrap()));
    state.set_frame(60);
    state.set_recording_camera(false);
    let size = [800, 600];
    let clip = view_clip_from_world(&state, size);
    let chunk = state.chunk().cloned().unwrap();
    let c = chunk.world_from_ee;
    let (col, row) =
        project_to_pixel(&clip, &(c * nalgebra::Point3::origin()), size[0], size[1]).unwrap();
    let (k, pose) = pick_triad(&state, size, [col, row], 10.0).unwrap();
    // The pointer is on C; C or an Ego Trajectory pose drawn at the same pixel is picked.
    let (pc, pr) = project_to_pixel(
        &clip,
        &(pose * nalgebra::Point3::origin()),
        size[0],
        size[1],
    )
    .unwrap();
    assert!((pc - col).hypot(pr - row) <= 10.0, "k = {k}");
    assert!(pick_triad(&state, size, [-100.0, -100.0], 10.0).is_none());
}

#[test]
fn computing_the_foreground_adds_the_layers_and_colours_by_q() {
    let mut harness = harness();
    harness.run();
    harness.state_mut().state_mut().set_frame(30);
    run_foreground_job(&mut harness);
    let state = harness.state().state();
    let episode = state.episode().unwrap();
    for layer in ["foreground", "cue_mov", "cue_app", "cue_con", "cue_sweep"] {
        assert!(episode.layer(layer).is_some(), "no {layer} layer");
    }
    // The view stays where it was and now colours by q.
    assert_eq!(state.frame(), 30);
    assert_eq!(state.color_mode(), umr_app::render::scene::ColorMode::Layer);
    assert_eq!(state.layer_coloring().name.as_deref(), Some("foreground"));
    harness.get_by_label_contains("foreground computed");
    harness.get_by_label("foreground only").click();
    harness.run();
    assert!(harness.state().state().layer_coloring().foreground_only);
}

#[test]
fn a_running_segmentation_can_be_cancelled() {
    let mut harness = harness();
    harness.run();
    harness.get_by_label("Compute foreground").click();
    harness.step();
    harness.step();
    harness.get_by_label("Cancel").click();
    let started = std::time::Instant::now();
    while harness.state().segmentation_progress().is_some() {
        harness.step();
        assert!(started.elapsed() < std::time::Duration::from_mins(1));
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    harness.run();
    harness.get_by_label_contains("cancelled");
    assert!(
        harness
            .state()
            .state()
            .episode()
            .unwrap()
            .layer("cue_mov")
            .is_none()
    );
}

#[test]
fn des_panel_analyses_samples_previews_and_goes_back_to_the_source() {
    let mut harness = harness();
    harness.run();
    let source = harness.state().state().episode().cloned().unwrap();
    harness.get_by_label("Analyse scene").click();
    harness.run();
    harness.get_by_label_contains("1 object(s)");
    harness.get_by_label_contains("grasp[");
    assert!(!harness.state().des_panel().stages().is_empty());
    harness.get_by_label("Sample").click();
    harness.run();
    // The 3D view now shows the edited episode: moved points and end-effector poses, the
    // same frames; the chunk follows the edited poses.
    let edited = harness.state().state().episode().cloned().unwrap();
    assert!(harness.state().des_panel().showing_edited());
    assert_eq!(edited.frames(), source.frames());
    assert_ne!(edited.points(), source.points());
    assert_ne!(edited.world_from_ee(), source.world_from_ee());
    let p = harness.state().des_panel().perturbations()[0];
    assert!(p.offset_u_m != 0.0 || p.offset_v_m != 0.0 || p.yaw_rad != 0.0);
    // The original is ghosted under the edit: its path, its pose, and the points it moved.
    let reference = harness.state().state().reference().cloned().unwrap();
    let chunk = harness.state().state().chunk().cloned().unwrap();
    let options = umr_app::render::scene::OverlayOptions::default();
    let plain = umr_app::render::scene::overlay(&edited, &chunk, &options);
    let ghosted = umr_app::render::scene::overlay_with_extras(
        &edited,
        &chunk,
        &options,
        &umr_app::render::scene::OverlayExtras {
            reference: Some(&reference),
            gizmo: None,
            policy: None,
            robot: None,
        },
    );
    let t = chunk.frame;
    let moved = (0..edited.points_per_frame())
        .filter(|&i| edited.frame_points(t)[i] != reference.frame_points(t)[i])
        .count();
    assert!(moved > 0);
    assert_eq!(ghosted.ghosts.len(), plain.ghosts.len() + moved);
    assert_eq!(
        ghosted.lines.len(),
        plain.lines.len() + 2 * (edited.frames() - 1) + 6
    );
    // Back to the source, exactly.
    harness.get_by_label("show edited").click();
    harness.run();
    let back = harness.state().state().episode().cloned().unwrap();
    assert!(!harness.state().des_panel().showing_edited());
    assert!(harness.state().state().reference().is_none());
    assert_eq!(back.points(), source.points());
    assert_eq!(back.world_from_ee(), source.world_from_ee());
}

#[test]
fn des_gizmo_drags_the_object_in_the_table_plane_and_turns_it_with_shift() {
    use umr_app::render::camera::project_to_pixel;
    use umr_app::viewer::picking::pointer_on_plane;
    use umr_app::viewer::view3d::view_clip_from_world;
    let mut harness = harness();
    harness.run();
    harness.get_by_label("Analyse scene").click();
    harness.run();
    harness
        .get_by_label("drag in the view moves the object")
        .click();
    harness.run();
    assert!(harness.state().state().gizmo().is_some());
    let centre = harness.state().des_panel().gizmo_centre().unwrap();
    let normal = harness.state().des_panel().gizmo_normal().unwrap();
    // The pointer ray meets the table plane where the point projects from.
    let rect = harness.state().view_rect().unwrap();
    let ppp = harness.ctx.pixels_per_point();
    let px = [
        (rect.width() * ppp).round() as u32,
        (rect.height() * ppp).round() as u32,
    ];
    let clip = view_clip_from_world(harness.state().state(), px);
    let (c, r) = project_to_pixel(&clip, &nalgebra::Point3::from(centre), px[0], px[1]).unwrap();
    let back = pointer_on_plane(harness.state().state(), px, [c, r], &centre, &normal).unwrap();
    assert!((back - centre).norm() < 1e-6, "{}", (back - centre).norm());
    // Drag from the object's pixel 60 points to the right.
    let start = rect.min + egui::vec2(c as f32, r as f32) / ppp;
    let end = start + egui::vec2(60.0, 0.0);
    let camera_before = *harness.state().state().camera();
    let press = |pos, pressed| egui::Event::PointerButton {
        pos,
        button: egui::PointerButton::Primary,
        pressed,
        modifiers: egui::Modifiers::NONE,
    };
    harness
        .input_mut()
        .events
        .push(egui::Event::PointerMoved(start));
    harness.input_mut().events.push(press(start, true));
    harness.step();
    for k in 1..=6 {
        let pos = start + (end - start) * (k as f32 / 6.0);
        harness
            .input_mut()
            .events
            .push(egui::Event::PointerMoved(pos));
        harness.step();
    }
    harness.input_mut().events.push(press(end, false));
    harness.run();
    let p = harness.state().des_panel().perturbations()[0];
    let moved = (p.offset_u_m.powi(2) + p.offset_v_m.powi(2)).sqrt();
    assert!(moved > 0.01, "{p:?}");
    assert_eq!(p.yaw_rad, 0.0);
    // The camera did not orbit; the preview shows the edit.
    assert_eq!(
        harness.state().state().camera().yaw_rad,
        camera_before.yaw_rad
    );
    assert!(harness.state().des_panel().showing_edited());
    let after = harness.state().des_panel().gizmo_centre().unwrap();
    assert!((after - centre).norm() > 0.01);
    // A turn of a quarter about the centre (what Shift+drag does) sets the yaw, not the offset.
    let (des, state) = harness.state_mut().des_panel_mut();
    let gizmo = state.gizmo().cloned().unwrap();
    let [u, v] = gizmo.axes;
    let (from, to) = (after + u * 0.05, after + v * 0.05);
    des.drag(state, &from, &to, true);
    let turned = des.perturbations()[0];
    assert!(
        (turned.yaw_rad - std::f64::consts::FRAC_PI_2).abs() < 1e-9,
        "{turned:?}"
    );
    assert_eq!(turned.offset_u_m, p.offset_u_m);
}

#[test]
fn des_export_writes_the_analysed_episode_with_layers_computed_in_the_viewer() {
    // A label-free copy of the sample on disk: DES can only analyse it once the viewer has
    // computed its foreground, which is never saved; the export must carry that layer.
    let tmp = tempfile::tempdir().unwrap();
    let source = tmp.path().join("bare.npz");
    let sample =
        umr_core::episode::read_npz_file(&umr_app::sample::sample_path().unwrap()).unwrap();
    let mut parts = sample.into_parts();
    parts.layers.clear();
    let bare = umr_core::episode::Episode::new(parts).unwrap();
    umr_core::episode::write_npz_file(&source, &bare, umr_core::episode::Compression::Stored)
        .unwrap();
    // Tall enough that the side panel shows the Export button without scrolling.
    let mut harness = harness_of(&source, 1200.0);
    harness.run();
    run_foreground_job(&mut harness);
    harness.get_by_label("Analyse scene").click();
    harness.run();
    harness.get_by_label_contains("object(s)");
    harness.get_by_label("Export").click();
    let folder = tmp.path().join("bare_des");
    let started = std::time::Instant::now();
    while harness.query_by_label_contains("exported").is_none() {
        harness.step();
        assert!(
            started.elapsed() < std::time::Duration::from_mins(5),
            "no export"
        );
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(folder.join("des.json")).unwrap()).unwrap();
    assert_eq!(report["source"], source.display().to_string());
    let episodes = report["episodes"].as_array().unwrap();
    assert_eq!(episodes.len(), 10);
    let first = umr_core::episode::read_npz_file(&folder.join("bare_des_0.npz")).unwrap();
    assert!(first.layer("foreground").is_some());
    assert_ne!(first.points(), bare.points());
    // The source on disk is as it was.
    assert!(
        umr_core::episode::read_npz_file(&source)
            .unwrap()
            .layer("foreground")
            .is_none()
    );
}

#[test]
fn des_panel_lists_each_object_with_its_role() {
    // The robosuite scene of a cube placed on a second cube, with its truth labels as a layer.
    let data = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/data");
    let episode = umr_core::episode::read_npz_file(&data.join("stackon_s23_e00.npz")).unwrap();
    let truth = umr_core::episode::truth::Truth::read_file(
        &data.join("stackon_s23_e00.truth.npz"),
        episode.frames(),
        episode.points_per_frame(),
    )
    .unwrap();
    let mut labelled = episode.clone();
    labelled
        .set_layer(umr_core::episode::Layer {
            name: "labels".into(),
            array: umr_core::episode::npy::NpyArray {
                shape: vec![episode.frames(), episode.points_per_frame()],
                data: umr_core::episode::npy::ArrayData::I64(truth.labels),
            },
        })
        .unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let source = tmp.path().join("stackon.npz");
    umr_core::episode::write_npz_file(&source, &labelled, umr_core::episode::Compression::Stored)
        .unwrap();
    let mut harness = harness_of(&source, 800.0);
    harness.run();
    harness.get_by_label("Analyse scene").click();
    harness.run();
    harness.get_by_label_contains("2 object(s)");
    harness.get_by_label_contains("carried (");
    harness.get_by_label_contains("place_target (");
    // The place stage belongs to the target, not to the table.
    harness.get_by_label_contains("place[");
}

/// Predict while playing (the Policy panel's checkpoint loaded, the sample open).
fn predict_while_playing_spreads_each_prediction_over_frames(
    harness: &mut Harness<'static, ViewerApp>,
) {
    // Predict while playing: a prediction at each new frame, spread over frames (the encoders
    // in the first, then one Euler step per frame); frames that passed meanwhile are counted
    // as skipped, and the next prediction starts at the frame then shown.
    harness.get_by_label("Predict while playing").click();
    harness.run();
    let state = harness.state_mut().state_mut();
    state.set_frame(100);
    state.set_playing(true);
    let (panel, state) = harness.state_mut().policy_panel_mut();
    let mut ticks = 0;
    panel.tick(state);
    ticks += 1;
    while panel.status().pending {
        state.set_frame(state.frame() + 1);
        panel.tick(state);
        ticks += 1;
    }
    assert_eq!(
        ticks,
        1 + EULER_STEPS,
        "the encoders, then one step per frame"
    );
    let status = panel.status();
    assert_eq!((status.frame, status.played), (Some(100), (1, 0)));
    // The shown chunk is the one Predict computes at once at that frame.
    let spread = harness.state().state().policy_overlay().cloned().unwrap();
    let state = harness.state_mut().state_mut();
    state.set_playing(false);
    state.set_frame(100);
    let (panel, state) = harness.state_mut().policy_panel_mut();
    panel.clear(state);
    panel.run_to_end(state);
    let at_once = harness.state().state().policy_overlay().cloned().unwrap();
    assert_eq!(spread.ego_in_world.len(), at_once.ego_in_world.len());
    for (a, b) in spread.ego_in_world.iter().zip(&at_once.ego_in_world) {
        assert!(se3::translation_distance_m(a, b) < 1e-9);
    }
    // Playing on from frame 110: frames 101 .. 109 went by while the first prediction ran.
    let state = harness.state_mut().state_mut();
    state.set_frame(110);
    state.set_playing(true);
    let (panel, state) = harness.state_mut().policy_panel_mut();
    panel.tick(state);
    while panel.status().pending {
        panel.tick(state);
    }
    let status = harness.state().policy_status();
    assert_eq!(status.frame, Some(110));
    assert_eq!(status.played, (2, 9));
    assert!(status.longest_frame_ms.is_some());
}

#[test]
fn policy_panel_loads_the_bundled_checkpoint_when_opened_steps_the_flow_and_draws_both_streams() {
    let mut harness = harness();
    harness.run();
    assert!(!harness.state().policy_status().loaded);
    harness.get_by_label("Policy").click();
    harness.run();
    let error = harness
        .state_mut()
        .policy_panel_mut()
        .0
        .load_error()
        .map(str::to_string);
    assert!(harness.state().policy_status().loaded, "{error:?}");
    harness.get_by_label_contains("bundled (assets/policy)");
    harness.state_mut().state_mut().set_frame(60);
    harness.run();
    // Step: a prediction at the current frame, its first Euler step drawn.
    harness.get_by_label("Step").click();
    harness.run();
    let status = harness.state().policy_status();
    assert_eq!((status.frame, status.step), (Some(60), 1));
    harness.get_by_label_contains("step 1/10");
    let early = harness.state().state().policy_overlay().cloned().unwrap();
    assert_eq!(early.world.len(), 32);
    assert_eq!(early.ego_in_world.len(), 32);
    assert!(early.foreground.is_empty());
    harness.get_by_label("Run to end").click();
    harness.run();
    let status = harness.state().policy_status();
    assert_eq!(status.step, 10);
    let done = harness.state().state().policy_overlay().cloned().unwrap();
    assert_ne!(done.world, early.world);
    // The bundled checkpoint is trained: its streams agree and its Ego chunk follows the
    // demonstration's far better than an untrained network's (the sample was held out of its
    // training). Measured here: 18 mm World–Ego consistency and 5.9 cm mean error, against
    // about 100 mm and 11 cm untrained.
    assert!(status.consistency_m.unwrap() < 0.04, "{status:?}");
    assert!(status.demo_error_m.unwrap() < 0.08, "{status:?}");
    for (w, e) in done.world.iter().zip(&done.ego_in_world) {
        assert!((w.translation.vector - e.translation.vector).norm() < 0.04);
    }
    // PriorSeg's foreground drawn over the cloud, as extra ghosts.
    harness
        .get_by_label_contains("Show PriorSeg foreground")
        .click();
    harness.run();
    let shown = harness.state().state().policy_overlay().cloned().unwrap();
    assert!(!shown.foreground.is_empty());
    let chunk = harness.state().state().chunk().cloned().unwrap();
    let episode = harness.state().state().episode().cloned().unwrap();
    let options = umr_app::render::scene::OverlayOptions::default();
    let plain = umr_app::render::scene::overlay(&episode, &chunk, &options);
    let with_policy = umr_app::render::scene::overlay_with_extras(
        &episode,
        &chunk,
        &options,
        &umr_app::render::scene::OverlayExtras {
            reference: None,
            gizmo: None,
            policy: Some(&shown),
            robot: None,
        },
    );
    assert_eq!(
        with_policy.ghosts.len(),
        plain.ghosts.len() + shown.foreground.len()
    );
    assert_eq!(
        with_policy.lines.len(),
        plain.lines.len() + 2 * (2 * 32 + 2 * 3)
    );

    predict_while_playing_spreads_each_prediction_over_frames(&mut harness);
    // Another episode takes the prediction off the view.
    harness.state_mut().state_mut().set_playing(false);
    let sample = umr_app::sample::sample_path().unwrap();
    assert!(harness.state_mut().state_mut().open_path(&sample));
    harness.run();
    assert!(harness.state().state().policy_overlay().is_none());
}

#[test]
fn attachment_residual_is_plotted_per_ghost_offset_beside_the_identity_residual() {
    let mut harness = harness();
    harness.run();
    let (plots, state) = harness.state_mut().plots_panel_mut();
    let frames = state.frames();
    let gripper = state.episode().unwrap().gripper().to_vec();
    let attachment = plots.attachment(state).to_vec();
    let ks: Vec<usize> = attachment.iter().map(|(k, _)| *k).collect();
    assert_eq!(ks, vec![16, 32]);
    for (k, values) in &attachment {
        assert_eq!(values.len(), frames);
        assert!(values[frames - k..].iter().all(Option::is_none));
        assert!(values[..frames - k].iter().all(Option::is_some));
    }
    // The viewer's selection here (labelled points near the end-effector) is mostly the
    // gripper, which World Flow carries exactly: millimetres throughout. The cube alone tells
    // the grasp apart: World Flow carries it onto its recorded self while the gripper holds it,
    // and misses it by centimetres before the grasp, when it stands still.
    let episode = state.episode().unwrap();
    let labels = episode.layer("labels").unwrap();
    let n = episode.points_per_frame();
    let cube = |t: usize| -> Vec<usize> {
        (0..n)
            .filter(|&i| labels.array.data.get_f64(t * n + i) == Some(1.0))
            .collect()
    };
    let k = 16;
    let on_cube = umr_core::geometry::attachment_residual::attachment_residuals(episode, k, &cube);
    let closed: Vec<usize> = (0..frames - k)
        .filter(|&t| gripper[t] > 0.5 && gripper[t + k] > 0.5)
        .collect();
    let median = |frames: &[usize]| {
        let mut v: Vec<f64> = frames.iter().filter_map(|&t| on_cube[t]).collect();
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let approach: Vec<usize> = (0..closed[0].saturating_sub(k)).collect();
    let (carrying_m, approaching_m) = (median(&closed), median(&approach));
    assert!(carrying_m < 0.01, "{carrying_m}");
    // Measured: 4.8 mm carrying, 13 mm approaching.
    assert!(
        approaching_m > 2.0 * carrying_m,
        "{approaching_m} {carrying_m}"
    );
}
