//! What the process has used so far (Linux `/proc/self`), for the benchmarks' and studies'
//! reports: peak resident memory and CPU time.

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

/// Drops `value` on a thread of its own, so that returning a large structure's memory (page
/// by page, to the system) does not hold up the caller; a process that exits first leaves that
/// to the system. If no thread can be started, the closure, and `value` with it, is dropped
/// here.
pub fn drop_later<T: Send + 'static>(value: T) {
    let _ = std::thread::Builder::new()
        .name("drop".into())
        .spawn(move || drop(value));
}
