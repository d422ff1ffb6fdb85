//! Sampling: the third stage of the pipeline. Each gaze sample becomes a bundle of rays
//! (View Cone Sampling, Eqs. 1-4, or Single Ray Sampling), cast against the mesh
//! ([`caster::Caster`]); hits that pass the grazing filter (Eq. 5) accumulate per face
//! ([`hits::FaceHits`], Eq. 8).

pub mod caster;
pub mod grazing;
pub mod hits;
mod packet;
pub mod params;
pub mod rng;
mod simd;
pub mod view_cone;

pub use caster::{Caster, CwbvhCaster, Hit};
pub use hits::{acquire, sample_recording, FaceHits, RayCounts, SampleRay, SamplingSummary};
pub use params::{SamplingParams, Spread, Strategy};
