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

/// Peak resident memory of the process so far (Linux), in MiB; NaN elsewhere.
pub fn peak_mib() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            let line = s.lines().find(|l| l.starts_with("VmHWM:"))?.to_owned();
            line.split_whitespace().nth(1)?.parse::<f64>().ok()
        })
        .map_or(f64::NAN, |kb| kb / 1024.0)
}

/// CPU time (user + system, all threads) of the process so far, in seconds; NaN where
/// `/proc/self/stat` cannot be read (not Linux).
pub fn process_cpu_secs() -> f64 {
    /// The kernel's clock ticks per second (`USER_HZ`, 100 on Linux).
    const TICKS_PER_SECOND: f64 = 100.0;
    std::fs::read_to_string("/proc/self/stat")
        .ok()
        .and_then(|s| {
            // After the command name (in parentheses): utime and stime are the 12th and 13th.
            let rest = &s[s.rfind(')')? + 2..];
            let mut fields = rest.split_whitespace().skip(11);
            let user: f64 = fields.next()?.parse().ok()?;
            let system: f64 = fields.next()?.parse().ok()?;
            Some((user + system) / TICKS_PER_SECOND)
        })
        .unwrap_or(f64::NAN)
}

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
