//! The plots: the end-effector's position, its rotation from frame 0 and the gripper over
//! time; the conjugation residual of every frame at the current horizon; a line at "now".

use egui_plot::{Legend, Line, Plot, PlotPoints, VLine};
use umr_core::geometry::se3::rotation_distance_rad;

use super::state::ViewerState;

/// Height of each plot (egui points).
const PLOT_HEIGHT: f32 = 150.0;

/// The plots (they keep no state of their own).
#[derive(Debug, Clone, Copy, Default)]
pub struct PlotsPanel;

impl PlotsPanel {
    /// Draw the plots of the open episode.
    pub fn ui(self, state: &ViewerState, ui: &mut egui::Ui) {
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
                    plot.vline(VLine::new("now", now));
                });
        });
    }
}
