//! The terminal progress bar of long runs: position in axial strain, ETA, and the current
//! q, ū and γ, so a user sees the physics unfold while the run goes.
//!
//! Uses `indicatif`, which draws only on a terminal and stays silent when output is piped
//! (CI logs), so runs never flood a log with bar redraws.

use std::time::Duration;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// A progress bar over a run measured in units of 0.01 % axial strain.
#[derive(Debug)]
pub struct RunProgress {
    bar: ProgressBar,
}

/// Ticks per unit of the bar's quantity (0.01 % of strain per tick).
const TICKS_PER_UNIT: f64 = 1e4;

impl RunProgress {
    /// A bar for a run going to `target` (e.g. axial strain 0.05), hidden when `visible` is
    /// false or standard error is not a terminal.
    pub fn new(label: &str, target: f64, visible: bool) -> Self {
        let length = (target * TICKS_PER_UNIT).ceil().max(1.0) as u64;
        let bar = if visible {
            ProgressBar::with_draw_target(Some(length), ProgressDrawTarget::stderr_with_hz(4))
        } else {
            ProgressBar::hidden()
        };
        let style = ProgressStyle::with_template(
            "{prefix:>12} [{bar:30}] {percent:>3}% eta {eta_precise} {msg}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> ");
        bar.set_style(style);
        bar.set_prefix(label.to_string());
        bar.enable_steady_tick(Duration::from_millis(500));
        Self { bar }
    }

    /// Move to `value` (same unit as the target) and show `message` (e.g. `q=… ū=… γ=…`).
    pub fn update(&self, value: f64, message: String) {
        self.bar
            .set_position((value.max(0.0) * TICKS_PER_UNIT) as u64);
        self.bar.set_message(message);
    }

    /// Print a line above the bar (warnings, phase changes).
    pub fn println(&self, line: impl AsRef<str>) {
        if self.bar.is_hidden() {
            eprintln!("{}", line.as_ref());
        } else {
            self.bar.println(line.as_ref());
        }
    }

    /// Finish and leave the final state on screen.
    pub fn finish(&self, message: String) {
        self.bar.finish_with_message(message);
    }
}
