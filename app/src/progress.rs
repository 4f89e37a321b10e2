//! The command line's progress bar (indicatif, on stderr, drawn only when stderr is a
//! terminal): one bar per long command, fed with `(done, total)`.

use indicatif::{ProgressBar, ProgressStyle};

/// A progress bar labelled with what it counts.
pub struct Progress {
    bar: ProgressBar,
}

impl Progress {
    /// A bar such as `segmenting [#####     ] 40/222 frames`.
    #[must_use]
    pub fn new(label: &'static str, unit: &'static str) -> Self {
        let style = ProgressStyle::with_template(&format!(
            "{{prefix}} [{{bar:40}}] {{pos}}/{{len}} {unit} ({{elapsed}})"
        ))
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("#> ");
        let bar = ProgressBar::new(0).with_style(style).with_prefix(label);
        Self { bar }
    }

    /// `done` of `total` are finished.
    pub fn update(&self, done: usize, total: usize) {
        self.bar.set_length(total as u64);
        self.bar.set_position(done as u64);
    }
}

impl Progress {
    /// Whether the bar is drawn (stderr is a terminal).
    #[must_use]
    pub fn is_drawn(&self) -> bool {
        !self.bar.is_hidden()
    }

    /// Print `line` on stderr, above the bar when it is drawn.
    pub fn log(&self, line: &str) {
        if self.is_drawn() {
            self.bar.println(line);
        } else {
            eprintln!("umr: {line}");
        }
    }
}

impl Drop for Progress {
    /// Leave the final state on the screen.
    fn drop(&mut self) {
        if self.bar.length().is_some_and(|len| len > 0) {
            self.bar.finish();
        }
    }
}
