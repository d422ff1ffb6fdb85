//! How a long step reports progress to whoever shows it (a terminal bar in the CLI, nothing in
//! Python or a batch worker). The pipeline calls it; it never decides what is shown.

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
