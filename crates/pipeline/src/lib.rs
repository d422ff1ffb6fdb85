//! The meshgaze pipeline, composed once: what the CLI, Python, dataset batches, the studies and
//! live acquisition all call to turn a recording into hits and hits into ground truth.
//!
//! - [`acquisition`]: a recording on a prepared mesh: BVH, a cast per strategy with its
//!   alignment report, visibility masks, fixations;
//! - [`run`]: the casts written as hits folders, and where a map's hits came from;
//! - [`ground_truth`]: hits on a `PreparedDiffusion` to a saliency map (steps 3-6);
//! - [`consistency`]: internal consistency (Eq. 12, split halves);
//! - [`compare`]: the six-pipeline comparison;
//! - [`prediction`]: a saliency predictor's map of a mesh, written like a ground truth;
//! - [`records`]: the JSON records they write (imports none of the above).

pub mod acquisition;
pub mod compare;
pub mod consistency;
pub mod conversion;
pub mod evaluation;
pub mod ground_truth;
pub mod hits;
pub mod inputs;
pub mod prediction;
pub mod progress;
mod reach;
pub mod records;
pub mod run;
pub mod setup;
pub mod simulation;

pub use acquisition::{acquire, apply_fixations, Acquisition, Cast, Inputs};
pub use compare::{compare, pipeline_label, pipeline_name, ComparePlan, PIPELINES};
pub use consistency::consistency;
pub use ground_truth::{ground_truth, ground_truth_once, gt_record, write_ground_truth, write_map};
pub use hits::{read_hits, Hits};
pub use progress::{Progress, Quiet};
pub use records::{CompareRow, Consistency, GtRecord, GtTimings, HitsSource, Provenance};
pub use run::{sample_strategies, Sampled, SamplingSources};

/// Seconds since `t`.
pub(crate) fn secs(t: std::time::Instant) -> f64 {
    t.elapsed().as_secs_f64()
}
