//! The dataset panel: open a dataset of another format (DP3 zarr, robomimic / LIBERO HDF5,
//! `LeRobot` v3: [`umr_core::import`]) with
//! the episode and the declared state and action layouts the file cannot tell by itself, and
//! open the last file again with them. The same settings as `umr view --episode
//! --state-layout --action-layout`, for the page, which has no command line.

use umr_core::import::{ImportOptions, StateLayout};

use super::state::{OpenedSource, ViewerState};

/// The dataset panel's state: what is typed in its fields and why the last attempt failed.
#[derive(Debug, Default)]
pub struct DatasetPanel {
    episode: usize,
    state_layout: String,
    action_layout: String,
    message: Option<String>,
}

impl DatasetPanel {
    /// Set the fields (a test, or the page's script, fills them as a user would).
    pub fn set_fields(&mut self, episode: usize, state_layout: &str, action_layout: &str) {
        self.episode = episode;
        state_layout.clone_into(&mut self.state_layout);
        action_layout.clone_into(&mut self.action_layout);
    }

    /// Why the fields could not be used, if they could not.
    #[must_use]
    pub fn message(&self) -> Option<&str> {
        self.message.as_deref()
    }

    /// The import settings the fields describe, or the layout error.
    fn options(&self, state: &ViewerState) -> Result<ImportOptions, String> {
        let parse = |text: &str| -> Result<Option<StateLayout>, String> {
            let text = text.trim();
            if text.is_empty() {
                Ok(None)
            } else {
                text.parse()
                    .map(Some)
                    .map_err(|e: umr_core::import::LayoutError| e.to_string())
            }
        };
        Ok(ImportOptions {
            episode: Some(self.episode),
            state_layout: parse(&self.state_layout)?,
            action_layout: parse(&self.action_layout)?,
            ..state.import().clone()
        })
    }

    /// Open the last file again with the fields' settings (what "Open with these" does).
    pub fn apply(&mut self, state: &mut ViewerState) -> bool {
        match self.options(state) {
            Ok(options) => {
                self.message = None;
                state.reopen_with(options)
            }
            Err(message) => {
                self.message = Some(message);
                false
            }
        }
    }

    /// Draw the panel.
    pub fn ui(&mut self, state: &mut ViewerState, ui: &mut egui::Ui) {
        egui::CollapsingHeader::new("Dataset import")
            .default_open(false)
            .show(ui, |ui| {
                let source = match state.last_source() {
                    Some(OpenedSource::Path(path)) => path.display().to_string(),
                    Some(OpenedSource::Bytes { name, .. }) => name.clone(),
                    None => String::new(),
                };
                ui.label("Datasets (DP3 zarr, robomimic/LIBERO HDF5, LeRobot v3): which episode, and what the state and action columns hold (docs/importers.md).");
                ui.horizontal(|ui| {
                    ui.label("episode");
                    ui.add(egui::DragValue::new(&mut self.episode).range(0..=1_000_000));
                });
                ui.horizontal(|ui| {
                    ui.label("state layout");
                    ui.add(
                        egui::TextEdit::singleline(&mut self.state_layout)
                            .hint_text("pos3,quat_xyzw4,gripper1"),
                    );
                });
                ui.horizontal(|ui| {
                    ui.label("action layout");
                    ui.add(
                        egui::TextEdit::singleline(&mut self.action_layout)
                            .hint_text("skip6,gripper_pm1"),
                    );
                });
                let button = ui.add_enabled(
                    !source.is_empty(),
                    egui::Button::new("Open with these"),
                );
                if button.clicked() {
                    self.apply(state);
                }
                if !source.is_empty() {
                    ui.label(format!("file: {source}"));
                }
                if let Some(message) = &self.message {
                    ui.colored_label(ui.visuals().error_fg_color, message);
                }
            });
    }
}

#[cfg(test)]
mod tests {
    use std::io::Write as _;

    use super::*;

