//! Progress feedback on stderr for commands that can run longer than a second: a bar where
//! the work is counted, a spinner where it is not. Warnings printed through [`warn`] suspend
//! the bar in view, so they never break it.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::sync::Mutex;
use std::time::Duration;

/// Whether progress is shown.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Progress {
    /// Drawn on stderr (when it is a terminal).
    Shown,
    /// Not drawn (tests, library use, figures' inner analyses).
    Hidden,
}

static ACTIVE: Mutex<Option<ProgressBar>> = Mutex::new(None);

fn register(bar: &ProgressBar) {
    *ACTIVE.lock().unwrap_or_else(|e| e.into_inner()) = Some(bar.clone());
}

impl Progress {
    fn target(self) -> ProgressDrawTarget {
        match self {
            Progress::Shown => ProgressDrawTarget::stderr(),
            Progress::Hidden => ProgressDrawTarget::hidden(),
        }
    }

    /// A bar over `len` items named `unit`, titled `what`.
    pub fn bar(self, what: &str, len: usize, unit: &str) -> ProgressBar {
        let bar = ProgressBar::with_draw_target(Some(len as u64), self.target());
        let template = format!("{what} {{bar:30}} {{pos}}/{{len}} {unit} {{msg}} {{elapsed}}");
        bar.set_style(ProgressStyle::with_template(&template).expect("valid template"));
        register(&bar);
        bar
    }

    /// [`Progress::bar`] that also shows the throughput and the time left.
    pub fn rate_bar(self, what: &str, len: usize, unit: &str) -> ProgressBar {
        let bar = self.bar(what, len, unit);
        let template = format!(
            "{what} {{bar:30}} {{pos}}/{{len}} {unit}, {{per_sec}}, {{eta}} left {{msg}} {{elapsed}}"
        );
        bar.set_style(ProgressStyle::with_template(&template).expect("valid template"));
        bar
    }

    /// A spinner for work that is not counted, showing `what` and the elapsed time.
    pub fn spinner(self, what: &str) -> ProgressBar {
        let bar = ProgressBar::with_draw_target(None, self.target());
        bar.set_style(
            ProgressStyle::with_template("{spinner} {msg} {elapsed}").expect("valid template"),
        );
        bar.set_message(what.to_string());
        bar.enable_steady_tick(Duration::from_millis(120));
        register(&bar);
        bar
    }
}

/// Prints a warning line on stderr without breaking the bar in view.
pub fn warn(line: &str) {
    let active = ACTIVE.lock().unwrap_or_else(|e| e.into_inner()).clone();
    match active {
        Some(bar) if !bar.is_finished() => bar.suspend(|| eprintln!("{line}")),
        _ => eprintln!("{line}"),
    }
}
