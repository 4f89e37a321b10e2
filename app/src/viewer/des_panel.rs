//! The viewer's Data-Efficient Strategy panel: analyse the open episode (objects, gripper,
//! stages), edit each object's planar perturbation by hand or sample one from a seed, preview
//! the edited episode live in the 3D view (points, trajectory, World Flow and Ego Trajectory
//! of the edit over the ghosted original: its path, pose and the points the edit moved; the
//! panel keeps the source to go back to), mark the stages on the timeline,
//! and (natively) export N sampled episodes with `des.json` through the core's
//! [`umr_core::des::export`], from the analysis the panel holds (so layers computed in the
//! viewer and never saved are used), as `umr augment` does.

use std::sync::Arc;

use nalgebra::{Point3, Vector3};
use umr_core::des::{Des, DesConfig, PlanarPerturbation, PointClass, Stage, StageKind};
use umr_core::episode::Episode;
use umr_core::geometry::plane::turn_in_plane_rad;

use super::state::ViewerState;
use crate::render::scene::Gizmo;

/// Gizmo ring radius beyond the object's half extent (m).
const GIZMO_MARGIN_M: f64 = 0.03;
/// Range (m) of the hand-set offsets.
const OFFSET_RANGE_M: f64 = 0.5;

/// The panel's state.
pub struct DesPanel {
    des: Option<Arc<Des>>,
    /// The viewer's episode revision this panel last saw or set.
    revision: u64,
    planar: Vec<PlanarPerturbation>,
    selected: usize,
    seed: u64,
    show_edited: bool,
    showing_edited: bool,
    drag_edit: bool,
    status: Option<String>,
    #[cfg_attr(target_arch = "wasm32", allow(dead_code))]
    export_count: usize,
    #[cfg(not(target_arch = "wasm32"))]
    export: Option<std::sync::mpsc::Receiver<String>>,
}

impl Default for DesPanel {
    fn default() -> Self {
        Self {
            des: None,
            revision: 0,
            planar: Vec::new(),
            selected: 0,
            seed: 0,
            show_edited: true,
            showing_edited: false,
            drag_edit: false,
            status: None,
            export_count: 10,
            #[cfg(not(target_arch = "wasm32"))]
            export: None,
        }
    }
}

/// Colour of a stage kind on the timeline.
#[must_use]
pub fn stage_color(kind: StageKind) -> egui::Color32 {
    match kind {
        StageKind::Motion => egui::Color32::from_rgb(120, 120, 120),
        StageKind::Grasp => egui::Color32::from_rgb(255, 170, 40),
        StageKind::Carry => egui::Color32::from_rgb(90, 200, 120),
        StageKind::Place => egui::Color32::from_rgb(80, 160, 255),
    }
}

impl DesPanel {
    /// The stages of the analysed episode (empty before an analysis).
    #[must_use]
    pub fn stages(&self) -> &[Stage] {
        self.des.as_ref().map_or(&[], |d| d.stages())
    }

    /// The analysis, when there is one.
    #[must_use]
    pub fn des(&self) -> Option<&Des> {
        self.des.as_deref()
    }

    /// Whether the 3D view shows the edited episode.
    #[must_use]
    pub fn showing_edited(&self) -> bool {
        self.showing_edited
    }

    /// The current perturbations (table coordinates), one per object.
    #[must_use]
    pub fn perturbations(&self) -> &[PlanarPerturbation] {
        &self.planar
    }

    /// Whether a drag in the 3D view edits the selected object (instead of moving the camera).
    #[must_use]
    pub fn gizmo_active(&self) -> bool {
        self.drag_edit && self.des.is_some() && self.selected < self.planar.len()
    }

    /// The selected object's centroid where the perturbation puts it.
    #[must_use]
    pub fn gizmo_centre(&self) -> Option<Vector3<f64>> {
        let des = self.des.as_ref()?;
        let object = des.scene().objects.get(self.selected)?;
        let p = self.planar.get(self.selected)?;
        let c = object.world_from_obj.translation.vector;
        Some((p.to_pose(&c, &des.scene().table) * Point3::from(c)).coords)
    }

    /// The table normal, the plane the gizmo moves in.
    #[must_use]
    pub fn gizmo_normal(&self) -> Option<Vector3<f64>> {
        self.des.as_ref().map(|d| d.scene().table.normal)
    }

    fn refresh_gizmo(&self, state: &mut ViewerState) {
        let gizmo = if self.gizmo_active() {
            self.des
                .as_ref()
                .zip(self.gizmo_centre())
                .and_then(|(des, centre)| {
                    let (lo, hi) = des.scene().objects.get(self.selected)?.obj_box;
                    let half = (0..3)
                        .map(|a| f64::from(hi[a] - lo[a]) * 0.5)
                        .fold(0.0, f64::max);
                    Some(Gizmo {
                        centre,
                        normal: des.scene().table.normal,
                        axes: des.scene().table.axes,
                        radius_m: half + GIZMO_MARGIN_M,
                    })
                })
        } else {
            None
        };
        state.set_gizmo(gizmo);
    }