    /// A DP3 replay buffer of `lengths` episodes as a zip of raw (uncompressed) zarr v2 arrays:
    /// 4 points per frame, state rows `[x, y, z, qx, qy, qz, qw, gripper]`.
    fn dp3_zip(lengths: &[usize]) -> Vec<u8> {
        let rows: usize = lengths.iter().sum();
        let meta = |shape: &str, dtype: &str| {
            format!(
                r#"{{"zarr_format":2,"shape":{shape},"chunks":{shape},"dtype":"{dtype}","compressor":null,"fill_value":0,"order":"C","filters":null}}"#
            )
        };
        let mut cloud = Vec::new();
        let mut state = Vec::new();
        for r in 0..rows {
            #[allow(clippy::cast_precision_loss)]
            let x = r as f32 * 0.01;
            for p in 0..4u8 {
                for v in [x, f32::from(p) * 0.1, 0.5, 10.0, 20.0, 30.0] {
                    cloud.extend_from_slice(&v.to_le_bytes());
                }
            }
            for v in [
                x,
                0.0,
                0.3,
                0.0,
                0.0,
                0.0,
                1.0,
                if r % 10 < 5 { 0.0 } else { 1.0 },
            ] {
                state.extend_from_slice(&f32::to_le_bytes(v));
            }
        }
        let mut ends = Vec::new();
        let mut end = 0i64;
        for &l in lengths {
            end += i64::try_from(l).unwrap();
            ends.extend_from_slice(&end.to_le_bytes());
        }
        let entries: Vec<(String, Vec<u8>)> = vec![
            (
                "buffer.zarr/.zgroup".into(),
                br#"{"zarr_format":2}"#.to_vec(),
            ),
            (
                "buffer.zarr/data/point_cloud/.zarray".into(),
                meta(&format!("[{rows}, 4, 6]"), "<f4").into_bytes(),
            ),
            ("buffer.zarr/data/point_cloud/0.0.0".into(), cloud),
            (
                "buffer.zarr/data/state/.zarray".into(),
                meta(&format!("[{rows}, 8]"), "<f4").into_bytes(),
            ),
            ("buffer.zarr/data/state/0.0".into(), state),
            (
                "buffer.zarr/meta/episode_ends/.zarray".into(),
                meta(&format!("[{}]", lengths.len()), "<i8").into_bytes(),
            ),
            ("buffer.zarr/meta/episode_ends/0".into(), ends),
        ];
        let mut zip = zip::ZipWriter::new(std::io::Cursor::new(Vec::new()));
        for (name, bytes) in entries {
            zip.start_file(name, zip::write::SimpleFileOptions::default())
                .unwrap();
            zip.write_all(&bytes).unwrap();
        }
        zip.finish().unwrap().into_inner()
    }

    #[test]
    fn a_dataset_dropped_without_layouts_opens_once_the_panel_declares_them() {
        let mut state = ViewerState::default();
        let bytes = dp3_zip(&[12, 7]);
        assert!(!state.open_bytes("buffer.zip", &bytes));
        let error = state.error().unwrap().to_owned();
        assert!(
            error.contains("buffer.zip") && error.contains("--state-layout"),
            "{error}"
        );
        let mut panel = DatasetPanel::default();
        panel.set_fields(1, "pos3,quat_xyzw4,gripper", "");
        assert!(!panel.apply(&mut state));
        assert!(panel.message().unwrap().contains("column count"));
        panel.set_fields(1, "pos3,quat_xyzw4,gripper1", "");
        assert!(panel.apply(&mut state), "{:?}", state.error());
        let episode = state.episode().unwrap();
        assert_eq!(episode.frames(), 7);
        assert_eq!(episode.points_per_frame(), 4);
        assert_eq!(episode.frame_colors(0).unwrap()[0], [10, 20, 30]);
        assert!((episode.world_from_ee()[0].translation.x - 0.12).abs() < 1e-6);
        panel.set_fields(5, "pos3,quat_xyzw4,gripper1", "");
        assert!(!panel.apply(&mut state));
        assert!(state.error().unwrap().contains("episode 5 does not exist"));
        // The episode that was open stays open.
        assert_eq!(state.episode().unwrap().frames(), 7);
    }
}
