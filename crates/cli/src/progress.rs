//! Progress bars on a terminal, silent otherwise (logs, CI, pipes).

use std::io::IsTerminal;
use std::sync::{Mutex, OnceLock};
use std::time::Duration;

use indicatif::{MultiProgress, ProgressBar, ProgressStyle};

/// All bars of the process, stacked, so that a step's bar shows under its command's
/// (`run --compare`: the pipelines, then the diffusion of the current one).
fn bars() -> &'static MultiProgress {
    static BARS: OnceLock<MultiProgress> = OnceLock::new();
    BARS.get_or_init(MultiProgress::new)
}

/// A bar of `len` steps labelled `what`, hidden when stderr is not a terminal.
pub(crate) fn bar(len: u64, what: &str) -> ProgressBar {
    if !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let pb = bars().add(ProgressBar::new(len));
    let style = ProgressStyle::with_template(
        "{msg:>12} [{bar:40.cyan/blue}] {human_pos}/{human_len} ({per_sec}, {eta})",
    )
    .unwrap_or_else(|_| ProgressStyle::default_bar())
    .progress_chars("=> ");
    pb.set_style(style);
    pb.set_message(what.to_string());
    pb
}

/// A spinner with the elapsed time for a step of unknown length, hidden when stderr is not a
/// terminal.
fn spinner(what: &str) -> ProgressBar {
    if !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let pb = bars().add(ProgressBar::new_spinner());
    let style = ProgressStyle::with_template("{spinner} {msg} ({elapsed})")
        .unwrap_or_else(|_| ProgressStyle::default_spinner());
    pb.set_style(style);
    pb.set_message(what.to_string());
    pb.enable_steady_tick(Duration::from_millis(120));
    pb
}

/// The pipeline's progress as stacked terminal bars: each step the pipeline starts is a bar
/// (a spinner when its length is unknown) under the step that started it.
#[derive(Default)]
pub(crate) struct Bars {
    stack: Mutex<Vec<ProgressBar>>,
}

impl Bars {
    fn top(&self, f: impl FnOnce(&ProgressBar)) {
        if let Ok(stack) = self.stack.lock() {
            if let Some(b) = stack.last() {
                f(b);
            }
        }
    }
}

impl meshgaze_pipeline::Progress for Bars {
    fn start(&self, label: &str, total: u64) {
        let b = if total == 0 {
            spinner(label)
        } else {
            bar(total, label)
        };
        if let Ok(mut stack) = self.stack.lock() {
            stack.push(b);
        }
    }

    fn set(&self, done: u64, total: u64) {
        self.top(|b| {
            b.set_length(total);
            b.set_position(done);
        });
    }

    fn add(&self, n: u64) {
        self.top(|b| b.inc(n));
    }

    fn phase(&self, label: &str) {
        self.top(|b| b.set_message(label.to_string()));
    }

    fn finish(&self) {
        if let Some(b) = self.stack.lock().ok().and_then(|mut s| s.pop()) {
            b.finish_and_clear();
        }
    }

    fn note(&self, message: &str) {
        let shown = self.stack.lock().ok().and_then(|s| s.last().cloned());
        match shown.filter(|b| !b.is_hidden()) {
            Some(b) => b.println(message),
            None => println!("{message}"),
        }
    }
}

pub(crate) use meshgaze_pipeline::progress::Stages;