    /// Select the object that point `point` of the current frame belongs to, if any.
    pub fn pick(&mut self, state: &mut ViewerState, point: usize) -> bool {
        let Some(des) = &self.des else { return false };
        let n = des.source().points_per_frame();
        if point >= n {
            return false;
        }
        match des.scene().classes.get(state.frame() * n + point) {
            Some(PointClass::Object(j)) => {
                self.selected = *j;
                self.refresh_gizmo(state);
                true
            }
            _ => false,
        }
    }

    /// Drag the selected object from `from` to `to` (points on the plane through its edited
    /// centroid): translate it in the table plane, or turn it about the normal (`rotate`).
    pub fn drag(
        &mut self,
        state: &mut ViewerState,
        from: &Vector3<f64>,
        to: &Vector3<f64>,
        rotate: bool,
    ) {
        let (Some(des), Some(centre)) = (&self.des, self.gizmo_centre()) else {
            return;
        };
        let axes = des.scene().table.axes;
        let [u, v] = axes;
        let Some(p) = self.planar.get_mut(self.selected) else {
            return;
        };
        if rotate {
            let turn = turn_in_plane_rad(from, to, &centre, &axes);
            p.yaw_rad = (p.yaw_rad + turn).clamp(-std::f64::consts::PI, std::f64::consts::PI);
        } else {
            let d = to - from;
            p.offset_u_m += d.dot(&u);
            p.offset_v_m += d.dot(&v);
        }
        self.update_preview(state);
        self.refresh_gizmo(state);
    }

    /// Analyse the open episode.
    pub fn analyse(&mut self, state: &ViewerState) {
        let Some(episode) = state.episode() else {
            return;
        };
        match Des::new(Arc::clone(episode), DesConfig::default()) {
            Ok(des) => {
                self.planar = vec![PlanarPerturbation::default(); des.scene().objects.len()];
                self.selected = 0;
                self.status = Some(format!(
                    "{} object(s), {} gripper point(s), {} stage(s)",
                    des.scene().objects.len(),
                    des.scene().gripper_points,
                    des.stages().len()
                ));
                self.des = Some(Arc::new(des));
            }
            Err(error) => {
                self.des = None;
                self.status = Some(error.to_string());
            }
        }
        self.revision = state.episode_revision();
        self.showing_edited = false;
    }

    /// Draw a perturbation for every object from the panel's seed (then advance the seed).
    pub fn sample(&mut self) {
        let Some(des) = &self.des else { return };
        match des.augment(self.seed) {
            Ok(augmentation) => {
                self.planar = augmentation.planar().to_vec();
                self.status = Some(format!("sampled seed {}", self.seed));
            }
            Err(error) => self.status = Some(error.to_string()),
        }
        self.seed += 1;
    }

    /// Show the edited episode (or the source) in the viewer as the panel's settings say.
    fn update_preview(&mut self, state: &mut ViewerState) {
        let Some(des) = &self.des else { return };
        if self.show_edited {
            match des.edit(&des.poses(&self.planar)) {
                Ok(edit) => match des.edited_episode(&edit) {
                    Ok(episode) => {
                        state.show_edit(episode, Arc::clone(des.source()));
                        self.showing_edited = true;
                        if self
                            .status
                            .as_deref()
                            .is_some_and(|s| s.starts_with("rejected"))
                        {
                            self.status = None;
                        }
                    }
                    Err(error) => self.status = Some(error.to_string()),
                },
                Err(error) => self.status = Some(format!("rejected: {error}")),
            }
        } else if self.showing_edited {
            state.show_source(Episode::clone(des.source()));
            self.showing_edited = false;
        }
        self.revision = state.episode_revision();
    }

    /// The objects (pick one) and the fields of the picked one's perturbation; whether a
    /// field changed.
    fn objects_ui(&mut self, ui: &mut egui::Ui) -> bool {
        let mut changed = false;
        let Some(des) = &self.des else { return false };
        for object in &des.scene().objects {
            let c = object.world_from_obj.translation.vector;
            let role = des.roles().get(object.id).map_or("", |r| r.name());
            let text = format!(
                "object {} {role}{} ({} points{}) at ({:.3}, {:.3}, {:.3})",
                object.id,
                if des.is_perturbed(object.id) {
                    ""
                } else {
                    ", kept in place"
                },
                object.obj_points.len(),
                object
                    .label
                    .map_or(String::new(), |l| format!(", label {l}")),
                c.x,
                c.y,
                c.z
            );
            if ui
                .selectable_label(self.selected == object.id, text)
                .clicked()
            {
                self.selected = object.id;
                changed = true;
            }
        }
        if let Some(p) = self.planar.get_mut(self.selected) {
            ui.horizontal(|ui| {
                ui.label("move u");
                changed |= ui
                    .add(
                        egui::DragValue::new(&mut p.offset_u_m)
                            .speed(0.002)
                            .range(-OFFSET_RANGE_M..=OFFSET_RANGE_M)
                            .suffix(" m"),
                    )
                    .changed();
                ui.label("v");
                changed |= ui
                    .add(
                        egui::DragValue::new(&mut p.offset_v_m)
                            .speed(0.002)
                            .range(-OFFSET_RANGE_M..=OFFSET_RANGE_M)
                            .suffix(" m"),
                    )
                    .changed();
            });
            ui.horizontal(|ui| {
                ui.label("yaw");
                changed |= ui
                    .add(
                        egui::DragValue::new(&mut p.yaw_rad)
                            .speed(0.01)
                            .range(-std::f64::consts::PI..=std::f64::consts::PI)
                            .suffix(" rad"),
                    )
                    .changed();
                if ui.button("Reset").clicked() {
                    *p = PlanarPerturbation::default();
                    changed = true;
                }
            });
        }
        changed
    }

