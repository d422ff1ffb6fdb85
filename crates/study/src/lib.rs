//! Studies: reproducible evaluations of the whole pipeline. The ablation (the paper's Table 1)
//! simulates observers who follow a real attention field, acquires with SRS and VCS from the
//! same recording, builds Direct, Euclidean and HCD maps, and scores each against the field; the
//! coverage study (Table 2) compares the faces VCS and SRS reach, by mesh resolution. Both are
//! seeded and resume after an interruption. The downstream study (Table 3) trains and scores
//! saliency predictors on each pipeline's maps of a batch dataset. See docs/results.md.

pub mod ablation;
mod cell;
pub mod coverage;
pub mod demo;
pub mod downstream;
mod error;
mod fields;
mod figure;
pub mod grid;
mod params;
mod report;
mod resample;
mod runner;
mod score;
pub mod summary;
mod truth;

pub use ablation::{discover, StudyMesh};
pub use cell::{Progress, Quiet};
pub use error::StudyError;
pub use figure::qualitative;
pub use params::{AblationParams, CoverageParams};
pub use report::table2_markdown;
pub use resample::{bootstrap, percentile_interval, quantile_sorted, random_halves, stream};
pub use runner::{run_ablation, run_coverage, FigureFn};
