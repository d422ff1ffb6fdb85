//! Progress bars on a terminal, silent otherwise (logs, CI, pipes), and the stage times a
//! command prints at the end.

use std::io::IsTerminal;
use std::sync::{Mutex, OnceLock};
use std::time::{Duration, Instant};

use indicatif::{MultiProgress, ProgressBar, ProgressStyle};

/// All bars of the process, stacked, so that a step's bar shows under its command's
/// (`run --compare`: the pipelines, then the diffusion of the current one).
fn bars() -> &'static MultiProgress {
    static BARS: OnceLock<MultiProgress> = OnceLock::new();
    BARS.get_or_init(MultiProgress::new)
}

/// A bar of `len` steps labelled `what`, hidden when stderr is not a terminal.
pub fn bar(len: u64, what: &str) -> ProgressBar {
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
pub struct Bars {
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

/// The seconds of a command's stages, printed with a total that is their sum plus the time
/// spent outside them, named: `load 0.41 s + casting 2.10 s + other 0.03 s = 2.54 s`.
pub struct Stages {
    start: Instant,
    stages: Vec<(String, f64)>,
}

impl Stages {
    /// Starts the clock of the total.
    pub fn start() -> Stages {
        Stages::since(Instant::now())
    }

    /// A total counted from `start`.
    pub fn since(start: Instant) -> Stages {
        Stages {
            start,
            stages: Vec::new(),
        }
    }

    /// Adds a stage that took `secs`; stages of the same name add up.
    pub fn add(&mut self, name: &str, secs: f64) {
        match self.stages.iter_mut().find(|(n, _)| n == name) {
            Some((_, s)) => *s += secs,
            None => self.stages.push((name.to_string(), secs)),
        }
    }

    /// The stages, the rest as `other`, and the total (measured since [`Stages::start`]).
    pub fn summary(&self) -> String {
        let total = self.start.elapsed().as_secs_f64();
        let mut parts: Vec<String> = self
            .stages
            .iter()
            .map(|(n, s)| format!("{n} {s:.2} s"))
            .collect();
        let other = total - self.stages.iter().map(|(_, s)| s).sum::<f64>();
        parts.push(format!("other {:.2} s", other.max(0.0)));
        format!("{} = {total:.2} s", parts.join(" + "))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_total_is_the_stages_plus_other() {
        let mut s = Stages::start();
        s.add("load", 0.25);
        s.add("cast", 0.5);
        s.add("load", 0.25);
        std::thread::sleep(Duration::from_millis(1050));
        let text = s.summary();
        let (parts, total) = text.split_once(" = ").unwrap();
        let secs: Vec<f64> = parts
            .split(" + ")
            .map(|p| p.rsplit(' ').nth(1).unwrap().parse::<f64>().unwrap())
            .collect();
        assert!(
            parts.starts_with("load 0.50 s + cast 0.50 s + other "),
            "{text}"
        );
        let total: f64 = total.trim_end_matches(" s").parse().unwrap();
        assert!(total >= 1.05);
        assert!((secs.iter().sum::<f64>() - total).abs() <= 0.015, "{text}");
    }
}
