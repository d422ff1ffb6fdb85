//! How a long step reports progress to whoever shows it (a terminal bar in the CLI, nothing in
//! Python or a batch worker): the pipeline calls it and never decides what is shown. And the
//! seconds of a run's stages, summed up with the time spent outside them.

use std::time::Instant;

/// Receives a step's progress. Every method defaults to doing nothing.
pub trait Progress: Sync {
    /// A step named `label` of `total` units starts (0: of unknown length).
    fn start(&self, _label: &str, _total: u64) {}
    /// `done` of `total` units are done (the total may change as a step learns it).
    fn set(&self, _done: u64, _total: u64) {}
    /// `n` more units are done.
    fn add(&self, _n: u64) {}
    /// The step is relabelled (a new phase of it).
    fn phase(&self, _label: &str) {}
    /// The step ended.
    fn finish(&self) {}
    /// A line worth printing (a mesh reused or skipped), kept apart from the bars.
    fn note(&self, _message: &str) {}
    /// One unit done, now on `label`.
    fn step(&self, label: &str) {
        self.phase(label);
        self.add(1);
    }
}

/// Shows nothing.
pub struct Quiet;

impl Progress for Quiet {}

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
    use std::time::Duration;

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
