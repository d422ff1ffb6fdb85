//! Sampling: the third stage of the pipeline. Each gaze sample becomes a bundle of rays
//! (View Cone Sampling, Eqs. 1-4, [`view_cone`], or Single Ray Sampling), cast against the mesh
//! ([`Caster`]); hits that pass the grazing filter (Eq. 5) accumulate per face
//! ([`FaceHits`], Eq. 8).

pub mod alignment;
mod caster;
pub mod grazing;
mod hits;
mod packet;
mod params;
pub mod reference;
pub mod rng;
#[cfg(test)]
mod test_support;
pub mod view_cone;
mod visibility;

pub use alignment::AlignmentReport;
pub use caster::{Caster, Hit};
pub use hits::{
    acquire, acquire_weighted, acquisition_summary, cast_sample, sample_recording,
    sample_recording_weighted, BundleScratch, FaceHits, RayCounts, RunningHits, SampleRay,
    SamplingSummary, SpatialOrder,
};
pub use params::{SamplingParams, Spread, Strategy};
pub use visibility::{
    eye_positions, isolated_vertices, recording_visibility, visible_faces, Visibility,
    VisibilityCounts, EYE_CELL, MAX_EYES,
};