    /// Draw the panel.
    pub fn ui(&mut self, state: &mut ViewerState, ui: &mut egui::Ui) {
        ui.heading("Data-Efficient Strategy");
        // Another episode (or new layers) since the analysis: start over.
        if self.des.is_some() && state.episode_revision() != self.revision {
            self.des = None;
            if self.showing_edited {
                state.clear_reference();
            }
            state.set_gizmo(None);
            self.showing_edited = false;
            self.status = Some("the episode changed: analyse again".into());
        }
        if ui
            .add_enabled(
                state.episode().is_some(),
                egui::Button::new("Analyse scene"),
            )
            .on_hover_text("table, objects, gripper and stages (needs labels or a foreground)")
            .clicked()
        {
            self.analyse(state);
        }
        if let Some(status) = &self.status {
            ui.small(status.clone());
        }
        let mut changed = false;
        if let Some(des) = &self.des {
            ui.small(
                des.stages()
                    .iter()
                    .map(ToString::to_string)
                    .collect::<Vec<_>>()
                    .join(", "),
            );
            changed |= self.objects_ui(ui);
            ui.horizontal(|ui| {
                ui.add(egui::DragValue::new(&mut self.seed).prefix("seed "));
                if ui
                    .button("Sample")
                    .on_hover_text("draw a perturbation for every object")
                    .clicked()
                {
                    self.sample();
                    changed = true;
                }
            });
            changed |= ui.checkbox(&mut self.show_edited, "show edited").changed();
            if ui
                .checkbox(&mut self.drag_edit, "drag in the view moves the object")
                .on_hover_text("click a point of an object to select it; Shift+drag turns it")
                .changed()
            {
                self.refresh_gizmo(state);
            }
            #[cfg(not(target_arch = "wasm32"))]
            self.export_ui(state, ui);
        }
        if changed {
            self.update_preview(state);
            self.refresh_gizmo(state);
        }
        #[cfg(not(target_arch = "wasm32"))]
        if let Some(receiver) = &self.export {
            match receiver.try_recv() {
                Ok(report) => {
                    self.status = Some(report);
                    self.export = None;
                }
                Err(std::sync::mpsc::TryRecvError::Empty) => ui.ctx().request_repaint(),
                Err(std::sync::mpsc::TryRecvError::Disconnected) => self.export = None,
            }
        }
    }

    /// Export N sampled episodes of the analysis next to the source file, as `umr augment`
    /// does, on a worker thread.
    #[cfg(not(target_arch = "wasm32"))]
    fn export_ui(&mut self, state: &ViewerState, ui: &mut egui::Ui) {
        use umr_core::fs::is_same_file;
        let Some(des) = self.des.clone() else { return };
        let source = std::path::PathBuf::from(state.source());
        let folder = source.with_file_name(format!(
            "{}_des",
            source
                .file_stem()
                .map_or_else(|| "episode".into(), |s| s.to_string_lossy())
        ));
        ui.horizontal(|ui| {
            ui.add(
                egui::DragValue::new(&mut self.export_count)
                    .range(1..=10_000)
                    .prefix("N "),
            );
            let busy = self.export.is_some();
            if ui
                .add_enabled(!busy && source.is_file(), egui::Button::new("Export"))
                .on_hover_text(format!(
                    "write N episodes and des.json to {}",
                    folder.display()
                ))
                .clicked()
            {
                let options = umr_core::des::ExportOptions::of_source(
                    &source,
                    folder.clone(),
                    self.export_count,
                    self.seed,
                    umr_core::episode::Compression::Deflated,
                );
                let (sender, receiver) = std::sync::mpsc::channel();
                std::thread::spawn(move || {
                    let paths = options.paths();
                    if let Some(path) = paths.iter().find(|p| is_same_file(p, &source)) {
                        let _ = sender.send(format!(
                            "{}: refusing to overwrite the source demonstration",
                            path.display()
                        ));
                        return;
                    }
                    let report = match umr_core::des::export(&des, &options, &mut |_| true) {
                        Ok(summary) => format!(
                            "exported {} episode(s) to {} ({} failed)",
                            summary.report.episodes.len(),
                            options.out.display(),
                            summary.report.failed.len()
                        ),
                        Err(error) => error.to_string(),
                    };
                    let _ = sender.send(report);
                });
                self.export = Some(receiver);
                self.status = Some(format!("exporting to {} ...", folder.display()));
            }
        });
    }
}
