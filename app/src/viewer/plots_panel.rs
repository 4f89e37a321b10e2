//! The plots: the end-effector's position, its rotation from frame 0 and the gripper over
//! time; the conjugation residual of every frame at the current horizon (the exact identity
//! of eq. 4, at rounding level) beside the attachment residual of each ghost offset k
//! ([`umr_core::geometry::attachment_residual`]: how far World Flow's rigid carry lands from
//! the recorded foreground); a line at "now".

use egui_plot::{Legend, Line, Plot, PlotPoints, VLine};
use umr_core::episode::foreground::flow_points;
use umr_core::geometry::attachment_residual::attachment_residuals;
use umr_core::geometry::se3::rotation_distance_rad;

use super::state::ViewerState;

/// Height of each plot (egui points).
const PLOT_HEIGHT: f32 = 150.0;

/// What the attachment residuals were computed for: the episode's revision, the ghost
/// offsets and the foreground radius.
type AttachmentKey = (u64, Vec<usize>, u64);

/// The attachment residual (m) per frame, for each ghost offset k.
pub type AttachmentSeries = Vec<(usize, Vec<Option<f64>>)>;

/// The plots; they keep the attachment residuals, recomputed when the episode, the ghost
/// offsets or the foreground radius change.
#[derive(Debug, Clone, Default)]
pub struct PlotsPanel {
    attachment: Option<(AttachmentKey, AttachmentSeries)>,
}

impl PlotsPanel {
    /// The attachment residual (m) per frame for each ghost offset k of the open episode.
    pub fn attachment(&mut self, state: &ViewerState) -> &[(usize, Vec<Option<f64>>)] {
        let key = (
            state.episode_revision(),
            state.ghost_ks().to_vec(),
            state.foreground_radius_m().to_bits(),
        );
        if self.attachment.as_ref().is_none_or(|(k, _)| *k != key) {
            let residuals = state.episode().map_or_else(Vec::new, |e| {
                let radius_m = state.foreground_radius_m();
                state
                    .ghost_ks()
                    .iter()
                    .map(|&k| {
                        (
                            k,
                            attachment_residuals(e, k, &|t| flow_points(e, t, radius_m)),
                        )
                    })
                    .collect()
            });
            self.attachment = Some((key, residuals));
        }
        self.attachment.as_ref().map_or(&[], |(_, r)| r.as_slice())
    }

    /// Draw the plots of the open episode.
    pub fn ui(&mut self, state: &ViewerState, ui: &mut egui::Ui) {
        let attachment = self.attachment(state).to_vec();
        let Some(e) = state.episode() else { return };
        let ts = e.timestamps_s();
        let poses = e.world_from_ee();
        let now = ts[state.frame()];
        let series = |f: &dyn Fn(usize) -> f64| {
            (0..e.frames())
                .map(|t| [ts[t], f(t)])
                .collect::<PlotPoints>()
        };
        ui.columns(2, |columns| {
            Plot::new("umr_ee_plot")
                .legend(Legend::default())
                .height(PLOT_HEIGHT)
                .show(&mut columns[0], |plot| {
                    for (axis, name) in ["x", "y", "z"].iter().enumerate() {
                        plot.line(Line::new(
                            format!("EE {name} m"),
                            series(&|t| poses[t].translation.vector[axis]),
                        ));
                    }
                    plot.line(Line::new(
                        "EE rotation from t=0 rad",
                        series(&|t| rotation_distance_rad(&poses[0], &poses[t])),
                    ));
                    plot.line(Line::new("gripper", series(&|t| e.gripper()[t])));
                    plot.vline(VLine::new("now", now));
                });
            Plot::new("umr_residual_plot")
                .legend(Legend::default())
                .height(PLOT_HEIGHT)
                .show(&mut columns[1], |plot| {
                    let r = state.residuals();
                    plot.line(Line::new(
                        "residual m",
                        r.iter()
                            .enumerate()
                            .map(|(t, d)| [ts[t], d.translation_m])
                            .collect::<PlotPoints>(),
                    ));
                    plot.line(Line::new(
                        "residual rad",
                        r.iter()
                            .enumerate()
                            .map(|(t, d)| [ts[t], d.rotation_rad])
                            .collect::<PlotPoints>(),
                    ));
                    for (k, values) in &attachment {
                        plot.line(Line::new(
                            format!("attachment k={k} m"),
                            values
                                .iter()
                                .enumerate()
                                .filter_map(|(t, v)| v.map(|v| [ts[t], v]))
                                .collect::<PlotPoints>(),
                        ));
                    }
                    plot.vline(VLine::new("now", now));
                });
        });
    }
}
