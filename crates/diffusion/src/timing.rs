//! Timing of a run's phases (wall and CPU time), for the benchmarks' per-phase reports. Below
//! both the heat mode (which records its phases) and the benchmark hooks (`bench`), so neither
//! imports the other for it.

use std::time::Instant;

/// One phase of a run: its name, wall time and the process's CPU time (all threads) in it.
#[derive(Debug, Clone)]
pub struct Phase {
    pub name: &'static str,
    pub wall_s: f64,
    pub cpu_s: f64,
}

pub use meshgaze_core::process::{peak_mib, process_cpu_secs};

/// Records phases into a list when there is one, and does nothing otherwise.
pub(crate) struct Stopwatch<'a> {
    phases: Option<&'a mut Vec<Phase>>,
    wall: Instant,
    cpu: f64,
}

impl<'a> Stopwatch<'a> {
    pub(crate) fn new(phases: Option<&'a mut Vec<Phase>>) -> Self {
        let cpu = if phases.is_some() {
            process_cpu_secs()
        } else {
            0.0
        };
        Stopwatch {
            phases,
            wall: Instant::now(),
            cpu,
        }
    }

    /// Ends the phase `name` (begun at the previous lap) and begins the next.
    pub(crate) fn lap(&mut self, name: &'static str) {
        if let Some(phases) = self.phases.as_deref_mut() {
            let cpu = process_cpu_secs();
            phases.push(Phase {
                name,
                wall_s: self.wall.elapsed().as_secs_f64(),
                cpu_s: cpu - self.cpu,
            });
            self.wall = Instant::now();
            self.cpu = cpu;
        }
    }
}
